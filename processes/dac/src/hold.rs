//! The flexible arm's converter (seed 001): a zero-order hold of the controller's u(k) (order
//! m = 0, the hold the design assumes). A plan older than `dac.plan_stale_ms` is not followed:
//! the converter stops commanding and the plant's watchdog engages the brakes.

use crate::output::Converter;
use stack_config::ArmDacSection;
use stack_ipc::{ActuatorCommand, DacCounters, DacMode, Header, MpcPlan, PlantState, SampleError};

/// The held input: (u, plan start, plan seq).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Held {
    u: [f64; 2],
    start_ns: u64,
    seq: u64,
}

/// Zero-order hold with a staleness limit.
#[derive(Debug, Clone)]
pub struct Hold {
    held: Option<Held>,
    stale_ns: u64,
    counters: DacCounters,
}

impl Hold {
    /// The hold of `cfg`.
    pub fn new(dac: &ArmDacSection) -> Self {
        Self {
            held: None,
            stale_ns: (dac.plan_stale_ms * 1e6) as u64,
            counters: DacCounters::default(),
        }
    }
}

impl Converter for Hold {
    type State = ();
    const READS_STATE: bool = false;

    fn parse_state(_s: &PlantState) -> Result<(), SampleError> {
        Ok(())
    }

    fn offer(&mut self, p: &MpcPlan) -> Result<(), SampleError> {
        p.check(2)?;
        if self.held.is_none_or(|h| h.seq != p.header.seq) {
            // Every plan is one interval held at order m = 0.
            self.counters.plans_adopted += 1;
            self.counters.order_m0 += 1;
        }
        self.held = Some(Held {
            u: [p.u[0], p.u[1]],
            start_ns: p.start_ns,
            seq: p.header.seq,
        });
        Ok(())
    }

    fn observe(&mut self, _state: (), _at_ns: u64) {}

    fn output(&mut self, deadline_ns: u64, _dt: f64) -> Option<ActuatorCommand> {
        let Some(h) = self
            .held
            .filter(|h| deadline_ns.saturating_sub(h.start_ns) <= self.stale_ns)
        else {
            self.counters.safe_stop_ticks += 1;
            return None;
        };
        self.counters.normal_ticks += 1;
        let mut cmd = ActuatorCommand {
            header: Header {
                seq: 0,
                stamp_ns: deadline_ns,
            },
            plan_seq: h.seq,
            dim: 2,
            mode: DacMode::Normal as u8,
            order: 0,
            ..ActuatorCommand::default()
        };
        cmd.u[..2].copy_from_slice(&h.u);
        Some(cmd)
    }

    fn counters(&self) -> DacCounters {
        self.counters
    }
}

/// The shipped arm config (for the crate's tests).
#[cfg(test)]
pub(crate) fn shipped_arm() -> stack_config::ArmConfig {
    match stack_config::parse_any(
        include_str!("../../../config/flexible_arm.toml"),
        "flexible_arm.toml",
    )
    .unwrap()
    {
        stack_config::AnyConfig::FlexibleArm(c) => *c,
        _ => panic!("an arm config"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn holds_the_input_until_the_plan_is_stale() {
        let mut h = Hold::new(&shipped_arm().dac);
        assert!(h.output(0, 1e-3).is_none(), "nothing to hold yet");
        let mut p = MpcPlan {
            horizon: 1,
            nu: 2,
            period_ns: 5 * MS,
            status: 0,
            start_ns: 10 * MS,
            ..MpcPlan::default()
        };
        p.header.seq = 4;
        p.u[..2].copy_from_slice(&[100.0, -50.0]);
        h.offer(&p).unwrap();
        let c = h.output(12 * MS, 1e-3).unwrap();
        assert_eq!((c.inputs(), c.plan_seq), (&[100.0, -50.0][..], 4));
        // 30 ms after the plan started it is stale: no command, the plant's watchdog brakes.
        assert!(h.output(40 * MS, 1e-3).is_some());
        assert!(h.output(41 * MS, 1e-3).is_none());
        let c = h.counters();
        assert_eq!(
            (c.normal_ticks, c.safe_stop_ticks, c.plans_adopted),
            (2, 2, 1)
        );
        p.u[0] = f64::NAN;
        assert!(h.offer(&p).is_err());
    }
}
