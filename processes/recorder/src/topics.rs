//! Every topic of a graph with its JSON form: the sample types of `stack_ipc` listed once, so
//! the recorder subscribes to all of them and the replay can publish any of them.

use crate::json::{Field, FieldError};
use crate::record;
use serde_json::Value;
use stack_ipc::*;

/// A topic the recorder writes: its sample type has a JSON form and a schema name.
pub trait Recorded: Topic + Field {
    /// The sample type's name (the schema is `stack.<TYPE>`).
    const TYPE: &'static str;
    /// Maps every absolute CLOCK_MONOTONIC time in the sample (the stamp, a plan's start, ...)
    /// through `map`: a replay moves a recording onto a new graph's clock.
    fn retime(&mut self, map: &dyn Fn(u64) -> u64) {
        let h = self.header_mut();
        h.stamp_ns = map(h.stamp_ns);
    }
}

/// Something done once per topic type.
pub trait TopicVisitor {
    /// Called with each topic type.
    fn visit<T: Recorded>(&mut self);
}

/// Calls `v.visit::<T>()` for every topic of `stack_ipc` (every `impl Topic` of
/// `ipc/src/ports.rs`; a unit test keeps the two lists equal).
pub fn for_each_topic(v: &mut impl TopicVisitor) {
    v.visit::<PlantState>();
    v.visit::<ActuatorCommand>();
    v.visit::<CollisionEvent>();
    v.visit::<MpcPlan>();
    v.visit::<Manoeuvre>();
    v.visit::<BmiCommand>();
    v.visit::<EegChunk>();
    v.visit::<RangeScan>();
    v.visit::<GuardEvent>();
    v.visit::<Retained>();
    v.visit::<ProcessStats>();
}

/// The MCAP channel topic of a topic name: `/` + the name without the instance prefix.
pub fn channel_topic(name: &str) -> String {
    format!("/{name}")
}

/// The schema name of a sample type.
pub fn schema_name(type_name: &str) -> String {
    format!("stack.{type_name}")
}

macro_rules! recorded {
    ($($t:ident { $($f:ident),* $(,)? })*) => {$(
        record!($t { $($f),* });
        impl Recorded for $t {
            const TYPE: &'static str = stringify!($t);
        }
    )*};
}

record!(Header { seq, stamp_ns });
recorded! {
    PlantState { header, dim, collisions, x, min_clearance_m, clearance_m, watchdog_braking, in_collision }
    ActuatorCommand { header, plan_seq, dim, mode, order, u }
    CollisionEvent { header, obstacle, count, position, penetration_m }
    BmiCommand { header, class, flags, value, probabilities }
    EegChunk { header, fs, first_sample, samples, channels, data }
    RangeScan { header, angle_min_rad, angle_step_rad, max_range_m, beams, ranges }
    GuardEvent { header, reason, count, v, omega, clearance_m }
}

record!(MpcPlan {
    header,
    start_ns,
    period_ns,
    solve_time_ns,
    horizon,
    nu,
    nx,
    iterations,
    status,
    cost,
    gamma,
    u,
    x,
    reference
});
impl Recorded for MpcPlan {
    const TYPE: &'static str = "MpcPlan";
    fn retime(&mut self, map: &dyn Fn(u64) -> u64) {
        self.header.stamp_ns = map(self.header.stamp_ns);
        self.start_ns = map(self.start_ns);
    }
}
record!(Manoeuvre {
    header,
    active,
    side,
    evasions_started,
    s_start_m,
    half_length_m,
    radius_m,
    prior_start_m,
    prior_radius_m,
    bmi_stamp_ns
});
impl Recorded for Manoeuvre {
    const TYPE: &'static str = "Manoeuvre";
    fn retime(&mut self, map: &dyn Fn(u64) -> u64) {
        self.header.stamp_ns = map(self.header.stamp_ns);
        if self.bmi_stamp_ns != 0 {
            self.bmi_stamp_ns = map(self.bmi_stamp_ns);
        }
    }
}
record!(Retained {
    header,
    has_manoeuvre,
    has_state,
    manoeuvre,
    state
});
impl Recorded for Retained {
    const TYPE: &'static str = "Retained";
    fn retime(&mut self, map: &dyn Fn(u64) -> u64) {
        self.header.stamp_ns = map(self.header.stamp_ns);
        self.manoeuvre.retime(map);
        self.state.retime(map);
    }
}

/// [`ProcessStats`] on the wire, with its counter slots (private in `stack_ipc`) as a field.
#[derive(Default)]
struct StatsWire {
    header: Header,
    name: [u8; NAME_LEN],
    pid: u32,
    exiting: u8,
    role: u8,
    loops: u64,
    deadline_misses: u64,
    rejected_samples: u64,
    foreign_samples: u64,
    lateness_ns: [u64; 3],
    slots: [u64; COUNTER_SLOTS],
}
record!(StatsWire {
    header,
    name,
    pid,
    exiting,
    role,
    loops,
    deadline_misses,
    rejected_samples,
    foreign_samples,
    lateness_ns,
    slots
});

