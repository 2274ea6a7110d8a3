//! Reference generation (seed 000 §6): drive straight along the path; on a BMI command 1 / -1
//! evade along a half-oval to that side whose lateral radius follows the command's value; 0
//! continues. An outer pure-pursuit law turns the geometric path into (v, omega) references, so
//! position errors are corrected by the velocity-tracking MPC.

use stack_config::ReferenceSection;

/// Pose `[x, y, theta]`.
pub type Pose = [f64; 3];

/// A half-oval evasion: lateral offset `side * b * sqrt(1 - ((s - s0 - a) / a)^2)` for
/// `s in [s0, s0 + 2a]` along the path. A renewed evasion also keeps the half-oval it renewed
/// (`prior_*`, same length and side) and follows the larger of the two offsets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Evasion {
    /// Along-track start, m.
    pub s_start: f64,
    /// Half the along-track length, m.
    pub half_length: f64,
    /// Lateral radius, m.
    pub radius: f64,
    /// +1 left, -1 right.
    pub side: f64,
    /// Start of the renewed half-oval, m (when `prior_radius` > 0).
    pub prior_start: f64,
    /// Radius of the renewed half-oval, m (0: none).
    pub prior_radius: f64,
}

/// |offset| of one half-oval.
fn oval(s: f64, s_start: f64, a: f64, b: f64) -> f64 {
    let u = (s - s_start - a) / a;
    if u.abs() >= 1.0 || b <= 0.0 {
        0.0
    } else {
        b * (1.0 - u * u).sqrt()
    }
}

impl Evasion {
    /// A fresh half-oval.
    pub fn new(s_start: f64, half_length: f64, radius: f64, side: f64) -> Self {
        Self {
            s_start,
            half_length,
            radius,
            side,
            prior_start: 0.0,
            prior_radius: 0.0,
        }
    }

    /// Lateral offset of the evasion path at along-track position `s`.
    pub fn offset(&self, s: f64) -> f64 {
        let a = self.half_length;
        let own = oval(s, self.s_start, a, self.radius);
        self.side * own.max(oval(s, self.prior_start, a, self.prior_radius))
    }

    /// Along-track end, m.
    pub fn s_end(&self) -> f64 {
        let own = self.s_start + 2.0 * self.half_length;
        if self.prior_radius > 0.0 {
            own.max(self.prior_start + 2.0 * self.half_length)
        } else {
            own
        }
    }
}

/// The reference path (a straight line through the start pose) and the evasion state.
#[derive(Debug, Clone)]
pub struct ReferenceGenerator {
    cfg: ReferenceSection,
    origin: [f64; 2],
    heading: f64,
    /// The evasion in progress, if any.
    pub evasion: Option<Evasion>,
    /// Evasions started (or renewed) so far.
    pub evasions_started: u32,
    /// Evasion commands ignored (to the other side while an evasion was in progress).
    pub ignored: u32,
}

impl ReferenceGenerator {
    /// A generator for the straight path through `start` (its position and heading).
    pub fn new(cfg: ReferenceSection, start: Pose) -> Self {
        Self {
            cfg,
            origin: [start[0], start[1]],
            heading: start[2],
            evasion: None,
            evasions_started: 0,
            ignored: 0,
        }
    }

    /// Path coordinates (along-track s, lateral e; left positive) of a world position.
    pub fn to_path(&self, x: f64, y: f64) -> (f64, f64) {
        let (dx, dy) = (x - self.origin[0], y - self.origin[1]);
        let (c, s) = (self.heading.cos(), self.heading.sin());
        (dx * c + dy * s, -dx * s + dy * c)
    }

    /// World position of path coordinates (s, e).
    pub fn to_world(&self, s: f64, e: f64) -> [f64; 2] {
        let (c, sn) = (self.heading.cos(), self.heading.sin());
        [
            self.origin[0] + s * c - e * sn,
            self.origin[1] + s * sn + e * c,
        ]
    }

    /// Lateral offset of the reference path at along-track `s`.
    pub fn lateral_offset(&self, s: f64) -> f64 {
        self.evasion.map(|e| e.offset(s)).unwrap_or(0.0)
    }

