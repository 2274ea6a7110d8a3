//! The samples of the safety chain: what the range sensor sees ([`RangeScan`]), what the guard
//! did ([`GuardEvent`]), the manoeuvre in progress ([`Manoeuvre`]), and what the launcher keeps
//! for a restarted process ([`Retained`]: the last manoeuvre and the last plant state).

use crate::samples::{Header, PlantState, SampleError, bad};
use iceoryx2::prelude::*;

/// Most beams in one [`RangeScan`].
pub const MAX_BEAMS: usize = 360;

/// A planar range scan in the chair's frame (angle 0 = straight ahead, positive = left), from the
/// sensor at the chair's centre. A beam without an echo reads `max_range_m`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct RangeScan {
    /// Header; the stamp is the instant of the measurement.
    pub header: Header,
    /// Angle of beam 0, rad.
    pub angle_min_rad: f64,
    /// Angle between beams, rad.
    pub angle_step_rad: f64,
    /// Range of a beam without an echo, m.
    pub max_range_m: f64,
    /// Valid beams.
    pub beams: u32,
    /// Padding, zero.
    pub _pad: u32,
    /// Ranges, m (first `beams` valid).
    pub ranges: [f64; MAX_BEAMS],
}

impl Default for RangeScan {
    fn default() -> Self {
        Self {
            header: Header::default(),
            angle_min_rad: 0.0,
            angle_step_rad: 0.0,
            max_range_m: 0.0,
            beams: 0,
            _pad: 0,
            ranges: [0.0; MAX_BEAMS],
        }
    }
}

impl RangeScan {
    /// The valid ranges.
    pub fn valid(&self) -> &[f64] {
        &self.ranges[..(self.beams as usize).min(MAX_BEAMS)]
    }

    /// Checks the geometry (1..=360 beams spanning at most a full turn, a range limit in
    /// (0, 1000] m) and that every range is finite and in [0, max].
    pub fn check(&self) -> Result<(), SampleError> {
        let (k, seq) = ("RangeScan", self.header.seq);
        if self.beams == 0 || self.beams as usize > MAX_BEAMS {
            return Err(bad(
                k,
                seq,
                "beams",
                format!("expected 1..={MAX_BEAMS}, found {}", self.beams),
            ));
        }
        let span = self.angle_step_rad * (self.beams - 1) as f64;
        let turn = std::f64::consts::TAU;
        if !(self.angle_min_rad.is_finite() && self.angle_min_rad.abs() <= turn) {
            return Err(bad(
                k,
                seq,
                "angle_min_rad",
                format!(
                    "expected a finite angle within one turn, found {}",
                    self.angle_min_rad
                ),
            ));
        }
        if !(self.angle_step_rad.is_finite() && self.angle_step_rad >= 0.0 && span <= turn + 1e-9) {
            return Err(bad(
                k,
                seq,
                "angle_step_rad",
                format!(
                    "expected >= 0 with the beams spanning at most one turn, found {}",
                    self.angle_step_rad
                ),
            ));
        }
        if !(self.max_range_m.is_finite() && self.max_range_m > 0.0 && self.max_range_m <= 1000.0) {
            return Err(bad(
                k,
                seq,
                "max_range_m",
                format!("expected (0, 1000] m, found {}", self.max_range_m),
            ));
        }
        match self
            .valid()
            .iter()
            .position(|r| !(r.is_finite() && (0.0..=self.max_range_m).contains(r)))
        {
            None => Ok(()),
            Some(i) => Err(bad(
                k,
                seq,
                "ranges",
                format!("entry {i} is {}, expected [0, max_range_m]", self.ranges[i]),
            )),
        }
    }

    /// The echo points in the chair's frame, `(x ahead, y left)`, m.
    pub fn points(&self) -> impl Iterator<Item = [f64; 2]> + '_ {
        self.valid()
            .iter()
            .enumerate()
            .filter(|(_, r)| **r < self.max_range_m)
            .map(|(i, r)| {
                let a = self.angle_min_rad + i as f64 * self.angle_step_rad;
                [r * a.cos(), r * a.sin()]
            })
    }
}

/// Why the guard intervened.
pub mod guard_reason {
    /// An obstacle within the stopping path plus the margin.
    pub const OBSTACLE: u8 = 1;
    /// No fresh range data.
    pub const STALE_RANGE: u8 = 2;
}

/// One guard intervention (published when it begins).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct GuardEvent {
    /// Header; the stamp is the tick the guard began to brake.
    pub header: Header,
    /// [`guard_reason`] code.
    pub reason: u8,
    /// Padding, zero.
    pub _pad: [u8; 3],
    /// Interventions so far including this one.
    pub count: u32,
    /// Speed v when it began, m/s.
    pub v: f64,
    /// Yaw rate ω when it began, rad/s.
    pub omega: f64,
    /// The smallest predicted clearance along the stopping path, m (infinite if none sensed).
    pub clearance_m: f64,
}

