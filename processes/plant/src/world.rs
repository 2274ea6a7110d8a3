//! The world: circular obstacles that may appear during the run, the chair as a disc, clearance
//! and collision counting (a collision is counted once per contact, on its rising edge).

use stack_config::Obstacle;

/// Obstacles and the collision bookkeeping of one run.
#[derive(Debug, Clone)]
pub struct World {
    obstacles: Vec<Obstacle>,
    chair_radius: f64,
    in_contact: Vec<bool>,
    /// Collisions counted so far.
    pub collisions: u32,
    /// Smallest clearance to a visible obstacle so far, m (infinite before any is visible).
    pub min_clearance: f64,
}

/// A contact that began in this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Index of the obstacle.
    pub obstacle: usize,
    /// Penetration depth, m (>= 0).
    pub penetration: f64,
}

impl World {
    /// A world with `obstacles` and a chair disc of `chair_radius`.
    pub fn new(obstacles: Vec<Obstacle>, chair_radius: f64) -> Self {
        let n = obstacles.len();
        Self {
            obstacles,
            chair_radius,
            in_contact: vec![false; n],
            collisions: 0,
            min_clearance: f64::INFINITY,
        }
    }

    /// Clearance of the chair at (x, y) to obstacle `o`: centre distance minus both radii.
    pub fn clearance_to(&self, o: &Obstacle, x: f64, y: f64) -> f64 {
        ((x - o.x_m).powi(2) + (y - o.y_m).powi(2)).sqrt() - o.radius_m - self.chair_radius
    }

    /// Updates contacts and clearances for the chair at (x, y) at scenario time `t`; returns the
    /// current clearance to the nearest visible obstacle and the contacts that began now.
    pub fn update(&mut self, t: f64, x: f64, y: f64) -> (f64, Vec<Contact>) {
        let mut nearest = f64::INFINITY;
        let mut began = Vec::new();
        for (i, o) in self.obstacles.iter().enumerate() {
            if t < o.appear_at_s {
                continue;
            }
            let c = self.clearance_to(o, x, y);
            nearest = nearest.min(c);
            let touching = c < 0.0;
            if touching && !self.in_contact[i] {
                self.collisions += 1;
                began.push(Contact {
                    obstacle: i,
                    penetration: -c,
                });
            }
            self.in_contact[i] = touching;
        }
        self.min_clearance = self.min_clearance.min(nearest);
        (nearest, began)
    }

    /// Continues the bookkeeping of an earlier run: its collision count and smallest clearance.
    pub fn resume(&mut self, collisions: u32, min_clearance: f64) {
        self.collisions = collisions;
        if min_clearance.is_finite() {
            self.min_clearance = min_clearance;
        }
    }

    /// True while any obstacle is touched.
    pub fn in_contact(&self) -> bool {
        self.in_contact.iter().any(|&c| c)
    }

    /// The obstacles.
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn collision_counted_once_per_contact_and_only_when_visible() {
        let o = Obstacle {
            x_m: 5.0,
            y_m: 0.0,
            radius_m: 0.5,
            appear_at_s: 1.0,
            intent: Default::default(),
        };
        let mut w = World::new(vec![o], 0.3);
        // Not yet visible: overlapping but no collision.
        let (c, b) = w.update(0.5, 5.0, 0.0);
        assert!(c.is_infinite() && b.is_empty());
        assert_eq!(w.collisions, 0);
        let (c, _) = w.update(1.0, 3.0, 0.0);
        assert!((c - 1.2).abs() < 1e-12);
        let (_, b) = w.update(1.1, 4.5, 0.0);
        assert_eq!(b.len(), 1);
        assert!((b[0].penetration - 0.3).abs() < 1e-12);
        w.update(1.2, 4.6, 0.0);
        assert_eq!(w.collisions, 1, "still the same contact");
        w.update(1.3, 3.0, 0.0);
        w.update(1.4, 4.5, 0.0);
        assert_eq!(w.collisions, 2);
        assert!((w.min_clearance - (-0.4)).abs() < 1e-12);
    }
}
