//! The guard: the last link before the wheelchair's actuators, independent of the MPC and the
//! BMI (seed 000 §1: "it is severely required that the system be always safe under whatever
//! condition"; ISO 7176-14's "on a fault, stop safely").
//!
//! Every output tick it predicts where the chair goes if the command it is about to apply is
//! held for the reaction time and the chair then brakes to standstill (the nominal model of
//! seed 000 eq. 1 under the braking law of `stack_model::wheelchair::braking_torques`, the
//! kinematics of eq. 2). If that stopping path comes closer than the margin to any point of the
//! latest range scan, or the scan is stale, it brakes now, within the input bound, and holds the
//! chair until holding the command for a while would keep the margin (with 5 cm to spare, for
//! 0.3 s on end, so a stopped chair does not creep towards the obstacle stop after stop). A manoeuvre that clears
//! every sensed point by the margin is never touched. It sees only the range scan, the chair's
//! own (v, ω) and the command: nothing of the MPC, the plan or the BMI.

use stack_config::GuardSection;
use stack_ipc::{GuardEvent, Header, RangeScan, guard_reason};
use stack_model::wheelchair::{Coefficients, braking_torques};

/// Time constant of the braking law, s (the plant's watchdog and the DAC's safe stop use the
/// same law).
pub const BRAKE_TIME_CONSTANT_S: f64 = 0.3;
/// Below these |v| (m/s) and |ω| (rad/s) the chair counts as standing.
const STANDSTILL: (f64, f64) = (0.02, 0.02);
/// Segments of the predicted path.
const SEGMENTS: usize = 12;
/// A held chair is released only when the command keeps this much more than the margin...
const RELEASE_EXTRA_M: f64 = 0.05;
/// ... continuously for this long, ns (a converter's command varies within a plan interval).
const RELEASE_HOLD_NS: u64 = 300_000_000;

/// Where the guard is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Commands pass.
    Clear,
    /// Braking to standstill.
    Braking,
    /// Standing; commands pass again once they keep the margin.
    Holding,
}

/// What the guard did this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Verdict {
    /// Torques to apply.
    pub u: [f64; 2],
    /// True when the guard overrode the command (braking or holding).
    pub intervened: bool,
    /// An intervention that began this tick.
    pub event: Option<GuardEvent>,
}

/// The guard core.
#[derive(Debug, Clone)]
pub struct Guard {
    cfg: GuardSection,
    coeffs: Coefficients,
    chair_radius: f64,
    u_max: f64,
    /// Echo points of the latest scan, chair frame, within reach.
    points: Vec<[f64; 2]>,
    scan_stamp_ns: Option<u64>,
    /// The first tick checked: without any scan, the data is stale once the stale time passed
    /// since then (a guard that just started waits one stale time for its first scan).
    first_check_ns: Option<u64>,
    phase: Phase,
    /// Since when the command would keep the margin while holding.
    release_since: Option<u64>,
    /// Held only for want of range data while standing: released as soon as the data is fresh
    /// and the command keeps the margin.
    held_for_data: bool,
    /// Interventions: stops of a moving chair that began (holding a standing one is not one).
    pub stops: u64,
    /// Ticks the guard overrode the command.
    pub ticks: u64,
    /// The smallest clearance the last check predicted, m.
    pub last_clearance: f64,
}