    /// Handles one BMI command at `pose`: class 1 / -1 starts an evasion to that side with
    /// lateral radius `min + value * (max - min)`. Returns true if an evasion started.
    ///
    /// A command while an evasion is in progress: to the same side it renews the evasion from
    /// here (the user still sees an obstacle): a new half-oval starts here and the path follows
    /// the larger of it and the one in progress, so the reference stays continuous and the chair
    /// stays out for another whole half-oval; to the other side it is ignored (counted in
    /// `ignored`): turning across the path while passing an obstacle would steer into it.
    pub fn on_bmi(&mut self, class: i8, value: f64, pose: &Pose) -> bool {
        if !(class == 1 || class == -1) {
            return false;
        }
        let (s, _) = self.to_path(pose[0], pose[1]);
        let v = value.clamp(0.0, 1.0);
        let radius = self.cfg.evasion_radius_min_m
            + v * (self.cfg.evasion_radius_max_m - self.cfg.evasion_radius_min_m);
        let a = 0.5 * self.cfg.evasion_length_m;
        let evasion = match self.evasion {
            None => Evasion::new(s, a, radius, class as f64),
            Some(e) if e.side != class as f64 => {
                self.ignored += 1;
                return false;
            }
            Some(e) => {
                // Keep whichever of the current two half-ovals is the farther out here.
                let own = oval(s, e.s_start, a, e.radius);
                let prior = oval(s, e.prior_start, a, e.prior_radius);
                let (prior_start, prior_radius) = if own >= prior {
                    (e.s_start, e.radius)
                } else {
                    (e.prior_start, e.prior_radius)
                };
                Evasion {
                    prior_start,
                    prior_radius,
                    ..Evasion::new(s, a, radius, e.side)
                }
            }
        };
        self.evasion = Some(evasion);
        self.evasions_started += 1;
        true
    }

    /// Ends the evasion once the chair has passed it.
    pub fn update(&mut self, pose: &Pose) {
        if let Some(e) = self.evasion {
            let (s, _) = self.to_path(pose[0], pose[1]);
            if s > e.s_end() {
                self.evasion = None;
            }
        }
    }

    /// Pure pursuit: the (v, omega) reference at `pose`, steering towards the path point one
    /// look-ahead ahead (curvature 2 sin(alpha) / distance). `stop` gives (0, 0).
    pub fn pursuit(&self, pose: &Pose, stop: bool) -> [f64; 2] {
        if stop {
            return [0.0, 0.0];
        }
        let (s, _) = self.to_path(pose[0], pose[1]);
        let st = s + self.cfg.lookahead_m;
        let target = self.to_world(st, self.lateral_offset(st));
        let (dx, dy) = (target[0] - pose[0], target[1] - pose[1]);
        let dist = (dx * dx + dy * dy).sqrt().max(1e-6);
        let alpha = wrap_angle(dy.atan2(dx) - pose[2]);
        // Slow down while the target is far off the heading (sharp turns), never below 30 %.
        let v = self.cfg.cruise_speed_mps * alpha.cos().max(0.3);
        let omega = (v * 2.0 * alpha.sin() / dist)
            .clamp(-self.cfg.max_yaw_rate_radps, self.cfg.max_yaw_rate_radps);
        [v, omega]
    }

    /// References r_1 .. r_N for the MPC: pure pursuit rolled forward along the ideal unicycle
    /// motion (eq. 2) at the plan period `dt`; `r[j]` is the reference of x(k+j+1|k).
    pub fn horizon(&self, pose: &Pose, n: usize, dt: f64, stop: bool) -> Vec<[f64; 2]> {
        let mut p = *pose;
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            let r = self.pursuit(&p, stop);
            out.push(r);
            p = [
                p[0] + dt * r[0] * p[2].cos(),
                p[1] + dt * r[0] * p[2].sin(),
                p[2] + dt * r[1],
            ];
        }
        out
    }
}

