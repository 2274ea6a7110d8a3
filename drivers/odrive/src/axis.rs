//! An ODrive axis's registers as the driver reads them (firmware 0.5.x `ODriveEnums`): the axis
//! states it requests and the axis error bits it maps to a fault.

/// `AXIS_STATE_IDLE`: the motor is off (zero torque).
pub const STATE_IDLE: u32 = 1;
/// `AXIS_STATE_CLOSED_LOOP_CONTROL`.
pub const STATE_CLOSED_LOOP: u32 = 8;
/// `CONTROL_MODE_TORQUE_CONTROL`.
pub const CONTROL_MODE_TORQUE: u32 = 1;

/// The 0.5.x `AxisError` bits and their names.
pub const AXIS_ERRORS: [(u32, &str); 8] = [
    (0x1, "INVALID_STATE"),
    (0x800, "WATCHDOG_TIMER_EXPIRED"),
    (0x1000, "MIN_ENDSTOP_PRESSED"),
    (0x2000, "MAX_ENDSTOP_PRESSED"),
    (0x4000, "ESTOP_REQUESTED"),
    (0x20000, "HOMING_WITHOUT_ENDSTOP"),
    (0x40000, "OVER_TEMP"),
    (0x80000, "UNKNOWN_POSITION"),
];

/// `AXIS_ERROR_WATCHDOG_TIMER_EXPIRED`.
pub const ERROR_WATCHDOG_TIMER_EXPIRED: u32 = 0x800;

/// The names of the bits set in `error` (unknown bits as hex).
pub fn error_names(error: u32) -> String {
    let mut names: Vec<String> = AXIS_ERRORS
        .iter()
        .filter(|(bit, _)| error & bit != 0)
        .map(|(_, n)| (*n).to_string())
        .collect();
    let unknown = AXIS_ERRORS.iter().fold(error, |e, (bit, _)| e & !bit);
    if unknown != 0 {
        names.push(format!("0x{unknown:x}"));
    }
    if names.is_empty() {
        "none".into()
    } else {
        names.join("|")
    }
}

/// What the driver makes of an axis's error register.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Health {
    /// No error.
    Ok,
    /// Only the watchdog expired (the link or the driver paused): cleared and re-armed on
    /// recovery without operator action.
    WatchdogExpired,
    /// Any other error: a drive fault, latched until the driver restarts (an operator clears it).
    Fault(u32),
}

/// Maps an `axisN.error` value to the driver's view.
pub fn health(error: u32) -> Health {
    match error {
        0 => Health::Ok,
        ERROR_WATCHDOG_TIMER_EXPIRED => Health::WatchdogExpired,
        e => Health::Fault(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_are_named_and_mapped() {
        assert_eq!(error_names(0), "none");
        assert_eq!(error_names(0x800), "WATCHDOG_TIMER_EXPIRED");
        assert_eq!(error_names(0x40001), "INVALID_STATE|OVER_TEMP");
        assert_eq!(error_names(0x40 | 0x4000), "ESTOP_REQUESTED|0x40");
        assert_eq!(health(0), Health::Ok);
        assert_eq!(health(0x800), Health::WatchdogExpired);
        assert_eq!(health(0x800 | 0x40000), Health::Fault(0x40800));
    }
}
