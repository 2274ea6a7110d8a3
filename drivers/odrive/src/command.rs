//! What the driver commands each cycle: the newest actuator command while it is fresher than the
//! driver's own watchdog, clamped to the torque limit; nothing (the axes idle, zero torque) once
//! commands stop.

/// The driver's command watchdog and torque limit.
#[derive(Debug, Clone)]
pub struct CommandGate {
    max_age_ns: u64,
    limit_nm: f64,
    last: Option<([f64; 2], u64)>,
    stopped: bool,
    /// Times the watchdog stopped a running chair (commands were fresh, then were not).
    pub stops: u64,
}

impl CommandGate {
    /// A gate with watchdog `max_age_ms` and wheel torque limit `limit_nm`.
    pub fn new(max_age_ms: f64, limit_nm: f64) -> Self {
        Self {
            max_age_ns: (max_age_ms * 1e6) as u64,
            limit_nm,
            last: None,
            stopped: true,
            stops: 0,
        }
    }

    /// A checked actuator command `[u_r, u_l]` received at `now_ns` (non-finite values are
    /// refused by the sample's check before they get here).
    pub fn receive(&mut self, u: [f64; 2], now_ns: u64) {
        self.last = Some((u, now_ns));
    }

    /// The wheel torques to apply at `now_ns`, or None: no fresh command, set the axes idle.
    pub fn torques(&mut self, now_ns: u64) -> Option<[f64; 2]> {
        let fresh = self
            .last
            .filter(|(_, at)| now_ns.saturating_sub(*at) <= self.max_age_ns);
        match fresh {
            Some((u, _)) => {
                self.stopped = false;
                Some(u.map(|x| x.clamp(-self.limit_nm, self.limit_nm)))
            }
            None => {
                if !self.stopped {
                    self.stops += 1;
                    self.stopped = true;
                }
                None
            }
        }
    }

    /// Forgets the last command (a stop request: nothing more is applied).
    pub fn clear(&mut self) {
        self.last = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_are_clamped_and_expire() {
        let mut g = CommandGate::new(50.0, 30.0);
        assert_eq!(g.torques(0), None, "no command yet");
        assert_eq!(g.stops, 0, "never ran, so nothing was stopped");
        g.receive([40.0, -5.0], 1_000_000);
        assert_eq!(g.torques(2_000_000), Some([30.0, -5.0]));
        assert_eq!(
            g.torques(51_000_000),
            Some([30.0, -5.0]),
            "50 ms old: still fresh"
        );
        assert_eq!(g.torques(51_000_001), None, "older than the watchdog");
        assert_eq!(g.torques(60_000_000), None);
        assert_eq!(g.stops, 1, "one stop, counted once");
        g.receive([1.0, 1.0], 70_000_000);
        assert_eq!(g.torques(70_000_000), Some([1.0, 1.0]));
        g.clear();
        assert_eq!(g.torques(70_000_000), None);
    }
}