/// Wraps an angle to (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut w = a % t;
    if w > std::f64::consts::PI {
        w -= t;
    } else if w <= -std::f64::consts::PI {
        w += t;
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    fn generator() -> ReferenceGenerator {
        ReferenceGenerator::new(
            stack_config::default_wheelchair().reference,
            [0.0, 0.0, 0.0],
        )
    }

    #[test]
    fn straight_path_without_command() {
        let g = generator();
        let r = g.pursuit(&[1.0, 0.0, 0.0], false);
        assert!((r[0] - 1.0).abs() < 1e-12 && r[1].abs() < 1e-12);
        // Off to the left: steer right (negative omega) to correct the position error.
        let r = g.pursuit(&[1.0, 0.5, 0.0], false);
        assert!(r[1] < 0.0);
        assert_eq!(g.pursuit(&[1.0, 0.5, 0.0], true), [0.0, 0.0]);
    }

    #[test]
    fn half_oval_evasion_follows_command() {
        let cfg = stack_config::default_wheelchair().reference;
        let mut g = generator();
        assert!(!g.on_bmi(0, 1.0, &[2.0, 0.0, 0.0]));
        assert!(g.on_bmi(1, 0.5, &[2.0, 0.0, 0.0]));
        assert!(
            !g.on_bmi(-1, 0.5, &[2.5, 0.0, 0.0]),
            "no turning across the path in the middle of an evasion"
        );
        assert_eq!(g.ignored, 1);
        let e = g.evasion.unwrap();
        let b =
            cfg.evasion_radius_min_m + 0.5 * (cfg.evasion_radius_max_m - cfg.evasion_radius_min_m);
        let mid = 2.0 + 0.5 * cfg.evasion_length_m;
        assert!(
            (e.offset(mid) - b).abs() < 1e-12,
            "peak at the middle, to the left"
        );
        assert_eq!(e.offset(2.0 + cfg.evasion_length_m + 0.1), 0.0);
        // An ellipse: (s - mid)^2 / a^2 + e^2 / b^2 = 1.
        let s = mid + 0.3 * cfg.evasion_length_m / 2.0;
        let a = cfg.evasion_length_m / 2.0;
        assert!((((s - mid) / a).powi(2) + (e.offset(s) / b).powi(2) - 1.0).abs() < 1e-12);
        // Pursuit turns left at the start.
        assert!(g.pursuit(&[2.0, 0.0, 0.0], false)[1] > 0.0);
        g.update(&[2.0 + cfg.evasion_length_m + 0.01, 0.0, 0.0]);
        assert!(g.evasion.is_none());
        // Right evasion.
        assert!(g.on_bmi(-1, 1.0, &[10.0, 0.0, 0.0]));
        assert!(g.evasion.unwrap().offset(10.0 + a) < 0.0);
    }

    /// A same-side command during an evasion renews it, continuously. Dropping it leaves a
    /// confirmed evasion "not taken up" (in the EEG graph: a decision at 3.7 s starts an evasion
    /// far before the obstacle, the decision at 6.8 s comes while it is in progress, and the
    /// first evasion brings the chair back to the path right at the obstacle).
    #[test]
    fn a_same_side_command_during_an_evasion_renews_it_without_a_jump() {
        let cfg = stack_config::default_wheelchair().reference;
        let mut g = generator();
        assert!(g.on_bmi(1, 0.5, &[1.0, 0.0, 0.0]));
        let first = g.evasion.unwrap();
        let at = 1.0 + 0.8 * cfg.evasion_length_m; // on the way back to the path
        let before = g.lateral_offset(at);
        assert!(g.on_bmi(1, 0.5, &[at, before, 0.0]));
        assert_eq!(g.evasions_started, 2);
        let after = g.lateral_offset(at);
        assert!(
            (after - before).abs() < 1e-9,
            "continuous: {before} -> {after}"
        );
        // The renewed evasion keeps the chair out well past where the first one ended.
        let later = first.s_end() + 1.0;
        assert_eq!(first.offset(later), 0.0);
        assert!(g.lateral_offset(later) > 0.5, "{}", g.lateral_offset(later));
        // Renewed a second time by a weaker command at the top: still continuous, and out for
        // a whole half-oval more.
        let top = g.evasion.unwrap().s_start + g.evasion.unwrap().half_length;
        let peak = g.lateral_offset(top);
        assert!(g.on_bmi(1, 0.0, &[top, peak, 0.0]));
        assert!((g.lateral_offset(top) - peak).abs() < 1e-9);
        assert!(g.lateral_offset(top + cfg.evasion_length_m * 0.9) > 0.0);
    }

    #[test]
    fn horizon_rolls_forward() {
        let g = generator();
        let r = g.horizon(&[0.0, 0.0, 0.0], 10, 0.1, false);
        assert_eq!(r.len(), 10);
        assert!(r.iter().all(|x| (x[0] - 1.0).abs() < 1e-12));
    }

    #[test]
    fn angles_wrap() {
        assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-15);
    }
}
