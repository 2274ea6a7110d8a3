//! The converter core: plan bookkeeping, mode selection and the output of one tick.

use crate::safe_stop::SafeStop;
use crate::sampling::interpolate;
use stack_config::GraphConfig;
use stack_ipc::{DacMode, MpcPlan};

/// The part of an [`MpcPlan`] the DAC uses.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Sequence number of the plan sample.
    pub seq: u64,
    /// Instant u(k|k) applies, ns.
    pub start_ns: u64,
    /// Plan period, ns.
    pub period_ns: u64,
    /// u(k|k) .. u(k+N-1|k).
    pub inputs: Vec<[f64; 2]>,
}

impl Plan {
    /// Copies a checked two-input plan out of its sample.
    pub fn from_sample(p: &MpcPlan) -> Option<Self> {
        let inputs = (0..p.horizon as usize)
            .map(|j| p.input(j).map(|u| [u[0], u[1]]))
            .collect::<Option<Vec<_>>>()?;
        (p.nu == 2 && !inputs.is_empty()).then(|| Self {
            seq: p.header.seq,
            start_ns: p.start_ns,
            period_ns: p.period_ns,
            inputs,
        })
    }
}

/// What one tick outputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DacOutput {
    /// Torques `[u_r, u_l]`.
    pub u: [f64; 2],
    /// Mode.
    pub mode: DacMode,
    /// Spline order used (0 in safe stop).
    pub order: u8,
    /// Sequence number of the followed plan (0 when none).
    pub plan_seq: u64,
}

/// The DA converter.
#[derive(Debug, Clone)]
pub struct Dac {
    plan: Option<Plan>,
    previous_sample: Option<[f64; 2]>,
    safe_stop: SafeStop,
    state_stale_ns: u64,
    order: u8,
    /// Ticks per mode: normal, plan tail, safe stop.
    pub mode_ticks: [u64; 3],
    /// Plans adopted.
    pub plans_adopted: u64,
}

impl Dac {
    /// The converter of `cfg`.
    pub fn from_config(cfg: &GraphConfig) -> Self {
        Self {
            plan: None,
            previous_sample: None,
            safe_stop: SafeStop::from_config(cfg),
            state_stale_ns: (cfg.dac.state_stale_ms * 1e6) as u64,
            order: cfg.dac.orders.first().copied().unwrap_or(0),
            mode_ticks: [0; 3],
            plans_adopted: 0,
        }
    }

    /// Offers a plan; it replaces the current one if it is newer (later start). Returns whether
    /// it was adopted.
    pub fn offer_plan(&mut self, plan: Plan) -> bool {
        let newer = self
            .plan
            .as_ref()
            .is_none_or(|p| plan.start_ns > p.start_ns);
        if newer {
            self.plan = Some(plan);
            self.plans_adopted += 1;
        }
        newer
    }

    /// The output at `now_ns`. `state` is the latest measured (v, omega) and the instant it was
    /// received (`None` if never). `dt` is the output period, s.
    pub fn tick(&mut self, now_ns: u64, state: Option<([f64; 2], u64)>, dt: f64) -> DacOutput {
        let fresh_state = state.filter(|(_, at)| now_ns.saturating_sub(*at) <= self.state_stale_ns);
        if let Some((x, _)) = fresh_state {
            self.safe_stop.estimate = x;
        }
        let out = match (&self.plan, fresh_state) {
            (Some(plan), Some(_)) => self.follow(plan.clone(), now_ns),
            _ => None,
        };
        let out = out.unwrap_or_else(|| DacOutput {
            u: self.safe_stop.torques(),
            mode: DacMode::SafeStop,
            order: 0,
            plan_seq: self.plan.as_ref().map(|p| p.seq).unwrap_or(0),
        });
        self.safe_stop.propagate(&out.u, dt);
        self.mode_ticks[out.mode as usize] += 1;
        out
    }