/// The manoeuvre in progress: the half-oval evasion of seed 000 §6 in path coordinates, as the
/// MPC's reference stage holds it. Published by the mpc every period; retained by the launcher
/// so a restarted mpc continues it.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct Manoeuvre {
    /// Header.
    pub header: Header,
    /// 1 while an evasion is in progress.
    pub active: u8,
    /// +1 left, -1 right.
    pub side: i8,
    /// Padding, zero.
    pub _pad: [u8; 2],
    /// Evasions started so far.
    pub evasions_started: u32,
    /// Along-track start, m.
    pub s_start_m: f64,
    /// Half the along-track length, m.
    pub half_length_m: f64,
    /// Lateral radius, m.
    pub radius_m: f64,
    /// Start of the half-oval a renewal keeps, m.
    pub prior_start_m: f64,
    /// Radius of the half-oval a renewal keeps, m (0: none).
    pub prior_radius_m: f64,
    /// Stamp of the BMI command that started the last evasion (never taken up again), ns.
    pub bmi_stamp_ns: u64,
}

impl Manoeuvre {
    /// Checks the codes and the geometry.
    pub fn check(&self) -> Result<(), SampleError> {
        let (k, seq) = ("Manoeuvre", self.header.seq);
        if self.active > 1 || !matches!(self.side, -1..=1) {
            return Err(bad(
                k,
                seq,
                "active",
                format!(
                    "expected active 0/1 and side -1..=1, found {}/{}",
                    self.active, self.side
                ),
            ));
        }
        let geometry = [
            self.s_start_m,
            self.half_length_m,
            self.radius_m,
            self.prior_start_m,
            self.prior_radius_m,
        ];
        if geometry.iter().any(|v| !v.is_finite())
            || self.half_length_m < 0.0
            || self.radius_m < 0.0
            || self.prior_radius_m < 0.0
        {
            return Err(bad(
                k,
                seq,
                "s_start_m",
                format!("expected finite geometry with non-negative sizes, found {geometry:?}"),
            ));
        }
        Ok(())
    }
}

/// What the launcher keeps of the running graph for a process that restarts: the last manoeuvre
/// the mpc published and the last plant state. The launcher is the one process whose death ends
/// the graph, so what it retains outlives any child.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct Retained {
    /// Header.
    pub header: Header,
    /// 1 when `manoeuvre` holds a sample.
    pub has_manoeuvre: u8,
    /// 1 when `state` holds a sample.
    pub has_state: u8,
    /// Padding, zero.
    pub _pad: [u8; 6],
    /// The last manoeuvre.
    pub manoeuvre: Manoeuvre,
    /// The last plant state.
    pub state: PlantState,
}

stamped!(RangeScan, GuardEvent, Manoeuvre, Retained);

#[cfg(test)]
mod tests {
    use super::*;

    fn scan() -> RangeScan {
        let mut s = RangeScan {
            angle_min_rad: -std::f64::consts::FRAC_PI_2,
            angle_step_rad: std::f64::consts::FRAC_PI_2,
            max_range_m: 5.0,
            beams: 3,
            ..RangeScan::default()
        };
        s.ranges[..3].copy_from_slice(&[1.0, 5.0, 2.0]);
        s
    }

    #[test]
    fn scan_points_are_in_the_chair_frame_and_skip_missing_echoes() {
        let s = scan();
        assert!(s.check().is_ok());
        let p: Vec<[f64; 2]> = s.points().collect();
        assert_eq!(p.len(), 2, "the beam at max range has no echo");
        assert!(
            (p[0][0]).abs() < 1e-12 && (p[0][1] + 1.0).abs() < 1e-12,
            "right"
        );
        assert!(
            (p[1][0]).abs() < 1e-12 && (p[1][1] - 2.0).abs() < 1e-12,
            "left"
        );
    }

    #[test]
    fn malformed_scans_are_errors() {
        let mut s = scan();
        s.ranges[1] = f64::NAN;
        assert_eq!(s.check().unwrap_err().field, "ranges");
        let mut s = scan();
        s.ranges[0] = 7.0;
        assert_eq!(s.check().unwrap_err().field, "ranges");
        let s = RangeScan {
            beams: 400,
            ..scan()
        };
        assert_eq!(s.check().unwrap_err().field, "beams");
        let s = RangeScan {
            angle_step_rad: 4.0,
            ..scan()
        };
        assert_eq!(s.check().unwrap_err().field, "angle_step_rad");
        let s = RangeScan {
            max_range_m: 0.0,
            ..scan()
        };
        assert_eq!(s.check().unwrap_err().field, "max_range_m");
        let m = Manoeuvre {
            side: 3,
            ..Manoeuvre::default()
        };
        assert!(m.check().is_err());
        let m = Manoeuvre {
            radius_m: f64::NAN,
            ..Manoeuvre::default()
        };
        assert!(m.check().is_err());
    }
}
