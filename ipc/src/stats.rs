//! Process statistics and heartbeats: one [`ProcessStats`] sample type for every process, with
//! the process's [`Role`] and its counters as a typed view per role ([`PlantCounters`],
//! [`DacCounters`], ...). On the wire the counters are plain slots; a reader asks for the view
//! of the role it expects and gets `None` for any other, so no reader indexes a slot by number
//! or recognises a process by its name.

use crate::samples::Header;
use iceoryx2::prelude::*;

/// Length of [`ProcessStats::name`].
pub const NAME_LEN: usize = 32;
/// Counter slots in [`ProcessStats`].
pub const COUNTER_SLOTS: usize = 16;

/// What a process does in the graph; carried in every stats sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
#[repr(u8)]
pub enum Role {
    /// Not declared (a foreign or corrupted sample).
    Unknown = 0,
    /// The plant: simulator or driver (serves `plant/actuator`, publishes `plant/state`).
    Plant = 1,
    /// The DA converter (publishes `plant/actuator`).
    Dac = 2,
    /// The MPC / controller (publishes `mpc/plan`).
    Mpc = 3,
    /// The BMI command source (publishes `bmi/command`).
    Classifier = 4,
    /// The EEG source (publishes `bmi/eeg`).
    EegSource = 5,
    /// A drive driver behind the plant topics (its link to the drive: `DriverCounters`).
    Driver = 6,
    /// The recorder (subscribes to every topic, writes an MCAP file).
    Recorder = 7,
    /// A replay of a recording (publishes the recorded topics again).
    Replay = 8,
    /// A CANopen drive driver behind the plant topics (its bus: `CanDriverCounters`).
    CanDriver = 9,
}

impl Role {
    /// The topics a process of this role publishes, each on its one publisher slot (a role
    /// the launcher has not heard from yet, or a replay, may publish any of them).
    pub fn writes(self) -> &'static [&'static str] {
        use crate::names::topic::*;
        const ANY: &[&str] = &[
            PLANT_STATE,
            PLANT_COLLISION,
            SENSOR_RANGE,
            PLANT_ACTUATOR,
            GUARD_EVENT,
            MPC_PLAN,
            MPC_MANOEUVRE,
            BMI_COMMAND,
            BMI_EEG,
        ];
        match self {
            Self::Plant | Self::Driver | Self::CanDriver => {
                &[PLANT_STATE, PLANT_COLLISION, SENSOR_RANGE]
            }
            Self::Dac => &[PLANT_ACTUATOR, GUARD_EVENT],
            Self::Mpc => &[MPC_PLAN, MPC_MANOEUVRE],
            Self::Classifier => &[BMI_COMMAND],
            Self::EegSource => &[BMI_EEG],
            Self::Recorder => &[],
            Self::Replay | Self::Unknown => ANY,
        }
    }

    /// Decodes a wire value; anything unknown is [`Role::Unknown`].
    pub fn from_u8(v: u8) -> Self {
        match v {
            1 => Self::Plant,
            2 => Self::Dac,
            3 => Self::Mpc,
            4 => Self::Classifier,
            5 => Self::EegSource,
            6 => Self::Driver,
            7 => Self::Recorder,
            8 => Self::Replay,
            9 => Self::CanDriver,
            _ => Self::Unknown,
        }
    }
}

/// A typed view of the counter slots for one role.
pub trait Counters: Copy + Default + std::fmt::Debug + serde::Serialize {
    /// The role these counters belong to.
    const ROLE: Role;
    /// The counters as slots.
    fn to_slots(&self) -> [u64; COUNTER_SLOTS];
    /// The counters from slots.
    fn from_slots(slots: &[u64; COUNTER_SLOTS]) -> Self;
}