    /// Follows `plan` at `now_ns`: interval k = floor((now - start) / period); None once past
    /// the horizon.
    fn follow(&mut self, plan: Plan, now_ns: u64) -> Option<DacOutput> {
        let since = now_ns.saturating_sub(plan.start_ns);
        let k = (since / plan.period_ns) as usize;
        if k >= plan.inputs.len() {
            return None;
        }
        let a = (since % plan.period_ns) as f64 / plan.period_ns as f64;
        let at = |j: isize| -> [f64; 2] {
            if j < 0 {
                self.previous_sample.unwrap_or(plan.inputs[0])
            } else {
                plan.inputs[(j as usize).min(plan.inputs.len() - 1)]
            }
        };
        let k_i = k as isize;
        let window = [at(k_i - 1), at(k_i), at(k_i + 1), at(k_i + 2)];
        let u = [0, 1].map(|i| {
            interpolate(
                self.order,
                &[window[0][i], window[1][i], window[2][i], window[3][i]],
                a,
            )
        });
        let mode = if k == 0 {
            DacMode::Normal
        } else {
            DacMode::PlanTail
        };
        Some(DacOutput {
            u,
            mode,
            order: self.order,
            plan_seq: plan.seq,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn plan(start_ns: u64, n: usize) -> Plan {
        Plan {
            seq: 1,
            start_ns,
            period_ns: 100 * MS,
            inputs: (0..n).map(|j| [j as f64, -(j as f64)]).collect(),
        }
    }

    #[test]
    fn follows_plan_then_tail_then_safe_stop() {
        let cfg = stack_config::default_wheelchair();
        let mut d = Dac::from_config(&cfg);
        assert!(d.offer_plan(plan(0, 3)));
        let st = |now: u64| Some(([1.0, 0.2], now));
        let o = d.tick(50 * MS, st(50 * MS), 1e-3);
        assert_eq!((o.mode, o.u), (DacMode::Normal, [0.0, 0.0]));
        let o = d.tick(150 * MS, st(150 * MS), 1e-3);
        assert_eq!((o.mode, o.u), (DacMode::PlanTail, [1.0, -1.0]));
        let o = d.tick(250 * MS, st(250 * MS), 1e-3);
        assert_eq!((o.mode, o.u), (DacMode::PlanTail, [2.0, -2.0]));
        let o = d.tick(300 * MS, st(300 * MS), 1e-3);
        assert_eq!(o.mode, DacMode::SafeStop, "plan exhausted");
        // Braking against v = 1 and omega = 0.2: torque sum negative, difference negative.
        assert!(o.u[0] + o.u[1] < 0.0 && o.u[0] - o.u[1] < 0.0);
        assert!(o.u.iter().all(|u| u.abs() <= cfg.mpc.u_max_nm));
        // A newer plan brings it back; an older one is ignored.
        assert!(d.offer_plan(plan(300 * MS, 3)));
        assert!(!d.offer_plan(plan(200 * MS, 3)));
        assert_eq!(d.tick(310 * MS, st(310 * MS), 1e-3).mode, DacMode::Normal);
    }

    #[test]
    fn stale_state_means_safe_stop_on_the_estimate() {
        let cfg = stack_config::default_wheelchair();
        let mut d = Dac::from_config(&cfg);
        d.offer_plan(plan(0, 10));
        let o = d.tick(MS, Some(([1.0, 0.0], MS)), 1e-3);
        assert_eq!(o.mode, DacMode::Normal);
        // The state stops arriving: after the stale limit, brake, and keep braking until the
        // estimate reaches standstill.
        let stale_at = MS + (cfg.dac.state_stale_ms * 1e6) as u64 + MS;
        let mut now = stale_at;
        let mut last = d.tick(now, Some(([1.0, 0.0], MS)), 1e-3);
        assert_eq!(last.mode, DacMode::SafeStop);
        for _ in 0..5000 {
            now += MS;
            last = d.tick(now, Some(([1.0, 0.0], MS)), 1e-3);
        }
        assert_eq!(last.mode, DacMode::SafeStop);
        assert!(
            last.u.iter().all(|u| u.abs() < 1e-2),
            "estimate braked to standstill: {:?}",
            last.u
        );
        assert!(d.mode_ticks[2] > 5000);
    }

    #[test]
    fn no_plan_no_state_is_safe_stop() {
        let cfg = stack_config::default_wheelchair();
        let mut d = Dac::from_config(&cfg);
        let o = d.tick(0, None, 1e-3);
        assert_eq!(
            (o.mode, o.u, o.plan_seq),
            (DacMode::SafeStop, [0.0, 0.0], 0)
        );
    }

    #[test]
    fn malformed_plan_samples_are_refused() {
        let mut p = MpcPlan {
            horizon: 2,
            nu: 3,
            period_ns: 1,
            ..MpcPlan::default()
        };
        assert!(Plan::from_sample(&p).is_none());
        p.nu = 2;
        p.horizon = 200;
        assert!(Plan::from_sample(&p).is_none());
    }
}
