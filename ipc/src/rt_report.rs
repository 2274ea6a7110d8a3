//! What a process got of its real-time settings, read back from the kernel after applying them,
//! carried in every stats sample so that the launcher's summary lists it per process.

use iceoryx2::prelude::*;

/// The loop thread's scheduling as the kernel reports it (`sched_getscheduler`,
/// `sched_getparam`, `sched_getaffinity`) and whether the process's memory is locked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[repr(C)]
pub struct RealtimeGot {
    /// 0 not reported (a loop not started yet), 1 `SCHED_OTHER`, 2 `SCHED_FIFO`, 3 `SCHED_RR`,
    /// 4 another policy (batch, idle, deadline).
    pub policy: u8,
    /// Static priority (0 for `SCHED_OTHER`).
    pub priority: u8,
    /// 1 when `mlockall(MCL_CURRENT | MCL_FUTURE)` succeeded.
    pub locked: u8,
    /// Settings the system refused: bit 0 the policy / priority, bit 1 the CPUs, bit 2 mlockall.
    pub refused: u8,
    /// The loop thread's id (what `chrt -p` and `taskset -p` take).
    pub tid: u32,
    /// CPUs 0..=63 the loop thread may run on (bit i = CPU i).
    pub cpus: u64,
}

impl RealtimeGot {
    /// Refused bit: the policy or priority.
    pub const REFUSED_POLICY: u8 = 1;
    /// Refused bit: the CPU affinity.
    pub const REFUSED_CPUS: u8 = 2;
    /// Refused bit: memory locking.
    pub const REFUSED_MLOCK: u8 = 4;

    /// The policy code of a kernel `SCHED_*` value.
    pub fn policy_code(sched: i32) -> u8 {
        match sched {
            libc::SCHED_OTHER => 1,
            libc::SCHED_FIFO => 2,
            libc::SCHED_RR => 3,
            _ => 4,
        }
    }

    /// The policy's name (`fifo`, `rr`, `other`, `another`); None when nothing was reported.
    pub fn policy_name(&self) -> Option<&'static str> {
        match self.policy {
            0 => None,
            1 => Some("other"),
            2 => Some("fifo"),
            3 => Some("rr"),
            _ => Some("another"),
        }
    }

    /// The CPUs of the mask, ascending.
    pub fn cpu_list(&self) -> Vec<u32> {
        (0..64).filter(|i| self.cpus >> i & 1 == 1).collect()
    }

    /// The names of the refused settings (`policy`, `cpus`, `mlockall`).
    pub fn refused_names(&self) -> Vec<&'static str> {
        [
            (Self::REFUSED_POLICY, "policy"),
            (Self::REFUSED_CPUS, "cpus"),
            (Self::REFUSED_MLOCK, "mlockall"),
        ]
        .into_iter()
        .filter(|(bit, _)| self.refused & bit != 0)
        .map(|(_, n)| n)
        .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_and_masks_read_back() {
        let g = RealtimeGot {
            policy: RealtimeGot::policy_code(libc::SCHED_FIFO),
            priority: 80,
            locked: 1,
            refused: RealtimeGot::REFUSED_CPUS,
            tid: 7,
            cpus: 0b1010,
        };
        assert_eq!(g.policy_name(), Some("fifo"));
        assert_eq!(g.cpu_list(), vec![1, 3]);
        assert_eq!(g.refused_names(), vec!["cpus"]);
        assert_eq!(RealtimeGot::default().policy_name(), None);
        assert_eq!(RealtimeGot::policy_code(libc::SCHED_RR), 3);
        assert_eq!(RealtimeGot::policy_code(libc::SCHED_OTHER), 1);
    }
}