impl Field for ProcessStats {
    fn to_json(&self) -> Value {
        StatsWire {
            header: self.header,
            name: self.name,
            pid: self.pid,
            exiting: self.exiting,
            role: self.role,
            loops: self.loops,
            deadline_misses: self.deadline_misses,
            rejected_samples: self.rejected_samples,
            foreign_samples: self.foreign_samples,
            lateness_ns: self.lateness_ns,
            slots: *self.slots(),
        }
        .to_json()
    }
    fn from_json(v: &Value, path: &str) -> Result<Self, FieldError> {
        let w = StatsWire::from_json(v, path)?;
        let mut s = ProcessStats::default();
        s.header = w.header;
        s.name = w.name;
        s.pid = w.pid;
        s.exiting = w.exiting;
        s.role = w.role;
        s.loops = w.loops;
        s.deadline_misses = w.deadline_misses;
        s.rejected_samples = w.rejected_samples;
        s.foreign_samples = w.foreign_samples;
        s.lateness_ns = w.lateness_ns;
        s.set_slots(w.slots);
        Ok(s)
    }
    fn schema() -> Value {
        StatsWire::schema()
    }
}
impl Recorded for ProcessStats {
    const TYPE: &'static str = "ProcessStats";
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Names(Vec<&'static str>, Vec<&'static str>);
    impl TopicVisitor for Names {
        fn visit<T: Recorded>(&mut self) {
            self.0.push(T::NAME);
            self.1.push(T::TYPE);
        }
    }

    #[test]
    fn every_topic_of_the_ipc_crate_is_recorded() {
        // The list above against the source of the ports: a topic added there and forgotten
        // here fails this test.
        let ports = include_str!("../../../ipc/src/ports.rs");
        let mut declared: Vec<&str> = ports
            .lines()
            .filter_map(|l| l.strip_prefix("impl Topic for "))
            .map(|l| l.trim_end_matches(" {").trim())
            .collect();
        let mut n = Names(Vec::new(), Vec::new());
        for_each_topic(&mut n);
        let mut ours = n.1.clone();
        declared.sort();
        ours.sort();
        assert_eq!(declared, ours);
        let mut names = n.0.clone();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), n.0.len(), "two types on one topic");
    }

    #[test]
    fn nan_and_infinities_survive_a_round_trip() {
        let mut c = ActuatorCommand {
            dim: 2,
            ..Default::default()
        };
        c.u = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -0.25];
        c.header.seq = u64::MAX;
        let v = c.to_json();
        assert_eq!(v["u"][0], "NaN");
        assert_eq!(v["u"][1], "Infinity");
        assert_eq!(v["u"][2], "-Infinity");
        let text = serde_json::to_string(&v).unwrap();
        let back = ActuatorCommand::from_json(&serde_json::from_str(&text).unwrap(), "").unwrap();
        assert!(back.u[0].is_nan());
        assert_eq!(back.u[1..], c.u[1..]);
        assert_eq!(back.header.seq, u64::MAX);
    }

    #[test]
    fn nested_samples_and_stats_slots_round_trip() {
        let mut r = Retained {
            has_state: 1,
            ..Default::default()
        };
        r.state.x[2] = 3.5;
        r.state.min_clearance_m = f64::INFINITY;
        r.manoeuvre.side = -1;
        let back = Retained::from_json(&r.to_json(), "").unwrap();
        assert_eq!(back, r);
        let mut s = ProcessStats::for_process("dac");
        s.set_counters(&DacCounters {
            guard_stops: 7,
            ..Default::default()
        });
        let back = ProcessStats::from_json(&s.to_json(), "").unwrap();
        assert_eq!(
            back.counters::<DacCounters>().map(|c| c.guard_stops),
            Some(7)
        );
        assert_eq!(back.process_name(), "dac");
    }

    #[test]
    fn a_bad_message_is_an_error_naming_the_field() {
        let mut v = MpcPlan::default().to_json();
        v["u"][3] = serde_json::json!("nope");
        let e = MpcPlan::from_json(&v, "").unwrap_err().to_string();
        assert!(e.contains("`u[3]`"), "{e}");
        let e = BmiCommand::from_json(&serde_json::json!({"header": {}}), "")
            .unwrap_err()
            .to_string();
        assert!(e.contains("header") && e.contains("seq"), "{e}");
        let e = ActuatorCommand::from_json(&serde_json::json!([1]), "")
            .unwrap_err()
            .to_string();
        assert!(e.contains("expected an object"), "{e}");
        let mut v = ActuatorCommand::default().to_json();
        v["mode"] = serde_json::json!(300);
        assert_eq!(
            ActuatorCommand::from_json(&v, "").unwrap_err().to_string(),
            "field `mode`: expected an integer in 0..=255, found 300"
        );
        v["mode"] = serde_json::json!(0);
        v["u"] = serde_json::json!([1, 2]);
        assert_eq!(
            ActuatorCommand::from_json(&v, "").unwrap_err().to_string(),
            "field `u`: expected an array of 4, found an array of 2"
        );
    }

    #[test]
    fn schemas_are_objects_with_every_field() {
        let s = ActuatorCommand::schema();
        assert_eq!(s["type"], "object");
        assert_eq!(s["properties"]["u"]["type"], "array");
        assert_eq!(s["properties"]["u"]["maxItems"], 4);
        assert_eq!(
            s["properties"]["header"]["properties"]["stamp_ns"]["type"],
            "integer"
        );
        assert!(s["properties"].get("_pad").is_none());
        let req = s["required"].as_array().unwrap();
        assert_eq!(req.len(), s["properties"].as_object().unwrap().len());
    }
}
