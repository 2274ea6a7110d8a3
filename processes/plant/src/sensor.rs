//! The simulated range sensor: a planar scanner at the chair's centre that sees the world's
//! visible obstacles, with range noise, lost echoes and lost scans, as `sensor/range` samples.
//! A real driver publishes the same sample from a real scanner.

use stack_config::{Obstacle, RangeSensorSection};
use stack_ipc::{Header, MAX_BEAMS, RangeScan};

/// The scanner and its noise generator.
#[derive(Debug, Clone)]
pub struct RangeSensor {
    cfg: RangeSensorSection,
    rng: u64,
    /// Scans produced (lost ones included).
    pub scans: u64,
    /// Scans lost to `scan_dropout`.
    pub lost: u64,
}

impl RangeSensor {
    /// The sensor of `cfg` (validated: 1..=360 beams, a field of view within a turn).
    pub fn new(cfg: RangeSensorSection) -> Self {
        Self {
            rng: cfg.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1,
            cfg,
            scans: 0,
            lost: 0,
        }
    }

    /// The scan period, ns.
    pub fn period_ns(&self) -> u64 {
        stack_ipc::clock::period_ns(self.cfg.rate_hz)
    }

    fn uniform(&mut self) -> f64 {
        // xorshift64*: deterministic, seeded by the config.
        self.rng ^= self.rng >> 12;
        self.rng ^= self.rng << 25;
        self.rng ^= self.rng >> 27;
        (self.rng.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn gaussian(&mut self) -> f64 {
        let (u1, u2) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// The scan at scenario time `t` from `pose` = (x, y, θ) among `obstacles`, stamped
    /// `stamp_ns`; None when the scan is lost.
    pub fn scan(
        &mut self,
        obstacles: &[Obstacle],
        pose: [f64; 3],
        t: f64,
        stamp_ns: u64,
    ) -> Option<RangeScan> {
        self.scans += 1;
        if self.cfg.scan_dropout > 0.0 && self.uniform() < self.cfg.scan_dropout {
            self.lost += 1;
            return None;
        }
        let n = self.cfg.beams.clamp(1, MAX_BEAMS);
        let fov = self.cfg.fov_deg.to_radians();
        let step = if n > 1 {
            // A full turn does not repeat its first beam.
            if self.cfg.fov_deg >= 360.0 {
                fov / n as f64
            } else {
                fov / (n - 1) as f64
            }
        } else {
            0.0
        };
        let mut s = RangeScan {
            header: Header { seq: 0, stamp_ns },
            angle_min_rad: if n > 1 { -fov / 2.0 } else { 0.0 },
            angle_step_rad: step,
            max_range_m: self.cfg.max_range_m,
            beams: n as u32,
            ..RangeScan::default()
        };
        let visible: Vec<&Obstacle> = obstacles.iter().filter(|o| t >= o.appear_at_s).collect();
        for i in 0..n {
            let a = pose[2] + s.angle_min_rad + i as f64 * step;
            let hit = ray_distance([pose[0], pose[1]], [a.cos(), a.sin()], &visible);
            let dropped = self.cfg.beam_dropout > 0.0 && self.uniform() < self.cfg.beam_dropout;
            s.ranges[i] = match hit {
                Some(r) if !dropped && r < self.cfg.max_range_m => {
                    let noisy = r + self.cfg.noise_m * self.gaussian();
                    noisy.clamp(0.0, self.cfg.max_range_m)
                }
                _ => self.cfg.max_range_m,
            };
        }
        Some(s)
    }
}

/// Distance along the unit ray from `p` in direction `d` to the nearest obstacle circle (0 when
/// `p` is inside one); None when it hits none.
pub fn ray_distance(p: [f64; 2], d: [f64; 2], obstacles: &[&Obstacle]) -> Option<f64> {
    let mut best: Option<f64> = None;
    for o in obstacles {
        let (cx, cy) = (o.x_m - p[0], o.y_m - p[1]);
        let proj = cx * d[0] + cy * d[1];
        let c2 = cx * cx + cy * cy;
        let r2 = o.radius_m * o.radius_m;
        if c2 <= r2 {
            return Some(0.0);
        }
        let disc = proj * proj - (c2 - r2);
        if proj <= 0.0 || disc < 0.0 {
            continue;
        }
        let t = proj - disc.sqrt();
        best = Some(best.map_or(t, |b: f64| b.min(t)));
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obstacle(x: f64, y: f64, r: f64) -> Obstacle {
        Obstacle {
            x_m: x,
            y_m: y,
            radius_m: r,
            appear_at_s: 1.0,
            intent: Default::default(),
        }
    }

    fn quiet() -> RangeSensorSection {
        RangeSensorSection {
            noise_m: 0.0,
            beam_dropout: 0.0,
            ..RangeSensorSection::default()
        }
    }

    #[test]
    fn sees_the_near_side_of_a_visible_obstacle_in_the_chair_frame() {
        let o = [obstacle(5.0, 0.0, 0.5)];
        let mut s = RangeSensor::new(quiet());
        assert!(
            s.scan(&o, [0.0, 0.0, 0.0], 0.5, 0)
                .unwrap()
                .points()
                .next()
                .is_none(),
            "not yet visible"
        );
        let scan = s.scan(&o, [0.0, 0.0, 0.0], 1.0, 7).unwrap();
        assert!(scan.check().is_ok());
        assert_eq!((scan.beams, scan.header.stamp_ns), (271, 7));
        let nearest = scan
            .points()
            .map(|p| p[0].hypot(p[1]))
            .fold(f64::INFINITY, f64::min);
        assert!((nearest - 4.5).abs() < 1e-9, "{nearest}");
        // Turned left by 90 degrees, the obstacle is to the chair's right (negative y).
        let scan = s
            .scan(&o, [0.0, 0.0, std::f64::consts::FRAC_PI_2], 1.0, 8)
            .unwrap();
        let p = scan
            .points()
            .min_by(|a, b| a[0].hypot(a[1]).total_cmp(&b[0].hypot(b[1])))
            .unwrap();
        assert!(p[0].abs() < 1e-9 && (p[1] + 4.5).abs() < 1e-9, "{p:?}");
        // Behind the chair, outside the 270 degree field of view: unseen.
        let scan = s
            .scan(&[obstacle(-5.0, 0.0, 0.3)], [0.0, 0.0, 0.0], 1.0, 9)
            .unwrap();
        assert!(scan.points().next().is_none());
    }

    #[test]
    fn noise_and_dropout_are_seeded_and_bounded() {
        let o = [obstacle(3.0, 0.0, 0.5)];
        let noisy = RangeSensorSection {
            noise_m: 0.02,
            beam_dropout: 0.3,
            scan_dropout: 0.2,
            ..RangeSensorSection::default()
        };
        let run = || {
            let mut s = RangeSensor::new(noisy);
            (0..200)
                .map(|k| s.scan(&o, [0.0, 0.0, 0.0], 1.0, k))
                .collect::<Vec<_>>()
        };
        let (a, b) = (run(), run());
        assert_eq!(a, b, "deterministic for a seed");
        let lost = a.iter().filter(|s| s.is_none()).count();
        assert!(
            (20..=60).contains(&lost),
            "about 20 % of 200 scans lost: {lost}"
        );
        let ahead: Vec<f64> = a.iter().flatten().map(|s| s.ranges[135]).collect();
        let echoes: Vec<f64> = ahead.iter().copied().filter(|r| *r < 8.0).collect();
        assert!(echoes.len() > ahead.len() / 2 && echoes.len() < ahead.len());
        assert!(echoes.iter().all(|r| (r - 2.5).abs() < 0.15), "{echoes:?}");
    }
}