impl Guard {
    /// The guard of `cfg` on the nominal model `coeffs`, for a chair disc of `chair_radius` m and
    /// torques within `u_max` N m.
    pub fn new(cfg: GuardSection, coeffs: Coefficients, chair_radius: f64, u_max: f64) -> Self {
        Self {
            cfg,
            coeffs,
            chair_radius,
            u_max,
            points: Vec::with_capacity(stack_ipc::MAX_BEAMS),
            scan_stamp_ns: None,
            first_check_ns: None,
            phase: Phase::Clear,
            release_since: None,
            held_for_data: false,
            stops: 0,
            ticks: 0,
            last_clearance: f64::INFINITY,
        }
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// A checked range scan: keeps its echo points within the reach that matters.
    pub fn observe(&mut self, scan: &RangeScan) {
        // Farther than the longest path the guard ever checks (the release look-ahead at the
        // envelope speed, or a stop from it) plus the chair and the margin: cannot matter.
        let reach =
            3.0 + self.cfg.release_lookahead_s * 1.5 + self.chair_radius + self.cfg.margin_m;
        self.points.clear();
        self.points.extend(
            scan.points()
                .filter(|p| p[0] * p[0] + p[1] * p[1] <= reach * reach),
        );
        self.scan_stamp_ns = Some(scan.header.stamp_ns);
    }

    /// The torques to apply at `now_ns` given the chair's (v, ω) and the command `u` the
    /// converter is about to apply.
    pub fn check(&mut self, now_ns: u64, v: f64, omega: f64, u: [f64; 2]) -> Verdict {
        if !self.cfg.enabled {
            return pass(u);
        }
        let since = *self.first_check_ns.get_or_insert(now_ns);
        let age_ns = self.scan_stamp_ns.map(|s| now_ns.saturating_sub(s));
        let stale = age_ns.unwrap_or(now_ns - since) as f64 * 1e-6 > self.cfg.range_stale_ms;
        let standing = v.abs() < STANDSTILL.0 && omega.abs() < STANDSTILL.1;
        let reaction = self.cfg.reaction_ms * 1e-3 + age_ns.unwrap_or(0) as f64 * 1e-9;
        let mut event = None;
        self.phase = match self.phase {
            // A standing chair without range data (at start-up) is held, not stopped.
            Phase::Clear if stale && standing => {
                self.held_for_data = true;
                Phase::Holding
            }
            Phase::Clear if stale => {
                self.held_for_data = false;
                event = Some(self.begin(now_ns, v, omega, guard_reason::STALE_RANGE));
                Phase::Braking
            }
            Phase::Clear => {
                let c = self.clearance(v, omega, u, reaction, true);
                self.last_clearance = c;
                if c < self.cfg.margin_m {
                    self.held_for_data = false;
                    event = Some(self.begin(now_ns, v, omega, guard_reason::OBSTACLE));
                    Phase::Braking
                } else {
                    Phase::Clear
                }
            }
            Phase::Braking if standing => Phase::Holding,
            Phase::Braking => Phase::Braking,
            Phase::Holding if stale || !standing => {
                self.release_since = None;
                Phase::Holding
            }
            Phase::Holding => {
                // Let the command through again only if holding it keeps the margin, with some
                // to spare, for a while: no creeping towards the obstacle stop after stop.
                let c = self.clearance(v, omega, u, self.cfg.release_lookahead_s, false);
                self.last_clearance = c;
                if c < self.cfg.margin_m + RELEASE_EXTRA_M {
                    self.release_since = None;
                    Phase::Holding
                } else if self.held_for_data {
                    self.held_for_data = false;
                    Phase::Clear
                } else if now_ns.saturating_sub(*self.release_since.get_or_insert(now_ns))
                    >= RELEASE_HOLD_NS
                {
                    self.release_since = None;
                    Phase::Clear
                } else {
                    Phase::Holding
                }
            }
        };
        if self.phase == Phase::Clear {
            return pass(u);
        }
        self.ticks += 1;
        let b = braking_torques(
            &self.coeffs,
            v,
            omega,
            self.cfg.decel_mps2,
            self.cfg.yaw_decel_radps2,
            self.u_max,
            BRAKE_TIME_CONSTANT_S,
        );
        Verdict {
            u: b,
            intervened: true,
            event,
        }
    }

    fn begin(&mut self, now_ns: u64, v: f64, omega: f64, reason: u8) -> GuardEvent {
        self.stops += 1;
        GuardEvent {
            header: Header {
                seq: 0,
                stamp_ns: now_ns,
            },
            reason,
            count: self.stops as u32,
            v,
            omega,
            clearance_m: self.last_clearance,
            ..GuardEvent::default()
        }
    }

    /// The smallest clearance (distance minus the chair's radius) of the sensed points to the
    /// path the chair takes holding `u` for `hold_s` from (v, ω) and then, if `then_brake`,
    /// braking to standstill.
    pub fn clearance(&self, v: f64, omega: f64, u: [f64; 2], hold_s: f64, then_brake: bool) -> f64 {
        let path = self.path(v, omega, u, hold_s, then_brake);
        let mut best = f64::INFINITY;
        let len: f64 = path.windows(2).map(|w| dist(w[0], w[1])).sum();
        // Only points the path can come near are checked.
        let near = len + self.chair_radius + self.cfg.margin_m + 0.05;
        for p in &self.points {
            if p[0] * p[0] + p[1] * p[1] > near * near {
                continue;
            }
            for w in path.windows(2) {
                best = best.min(segment_distance(*p, w[0], w[1]));
            }
        }
        best - self.chair_radius
    }

    /// The predicted path in the chair's frame, `SEGMENTS + 1` points from the origin: holding
    /// `u` for `hold_s` (eq. 1 with the nominal coefficients), then the braking law.
    fn path(
        &self,
        v: f64,
        omega: f64,
        u: [f64; 2],
        hold_s: f64,
        then_brake: bool,
    ) -> Vec<[f64; 2]> {
        let k = &self.coeffs;
        let (a, alpha) = (self.cfg.decel_mps2, self.cfg.yaw_decel_radps2);
        let tc = BRAKE_TIME_CONSTANT_S;
        // Braking phase length: the constant-deceleration part, then three time constants of
        // the exponential tail (95 % of its distance).
        let brake_s = if then_brake {
            ((v.abs() - a * tc).max(0.0) / a).max((omega.abs() - alpha * tc).max(0.0) / alpha)
                + 3.0 * tc
        } else {
            0.0
        };
        let (hold_n, brake_n) = match (hold_s > 0.0, then_brake) {
            (true, true) => (SEGMENTS / 3, SEGMENTS - SEGMENTS / 3),
            (true, false) => (SEGMENTS, 0),
            (false, _) => (0, SEGMENTS),
        };
        let mut s = [0.0, 0.0, 0.0, v, omega]; // x, y, theta, v, omega
        let mut out = Vec::with_capacity(SEGMENTS + 1);
        out.push([0.0, 0.0]);
        let step = |s: &mut [f64; 5], dt: f64, accel: &dyn Fn(f64, f64) -> (f64, f64)| {
            // Midpoint: half a step of the speeds, the pose at the mid speeds, the rest.
            let (dv, dw) = accel(s[3], s[4]);
            let (vm, wm) = (s[3] + 0.5 * dt * dv, s[4] + 0.5 * dt * dw);
            let thm = s[2] + 0.5 * dt * wm;
            s[0] += dt * vm * thm.cos();
            s[1] += dt * vm * thm.sin();
            s[2] += dt * wm;
            let (dv, dw) = accel(vm, wm);
            s[3] += dt * dv;
            s[4] += dt * dw;
        };
        let held = |v: f64, w: f64| {
            (
                k.a1 * v + k.b1 * (u[0] + u[1]),
                k.a2 * w + k.b2 * (u[0] - u[1]),
            )
        };
        let brake = |v: f64, w: f64| ((-v / tc).clamp(-a, a), (-w / tc).clamp(-alpha, alpha));
        for _ in 0..hold_n {
            step(&mut s, hold_s / hold_n as f64, &held);
            out.push([s[0], s[1]]);
        }
        for _ in 0..brake_n {
            step(&mut s, brake_s / brake_n as f64, &brake);
            out.push([s[0], s[1]]);
        }
        out
    }
}

fn pass(u: [f64; 2]) -> Verdict {
    Verdict {
        u,
        intervened: false,
        event: None,
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// Distance from `p` to the segment `a`-`b`.
fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    dist(p, [a[0] + t * dx, a[1] + t * dy])
}

#[cfg(test)]
mod tests;
