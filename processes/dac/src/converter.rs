//! The converter core: plan bookkeeping, mode selection and the output of one tick.

use crate::output::Converter;
use crate::safe_stop::SafeStop;
use crate::sampling::interpolate;
use crate::selection::{Selector, Windows};
use stack_config::{Boundary, DacSection, MpcSection};
use stack_ipc::{
    ActuatorCommand, DacCounters, DacMode, Header, MpcPlan, PlantState, SampleError,
    WheelchairState,
};
use stack_model::linear::wheelchair_zoh;
use stack_model::wheelchair::WheelchairParams;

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
    /// The MPC's references r(k+1|k) .. r(k+N|k) for (v, omega), used by the order selection's J.
    pub references: Vec<[f64; 2]>,
}

impl Plan {
    /// Copies a checked two-input plan out of its sample.
    pub fn from_sample(p: &MpcPlan) -> Option<Self> {
        let inputs = (0..p.horizon as usize)
            .map(|j| p.input(j).map(|u| [u[0], u[1]]))
            .collect::<Option<Vec<_>>>()?;
        let references = (0..p.horizon as usize)
            .map(|j| p.reference(j).map(|r| [r[0], r[1]]))
            .collect::<Option<Vec<_>>>()?;
        (p.nu == 2 && p.nx == 2 && !inputs.is_empty()).then_some(Self {
            seq: p.header.seq,
            start_ns: p.start_ns,
            period_ns: p.period_ns,
            inputs,
            references,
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

/// The interval being output: which plan and interval, the chosen order and its windows.
#[derive(Debug, Clone, PartialEq)]
struct Interval {
    plan_start_ns: u64,
    k: usize,
    order: u8,
    windows: Windows,
}

/// What the DAC needs of the plans it converts, from `[mpc]`: their period, the cost it selects
/// the spline order by (seed 000 eq. 29 weighs with the MPC's Q and R) and the input bound.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanContract {
    /// The MPC's period, s.
    pub period_s: f64,
    /// The MPC's output weight Q.
    pub q: Vec<Vec<f64>>,
    /// The MPC's input weight R.
    pub r: Vec<Vec<f64>>,
    /// The MPC's input bound, N m.
    pub u_max_nm: f64,
}

impl PlanContract {
    /// The contract of the plans the MPC of `mpc` publishes.
    pub fn of(mpc: &MpcSection) -> Self {
        Self {
            period_s: 1.0 / mpc.rate_hz,
            q: mpc.q.clone(),
            r: mpc.r.clone(),
            u_max_nm: mpc.u_max_nm,
        }
    }
}

/// The DA converter.
#[derive(Debug, Clone)]
pub struct Dac {
    plan: Option<Plan>,
    interval: Option<Interval>,
    last_output: Option<[f64; 2]>,
    boundary: Boundary,
    selector: Selector,
    safe_stop: SafeStop,
    state_stale_ns: u64,
    /// The newest measured (v, omega) and when it arrived (the process's view).
    state: Option<([f64; 2], u64)>,
    /// Ticks per mode: normal, plan tail, safe stop.
    pub mode_ticks: [u64; 3],
    /// Intervals for which each order m = 0, 1, 2 was chosen.
    pub order_counts: [u64; 3],
    /// Plans adopted.
    pub plans_adopted: u64,
}

impl Dac {
    /// The converter of `cfg`: internal model = the nominal model of `[model]` discretised at
    /// tau / d, candidate orders `dac.orders`.
    pub fn new(dac: &DacSection, model: &WheelchairParams, plans: &PlanContract) -> Self {
        let d = dac.sections;
        let zoh = wheelchair_zoh(model, plans.period_s / d as f64);
        Self {
            plan: None,
            interval: None,
            last_output: None,
            boundary: dac.boundary,
            selector: Selector::new(&zoh, &plans.q, &plans.r, plans.u_max_nm, d, &dac.orders),
            safe_stop: SafeStop::new(dac, model, plans.u_max_nm),
            state_stale_ns: (dac.state_stale_ms * 1e6) as u64,
            state: None,
            mode_ticks: [0; 3],
            order_counts: [0; 3],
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

    /// The DAC's estimate of (v, omega): the last measured state propagated with its outputs.
    pub fn estimate(&self) -> [f64; 2] {
        self.safe_stop.estimate
    }

    /// The last tick's output `assumed` was overridden by `applied` (the guard): the estimate
    /// and the waveform continue from what went out.
    pub fn overridden(&mut self, assumed: &[f64; 2], applied: &[f64; 2], dt: f64) {
        self.safe_stop.correct(assumed, applied, dt);
        self.last_output = Some(*applied);
    }

    /// The output at `now_ns`. `state` is the latest measured (v, omega) and the instant it was
    /// received (`None` if never). `dt` is the output period, s.
    pub fn tick(&mut self, now_ns: u64, state: Option<([f64; 2], u64)>, dt: f64) -> DacOutput {
        let fresh_state = state.filter(|(_, at)| now_ns.saturating_sub(*at) <= self.state_stale_ns);
        if let Some((x, _)) = fresh_state {
            self.safe_stop.estimate = x;
        }
        let out = match (self.plan.take(), fresh_state) {
            (Some(plan), Some((x, _))) => {
                let o = self.follow(&plan, now_ns, &x);
                self.plan = Some(plan);
                o
            }
            (plan, _) => {
                self.plan = plan;
                None
            }
        };
        let out = out.unwrap_or_else(|| {
            self.interval = None;
            DacOutput {
                u: self.safe_stop.torques(),
                mode: DacMode::SafeStop,
                order: 0,
                plan_seq: self.plan.as_ref().map(|p| p.seq).unwrap_or(0),
            }
        });
        self.safe_stop.propagate(&out.u, dt);
        self.last_output = Some(out.u);
        self.mode_ticks[out.mode as usize] += 1;
        out
    }

    /// Follows `plan` at `now_ns`: interval k = floor((now - start) / period), a new order
    /// selection when the interval (or the plan) changes; None once past the horizon.
    fn follow(&mut self, plan: &Plan, now_ns: u64, x: &[f64; 2]) -> Option<DacOutput> {
        let since = now_ns.saturating_sub(plan.start_ns);
        let k = (since / plan.period_ns) as usize;
        if k >= plan.inputs.len() {
            return None;
        }
        let a = (since % plan.period_ns) as f64 / plan.period_ns as f64;
        let same = self
            .interval
            .as_ref()
            .is_some_and(|i| i.plan_start_ns == plan.start_ns && i.k == k);
        if !same {
            let interval = self.begin_interval(plan, k, x);
            self.order_counts[interval.order as usize] += 1;
            self.interval = Some(interval);
        }
        let iv = self.interval.as_ref()?;
        let u = [0, 1].map(|i| interpolate(iv.order, &iv.windows[i], a));
        let mode = if k == 0 {
            DacMode::Normal
        } else {
            DacMode::PlanTail
        };
        Some(DacOutput {
            u,
            mode,
            order: iv.order,
            plan_seq: plan.seq,
        })
    }

    /// Windows and order selection for interval k of `plan`. Every order sees
    /// `[u(k-1), u(k), u(k+1|k), u(k+2|k)]` with the plan's virtual future samples (seed 000 §5.1);
    /// u(k-1) is the sample the previous interval used. What u(k) is depends on `dac.boundary`:
    /// `fresh` takes the plan's u(k|k) for every order (no added delay; a boundary may jump by the
    /// MPC's revision u(k|k) - u(k|k-1)); `continuous` takes, for m >= 1, the value the output has
    /// now, so an interval entered with m >= 1 never jumps (the staircase still applies u(k|k)).
    fn begin_interval(&self, plan: &Plan, k: usize, x: &[f64; 2]) -> Interval {
        let n = plan.inputs.len();
        let sample = |j: usize| plan.inputs[j.min(n - 1)];
        let before = |i: usize| match self.interval.as_ref() {
            Some(p) => p.windows[i][1],
            None if k > 0 => sample(k - 1)[i],
            None => sample(k)[i],
        };
        let continuous = self.boundary == Boundary::Continuous;
        let windows_of = |m: u8| -> Windows {
            [0, 1].map(|i| {
                let current = match self.last_output {
                    Some(u) if continuous && m >= 1 => u[i],
                    _ => sample(k)[i],
                };
                [before(i), current, sample(k + 1)[i], sample(k + 2)[i]]
            })
        };
        let reference = plan.references[k.min(n - 1)];
        let sel = self.selector.select(windows_of, x, &reference);
        Interval {
            plan_start_ns: plan.start_ns,
            k,
            order: sel.order,
            windows: windows_of(sel.order),
        }
    }
}

impl Converter for Dac {
    type State = [f64; 2];
    const READS_STATE: bool = true;

    fn parse_state(s: &PlantState) -> Result<[f64; 2], SampleError> {
        WheelchairState::from_sample(s).map(|w| [w.v, w.omega])
    }

    fn offer(&mut self, p: &MpcPlan) -> Result<(), SampleError> {
        p.check(2)?;
        let plan = Plan::from_sample(p).ok_or_else(|| SampleError {
            kind: "MpcPlan",
            seq: p.header.seq,
            field: "nx",
            problem: format!("expected 2 predicted states per step, found {}", p.nx),
        })?;
        self.offer_plan(plan);
        Ok(())
    }

    fn observe(&mut self, state: [f64; 2], at_ns: u64) {
        self.state = Some((state, at_ns));
    }

    fn output(&mut self, deadline_ns: u64, dt: f64) -> Option<ActuatorCommand> {
        let o = self.tick(deadline_ns, self.state, dt);
        let mut cmd = ActuatorCommand {
            header: Header {
                seq: 0,
                stamp_ns: deadline_ns,
            },
            plan_seq: o.plan_seq,
            dim: 2,
            mode: o.mode as u8,
            order: o.order,
            ..ActuatorCommand::default()
        };
        cmd.u[..2].copy_from_slice(&o.u);
        Some(cmd)
    }

    fn counters(&self) -> DacCounters {
        DacCounters {
            normal_ticks: self.mode_ticks[0],
            plan_tail_ticks: self.mode_ticks[1],
            safe_stop_ticks: self.mode_ticks[2],
            plans_adopted: self.plans_adopted,
            order_m0: self.order_counts[0],
            order_m1: self.order_counts[1],
            order_m2: self.order_counts[2],
            guard_ticks: 0,
            guard_stops: 0,
        }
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
            references: vec![[1.0, 0.0]; n],
        }
    }

    fn with_orders(orders: &[u8]) -> (stack_config::WheelchairConfig, Dac) {
        with_boundary(orders, Boundary::Continuous)
    }

    fn with_boundary(orders: &[u8], boundary: Boundary) -> (stack_config::WheelchairConfig, Dac) {
        let mut cfg = stack_config::default_wheelchair();
        cfg.dac.orders = orders.to_vec();
        cfg.dac.boundary = boundary;
        let d = Dac::new(&cfg.dac, &cfg.model, &PlanContract::of(&cfg.mpc));
        (cfg, d)
    }

    #[test]
    fn tail_and_safe_stop_hold_for_every_order() {
        for orders in [vec![0], vec![1], vec![2], vec![0, 1, 2]] {
            let (_, mut d) = with_orders(&orders);
            d.offer_plan(plan(0, 3));
            let st = |now: u64| Some(([0.5, 0.0], now));
            assert_eq!(
                d.tick(10 * MS, st(10 * MS), 1e-3).mode,
                DacMode::Normal,
                "{orders:?}"
            );
            assert_eq!(
                d.tick(150 * MS, st(150 * MS), 1e-3).mode,
                DacMode::PlanTail,
                "{orders:?}"
            );
            let o = d.tick(300 * MS, st(300 * MS), 1e-3);
            assert_eq!((o.mode, o.order), (DacMode::SafeStop, 0), "{orders:?}");
            assert_eq!(
                d.tick(301 * MS, None, 1e-3).mode,
                DacMode::SafeStop,
                "{orders:?}: no state"
            );
        }
    }

    /// Runs the DAC at 1 kHz over a sequence of plans and returns (t, u, order, new interval).
    fn waveform(
        orders: &[u8],
        boundary: Boundary,
        plans: &[Plan],
        until_ms: u64,
    ) -> Vec<(u64, [f64; 2], u8)> {
        let (_, mut d) = with_boundary(orders, boundary);
        let mut out = Vec::new();
        let mut next = 0;
        for t in 0..until_ms {
            let now = t * MS;
            while next < plans.len() && plans[next].start_ns <= now {
                d.offer_plan(plans[next].clone());
                next += 1;
            }
            let o = d.tick(now, Some(([0.8, 0.1], now)), 1e-3);
            out.push((now, o.u, o.order));
        }
        out
    }

    fn smooth_plan(p: u64, revise: f64) -> Plan {
        Plan {
            seq: p + 1,
            start_ns: p * 100 * MS,
            period_ns: 100 * MS,
            inputs: (0..10)
                .map(|j| {
                    let t = (p + j) as f64 * 0.1;
                    [
                        8.0 * (1.3 * t).sin() + revise * (p % 2) as f64,
                        6.0 * (0.9 * t).cos(),
                    ]
                })
                .collect(),
            references: vec![[1.0, 0.2]; 10],
        }
    }

    /// On the plan tail (one plan, samples never revised) the waveform has no jump at any boundary
    /// between intervals of order >= 1 and no kink at one between two m = 2 intervals.
    #[test]
    fn order_switches_on_the_tail_keep_each_orders_continuity() {
        for orders in [&[1u8][..], &[2], &[1, 2], &[0, 1, 2]] {
            let w = waveform(orders, Boundary::Fresh, &[smooth_plan(0, 0.0)], 1000);
            let step = 20.0 / 100.0 * 2.0; // largest sample change spread over one interval, with margin
            for k in 1..10 {
                let b = (k * 100) as usize; // first tick of interval k
                let (before, at, after) = (&w[b - 1], &w[b], &w[b + 1]);
                for i in 0..2 {
                    let jump = (at.1[i] - before.1[i]).abs();
                    if at.2 >= 1 && before.2 >= 1 {
                        assert!(
                            jump < step,
                            "interval {k}: m {}->{} jumps by {jump}",
                            before.2,
                            at.2
                        );
                    }
                    if at.2 == 2 && before.2 == 2 {
                        let (l, r) = (at.1[i] - before.1[i], after.1[i] - at.1[i]);
                        assert!(
                            (l - r).abs() < 0.02,
                            "interval {k}: m = 2 keeps the slope: {l} vs {r}"
                        );
                    }
                }
            }
        }
    }

    /// `fresh`: with plans that revise their samples, a boundary jump is never larger than the
    /// revision u(k|k) - u(k|k-1) plus one tick's slope, whatever orders are chosen.
    #[test]
    fn fresh_boundaries_jump_only_by_the_plan_revision() {
        let revise = 3.0;
        let plans: Vec<Plan> = (0..12).map(|p| smooth_plan(p, revise)).collect();
        let w = waveform(&[0, 1, 2], Boundary::Fresh, &plans, 1100);
        for k in 1..11usize {
            let b = k * 100;
            let (before, at) = (&w[b - 1], &w[b]);
            let jump = (at.1[0] - before.1[0]).abs();
            // m = 0 before: the staircase held u(k-1); otherwise the waveform had reached u(k|k-1).
            let held = plans[k - 1].inputs[if before.2 == 0 { 0 } else { 1 }][0];
            let revision = (plans[k].inputs[0][0] - held).abs();
            assert!(
                jump <= revision + 0.2,
                "interval {k}: jump {jump} > revision {revision}"
            );
        }
        // The staircase alone jumps at every boundary by the full sample step.
        let w0 = waveform(&[0], Boundary::Fresh, &plans, 1100);
        assert!(
            w0.windows(2)
                .map(|p| (p[1].1[0] - p[0].1[0]).abs())
                .fold(0.0, f64::max)
                > 0.5
        );
    }

    /// `continuous`: even with revised plans, an interval entered with m >= 1 never jumps, and the
    /// waveform is continuous inside every interval.
    #[test]
    fn continuous_boundaries_never_jump_into_m_ge_1() {
        let plans: Vec<Plan> = (0..12).map(|p| smooth_plan(p, 3.0)).collect();
        let w = waveform(&[0, 1, 2], Boundary::Continuous, &plans, 1100);
        let orders: std::collections::BTreeSet<u8> = w.iter().map(|x| x.2).collect();
        assert!(orders.len() >= 2, "the run switches orders: {orders:?}");
        let step = 0.5; // 20 N m over an interval of 100 ticks, with margin
        for pair in w.windows(2) {
            let (prev, cur) = (&pair[0], &pair[1]);
            let jump = (cur.1[0] - prev.1[0])
                .abs()
                .max((cur.1[1] - prev.1[1]).abs());
            let boundary = cur.0 % (100 * MS) == 0;
            if !boundary || cur.2 >= 1 {
                assert!(
                    jump < step,
                    "t = {} ms, m = {}: jump {jump}",
                    cur.0 / MS,
                    cur.2
                );
            }
        }
    }

    #[test]
    fn stale_state_means_safe_stop_on_the_estimate() {
        let cfg = stack_config::default_wheelchair();
        let mut d = Dac::new(&cfg.dac, &cfg.model, &PlanContract::of(&cfg.mpc));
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
        let mut d = Dac::new(&cfg.dac, &cfg.model, &PlanContract::of(&cfg.mpc));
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