/// Declares a counters struct for a role: named `u64` fields, in slot order.
macro_rules! counters {
    ($(#[$meta:meta])* $name:ident = $role:expr; { $($(#[$fmeta:meta])* $field:ident,)* }) => {
        $(#[$meta])*
        #[derive(Debug, Default, Clone, Copy, PartialEq, Eq, serde::Serialize)]
        pub struct $name {
            $($(#[$fmeta])* pub $field: u64,)*
        }
        impl Counters for $name {
            const ROLE: Role = $role;
            fn to_slots(&self) -> [u64; COUNTER_SLOTS] {
                let mut s = [0; COUNTER_SLOTS];
                let v = [$(self.$field),*];
                s[..v.len()].copy_from_slice(&v);
                s
            }
            #[allow(unused_assignments)]
            fn from_slots(slots: &[u64; COUNTER_SLOTS]) -> Self {
                let mut i = 0;
                $(let $field = slots[i]; i += 1;)*
                Self { $($field),* }
            }
        }
        const _: () = assert!([$(stringify!($field)),*].len() <= COUNTER_SLOTS);
    };
}

counters! {
    /// The plant's counters (simulator or driver).
    PlantCounters = Role::Plant; {
        /// Collisions counted (simulator only).
        collisions,
        /// Ticks spent braking because no actuator command was fresh.
        watchdog_ticks,
        /// States published that were not bounded (a diverging simulation).
        unbounded_states,
        /// Times the watchdog began to brake.
        watchdog_brakes,
        /// Range scans published.
        scans,
        /// 1 if this run resumed from the retained state of an earlier one.
        resumed,
        /// Simulated drives: the longest a non-zero torque stayed applied without a command or
        /// watchdog feed from the host, ms (the drive's watchdog bounds it).
        unfed_torque_max_ms,
        /// Simulated drives: times the drive's watchdog expired.
        drive_watchdog_trips,
    }
}

counters! {
    /// A drive driver's counters: its serial link and the drive's state.
    DriverCounters = Role::Driver; {
        /// Bytes written to the port.
        tx_bytes,
        /// Bytes read from the port.
        rx_bytes,
        /// Lines written.
        tx_lines,
        /// Lines read.
        rx_lines,
        /// Lines that failed to parse (garbled, partial, over-long, bad checksum, unexpected).
        line_errors,
        /// Cycles whose replies did not all arrive within the reply timeout.
        timeouts,
        /// Times the port was (re)opened after it dropped.
        reconnects,
        /// The cycle rate in use, mHz.
        rate_mhz,
        /// Line rate, baud.
        baud,
        /// Drive faults latched (an axis error other than the watchdog, or a frozen encoder).
        faults,
        /// The latched fault's axis error bits (0: none).
        fault_code,
        /// Times the driver's own command watchdog set the axes idle.
        command_watchdog_stops,
        /// Times the drive's watchdog had expired and was cleared on recovery.
        drive_watchdog_recoveries,
        /// Plant states published.
        states,
        /// 1 while the port is open.
        connected,
    }
}

counters! {
    /// A CANopen driver's counters: its bus and the drives it masters.
    CanDriverCounters = Role::CanDriver; {
        /// Frames sent.
        frames_tx,
        /// Frames received.
        frames_rx,
        /// Frames that could not be sent or received (the transport's errors).
        bus_errors,
        /// Times an axis reached Operation enabled.
        enables,
        /// Times an axis left Operation enabled on its own (a drive fault, disabled, a lost
        /// heartbeat).
        drops,
        /// Bring-ups that failed (no boot-up, an SDO abort or timeout).
        failed_bringups,
        /// Quick stops begun by the driver's own command watchdog.
        watchdog_stops,
        /// Ticks without a fresh command while running.
        watchdog_ticks,
        /// Plant states published.
        states,
        /// The cycle rate, mHz.
        rate_mhz,
    }
}

counters! {
    /// The DA converter's counters.
    DacCounters = Role::Dac; {
        /// Ticks following the first interval of a fresh plan.
        normal_ticks,
        /// Ticks following a later interval of the last plan (its predicted inputs).
        plan_tail_ticks,
        /// Ticks in safe stop (plan exhausted, state stale) or, for a hold, without a fresh plan.
        safe_stop_ticks,
        /// Plans adopted.
        plans_adopted,
        /// Intervals for which order m = 0 was chosen.
        order_m0,
        /// Intervals for which order m = 1 was chosen.
        order_m1,
        /// Intervals for which order m = 2 was chosen.
        order_m2,
        /// Ticks the guard overrode the command (braking or holding).
        guard_ticks,
        /// Guard interventions (stops that began).
        guard_stops,
    }
}

counters! {
    /// The MPC's counters.
    MpcCounters = Role::Mpc; {
        /// Plans published.
        plans,
        /// Solves that failed (no plan published).
        solves_failed,
        /// Solves that finished after their deadline (no plan published).
        solves_late,
        /// Evasions started (wheelchair).
        evasions_started,
        /// Ticks without a fresh plant state (nothing solved).
        stale_state_ticks,
        /// Steps planned as a stop because the BMI signal was unusable.
        stop_plans,
        /// Ticks skipped because a solve was still in flight.
        overrun_ticks,
        /// Solve time of the last plan, ns.
        last_solve_ns,
        /// 1 if this run continued a manoeuvre retained from an earlier one.
        restored,
    }
}

counters! {
    /// The BMI command source's counters.
    ClassifierCounters = Role::Classifier; {
        /// Commands published.
        commands,
        /// Commands carrying an evasion (class 1 / -1).
        evasions,
        /// Commands flagged "no signal".
        no_signal,
    }
}

counters! {
    /// The EEG source's counters.
    EegSourceCounters = Role::EegSource; {
        /// Chunks published.
        chunks,
    }
}

counters! {
    /// The recorder's counters.
    RecorderCounters = Role::Recorder; {
        /// Samples written, all topics.
        samples,
        /// Samples lost: gaps in the publishers' sequence numbers, all topics.
        dropped,
        /// Chunks written.
        chunks,
        /// Bytes written so far.
        bytes,
    }
}

counters! {
    /// The replay's counters.
    ReplayCounters = Role::Replay; {
        /// Samples published.
        published,
        /// Recorded messages that did not decode (not published).
        rejected,
        /// Messages still to publish.
        remaining,
    }
}

/// Statistics and heartbeat of one process, published a few times a second and once at exit.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct ProcessStats {
    /// Header.
    pub header: Header,
    /// Process name as in the graph config, NUL-padded UTF-8.
    pub name: [u8; NAME_LEN],
    /// OS process id.
    pub pid: u32,
    /// 1 in the last sample a process sends before it exits.
    pub exiting: u8,
    /// [`Role`] as an integer.
    pub role: u8,
    /// Padding, zero.
    pub _pad: [u8; 2],
    /// Loop iterations executed.
    pub loops: u64,
    /// Deadline misses: late ticks (fast loops) or late/failed solves (mpc).
    pub deadline_misses: u64,
    /// Samples rejected by `check` (malformed input from IPC).
    pub rejected_samples: u64,
    /// Samples refused because a process outside the graph sent them ([`crate::origin`]).
    pub foreign_samples: u64,
    /// Loop lateness quantiles p50, p99 and max, ns.
    pub lateness_ns: [u64; 3],
    /// What the loop thread got of its real-time settings (zero until the loop starts).
    pub realtime: crate::RealtimeGot,
    /// Longest loop body (wake-up to end of the tick's work), ns: tells a late wake-up from an
    /// overrun of the tick before.
    pub max_body_ns: u64,
    /// The role's counters; read and written through [`Counters`] views.
    slots: [u64; COUNTER_SLOTS],
}

stamped!(ProcessStats);

impl Default for ProcessStats {
    fn default() -> Self {
        Self {
            header: Header::default(),
            name: [0; NAME_LEN],
            pid: 0,
            exiting: 0,
            role: Role::Unknown as u8,
            _pad: [0; 2],
            loops: 0,
            deadline_misses: 0,
            rejected_samples: 0,
            foreign_samples: 0,
            lateness_ns: [0; 3],
            realtime: crate::RealtimeGot::default(),
            max_body_ns: 0,
            slots: [0; COUNTER_SLOTS],
        }
    }
}

impl ProcessStats {
    /// Stats for process `name` (truncated to [`NAME_LEN`] bytes) of this pid.
    pub fn for_process(name: &str) -> Self {
        let mut s = Self {
            pid: std::process::id(),
            ..Self::default()
        };
        let bytes = name.as_bytes();
        let n = bytes.len().min(NAME_LEN);
        s.name[..n].copy_from_slice(&bytes[..n]);
        s
    }

    /// The process name (lossy on invalid UTF-8).
    pub fn process_name(&self) -> String {
        let end = self.name.iter().position(|&b| b == 0).unwrap_or(NAME_LEN);
        String::from_utf8_lossy(&self.name[..end]).into_owned()
    }

    /// The raw counter slots (for a recorder that writes every sample as it is).
    pub fn slots(&self) -> &[u64; COUNTER_SLOTS] {
        &self.slots
    }

    /// Sets the raw counter slots (for a replay of recorded samples).
    pub fn set_slots(&mut self, slots: [u64; COUNTER_SLOTS]) {
        self.slots = slots;
    }

    /// The declared role.
    pub fn role(&self) -> Role {
        Role::from_u8(self.role)
    }

    /// The counters, if this sample is of `C`'s role.
    pub fn counters<C: Counters>(&self) -> Option<C> {
        (self.role() == C::ROLE).then(|| C::from_slots(&self.slots))
    }

    /// Stores `c` and declares its role.
    pub fn set_counters<C: Counters>(&mut self, c: &C) {
        self.role = C::ROLE as u8;
        self.slots = c.to_slots();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_name_round_trips() {
        let s = ProcessStats::for_process("plant");
        assert_eq!(s.process_name(), "plant");
        let long = ProcessStats::for_process(&"x".repeat(40));
        assert_eq!(long.process_name().len(), NAME_LEN);
    }

    #[test]
    fn counters_are_read_only_by_their_role() {
        let mut s = ProcessStats::for_process("dac");
        assert!(
            s.counters::<DacCounters>().is_none(),
            "no role declared yet"
        );
        let c = DacCounters {
            normal_ticks: 7,
            order_m2: 3,
            ..DacCounters::default()
        };
        s.set_counters(&c);
        assert_eq!(s.role(), Role::Dac);
        assert_eq!(s.counters::<DacCounters>(), Some(c));
        assert!(s.counters::<PlantCounters>().is_none());
        s.role = 200;
        assert_eq!(s.role(), Role::Unknown);
        assert!(s.counters::<DacCounters>().is_none());
    }
}
