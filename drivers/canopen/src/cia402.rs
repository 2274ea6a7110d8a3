//! The CiA 402 (IEC 61800-7-201) power drive system state machine: the eight states decoded
//! from the statusword 0x6041 (bits 0-3, 5, 6: masks 0x4F and 0x6F), the device-control
//! commands encoded in the controlword 0x6040 (bits 0-3 and 7), the drive-side transitions
//! 0-16 of the profile's state diagram, and the master's next command towards Operation
//! enabled.
//!
//! Statusword bits: 0 ready to switch on, 1 switched on, 2 operation enabled, 3 fault,
//! 4 voltage enabled, 5 quick stop (active low), 6 switch on disabled, 7 warning, 9 remote.
//! Controlword bits: 0 switch on, 1 enable voltage, 2 quick stop (active low), 3 enable
//! operation, 7 fault reset (on the rising edge).

/// A state of the power drive system.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum State {
    /// Initialising; the drive leaves it by itself (transition 1).
    NotReadyToSwitchOn,
    /// Initialised, high voltage may be off.
    SwitchOnDisabled,
    /// Ready to switch on.
    ReadyToSwitchOn,
    /// Power stage switched on, no torque.
    SwitchedOn,
    /// Torque follows the set point.
    OperationEnabled,
    /// Quick stop ramp or hold.
    QuickStopActive,
    /// Reacting to a fault (braking); goes to Fault by itself (transition 14).
    FaultReactionActive,
    /// Faulted; left only by a fault reset (transition 15).
    Fault,
}

/// Every state, in the statusword table's order.
pub const STATES: [State; 8] = [
    State::NotReadyToSwitchOn,
    State::SwitchOnDisabled,
    State::ReadyToSwitchOn,
    State::SwitchedOn,
    State::OperationEnabled,
    State::QuickStopActive,
    State::FaultReactionActive,
    State::Fault,
];

impl State {
    /// Decodes the statusword (CiA 402 Table 30): `None` for a combination no state has.
    pub fn from_statusword(sw: u16) -> Option<State> {
        Some(match (sw & 0x4F, sw & 0x6F) {
            (0x00, _) => State::NotReadyToSwitchOn,
            (0x40, _) => State::SwitchOnDisabled,
            (_, 0x21) => State::ReadyToSwitchOn,
            (_, 0x23) => State::SwitchedOn,
            (_, 0x27) => State::OperationEnabled,
            (_, 0x07) => State::QuickStopActive,
            (0x0F, _) => State::FaultReactionActive,
            (0x08, _) => State::Fault,
            _ => return None,
        })
    }

    /// The statusword bits 0-6 a drive in this state reports (voltage enabled, bit 4, set where
    /// the power stage has voltage).
    pub fn statusword_bits(self) -> u16 {
        match self {
            State::NotReadyToSwitchOn => 0x00,
            State::SwitchOnDisabled => 0x40,
            State::ReadyToSwitchOn => 0x31,
            State::SwitchedOn => 0x33,
            State::OperationEnabled => 0x37,
            State::QuickStopActive => 0x17,
            State::FaultReactionActive => 0x1F,
            State::Fault => 0x08,
        }
    }

    /// The profile's name of the state (as in CiA 402 and the Python `canopen` package).
    pub fn name(self) -> &'static str {
        match self {
            State::NotReadyToSwitchOn => "NOT READY TO SWITCH ON",
            State::SwitchOnDisabled => "SWITCH ON DISABLED",
            State::ReadyToSwitchOn => "READY TO SWITCH ON",
            State::SwitchedOn => "SWITCHED ON",
            State::OperationEnabled => "OPERATION ENABLED",
            State::QuickStopActive => "QUICK STOP ACTIVE",
            State::FaultReactionActive => "FAULT REACTION ACTIVE",
            State::Fault => "FAULT",
        }
    }

    /// True where the drive produces torque from the set point.
    pub fn torque_enabled(self) -> bool {
        self == State::OperationEnabled
    }
}

/// A device-control command (CiA 402 Table 28).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// 0xxx x110: transitions 2, 6, 8.
    Shutdown,
    /// 0xxx 0111: transition 3 (and, as "disable operation", 5).
    SwitchOn,
    /// 0xxx 1111: transitions 4, 16 (and 3 + 4 from Ready to switch on).
    EnableOperation,
    /// 0xxx xx0x: transitions 7, 9, 10, 12.
    DisableVoltage,
    /// 0xxx x01x: transitions 7, 10, 11.
    QuickStop,
    /// Bit 7 set: a fault reset on its rising edge (transition 15).
    FaultReset,
}

impl Command {
    /// The controlword the master sends for the command (bits 4-6, 8-15 zero).
    pub fn controlword(self) -> u16 {
        match self {
            Command::Shutdown => 0x06,
            Command::SwitchOn => 0x07,
            Command::EnableOperation => 0x0F,
            Command::DisableVoltage => 0x00,
            Command::QuickStop => 0x02,
            Command::FaultReset => 0x80,
        }
    }

    /// Decodes a controlword: bit 7 set is [`Command::FaultReset`] (whether it resets depends
    /// on the edge); with bit 7 clear the table's don't-care bits make every controlword one
    /// command (bit 1 clear: disable voltage; bit 2 clear: quick stop; bit 0 clear: shutdown;
    /// bit 3 clear: switch on; else enable operation).
    pub fn from_controlword(cw: u16) -> Command {
        if cw & 0x80 != 0 {
            Command::FaultReset
        } else if cw & 0x02 == 0 {
            Command::DisableVoltage
        } else if cw & 0x04 == 0 {
            Command::QuickStop
        } else if cw & 0x01 == 0 {
            Command::Shutdown
        } else if cw & 0x08 == 0 {
            Command::SwitchOn
        } else {
            Command::EnableOperation
        }
    }
}

/// The quick stop option code 0x605A: what the quick stop does after the ramp.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QuickStopOption {
    /// Codes 1-3: brake, then to Switch on disabled (transition 12 by itself).
    ToSwitchOnDisabled,
    /// Codes 5-7: brake and stay in Quick stop active (transition 16 allowed).
    Stay,
}

/// The drive-side state machine.
#[derive(Debug, Clone)]
pub struct Machine {
    state: State,
    last_controlword: u16,
    option: QuickStopOption,
}

/// A transition taken, by its number in the profile's diagram.
pub type Transition = u8;

impl Machine {
    /// A drive just powered: Not ready to switch on (transition 0).
    pub fn new(option: QuickStopOption) -> Self {
        Self {
            state: State::NotReadyToSwitchOn,
            last_controlword: 0,
            option,
        }
    }

    /// The state.
    pub fn state(&self) -> State {
        self.state
    }

    /// The statusword bits 0-6.
    pub fn statusword_bits(&self) -> u16 {
        self.state.statusword_bits()
    }

    /// Applies a received controlword; returns the transitions taken (empty if none).
    pub fn on_controlword(&mut self, cw: u16) -> Vec<Transition> {
        let rising_reset = cw & 0x80 != 0 && self.last_controlword & 0x80 == 0;
        self.last_controlword = cw;
        use Command as C;
        use State as S;
        let (next, t): (State, &[Transition]) = match (self.state, Command::from_controlword(cw)) {
            (S::Fault, C::FaultReset) if rising_reset => (S::SwitchOnDisabled, &[15]),
            (_, C::FaultReset) => return vec![],
            (S::SwitchOnDisabled, C::Shutdown) => (S::ReadyToSwitchOn, &[2]),
            (S::ReadyToSwitchOn, C::SwitchOn) => (S::SwitchedOn, &[3]),
            (S::ReadyToSwitchOn, C::EnableOperation) => (S::OperationEnabled, &[3, 4]),
            (S::ReadyToSwitchOn, C::DisableVoltage | C::QuickStop) => (S::SwitchOnDisabled, &[7]),
            (S::SwitchedOn, C::EnableOperation) => (S::OperationEnabled, &[4]),
            (S::SwitchedOn, C::Shutdown) => (S::ReadyToSwitchOn, &[6]),
            (S::SwitchedOn, C::DisableVoltage | C::QuickStop) => (S::SwitchOnDisabled, &[10]),
            (S::OperationEnabled, C::SwitchOn) => (S::SwitchedOn, &[5]),
            (S::OperationEnabled, C::Shutdown) => (S::ReadyToSwitchOn, &[8]),
            (S::OperationEnabled, C::DisableVoltage) => (S::SwitchOnDisabled, &[9]),
            (S::OperationEnabled, C::QuickStop) => (S::QuickStopActive, &[11]),
            (S::QuickStopActive, C::DisableVoltage) => (S::SwitchOnDisabled, &[12]),
            (S::QuickStopActive, C::EnableOperation) if self.option == QuickStopOption::Stay => {
                (S::OperationEnabled, &[16])
            }
            _ => return vec![],
        };
        self.state = next;
        t.to_vec()
    }

    /// A fault was detected (transition 13 from any state but the fault states).
    pub fn on_fault(&mut self) -> Option<Transition> {
        match self.state {
            State::Fault | State::FaultReactionActive => None,
            _ => {
                self.state = State::FaultReactionActive;
                Some(13)
            }
        }
    }

    /// The drive's own transitions: 1 (initialised), 12 (quick stop ramp finished, option
    /// [`QuickStopOption::ToSwitchOnDisabled`]), 14 (fault reaction finished). `stopped`
    /// says the motor has come to rest.
    pub fn on_tick(&mut self, stopped: bool) -> Option<Transition> {
        let (next, t) = match self.state {
            State::NotReadyToSwitchOn => (State::SwitchOnDisabled, 1),
            State::QuickStopActive
                if stopped && self.option == QuickStopOption::ToSwitchOnDisabled =>
            {
                (State::SwitchOnDisabled, 12)
            }
            State::FaultReactionActive if stopped => (State::Fault, 14),
            _ => return None,
        };
        self.state = next;
        Some(t)
    }
}

/// The master's next controlword towards Operation enabled from a drive in `state` (with the
/// controlword it sent last, for the fault reset's rising edge); `None` where only waiting
/// helps (Not ready to switch on, Fault reaction active) or the goal is reached.
///
/// From Quick stop active it sends enable operation (transition 16, taken by a drive whose
/// quick stop option code keeps it there; one that goes to Switch on disabled by itself ignores
/// it), as the Python `canopen` package's `BaseNode402` does.
pub fn towards_operation_enabled(state: State, last_controlword: u16) -> Option<u16> {
    Some(match state {
        State::SwitchOnDisabled => Command::Shutdown.controlword(),
        State::ReadyToSwitchOn => Command::SwitchOn.controlword(),
        State::SwitchedOn => Command::EnableOperation.controlword(),
        State::QuickStopActive => Command::EnableOperation.controlword(),
        State::Fault if last_controlword & 0x80 != 0 => Command::DisableVoltage.controlword(),
        State::Fault => Command::FaultReset.controlword(),
        State::NotReadyToSwitchOn | State::FaultReactionActive | State::OperationEnabled => {
            return None;
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_state_decodes_from_its_own_statusword_with_any_high_bits() {
        for s in STATES {
            for high in [0x0000u16, 0x0080, 0x0200, 0xFF80] {
                assert_eq!(State::from_statusword(s.statusword_bits() | high), Some(s));
            }
        }
        // Ready to switch on with the quick stop bit clear is no state.
        assert_eq!(State::from_statusword(0x01), None);
    }

    #[test]
    fn every_controlword_command_encodes_and_decodes() {
        for c in [
            Command::Shutdown,
            Command::SwitchOn,
            Command::EnableOperation,
            Command::DisableVoltage,
            Command::QuickStop,
            Command::FaultReset,
        ] {
            assert_eq!(Command::from_controlword(c.controlword()), c);
        }
        // Don't-care bits: shutdown is 0xxx x110, quick-stop: 0xxx x01x.
        assert_eq!(Command::from_controlword(0x0E), Command::Shutdown);
        assert_eq!(Command::from_controlword(0x0B), Command::QuickStop);
        assert_eq!(Command::from_controlword(0x0D), Command::DisableVoltage);
    }

    #[test]
    fn fault_reset_needs_a_rising_edge() {
        let mut m = Machine::new(QuickStopOption::ToSwitchOnDisabled);
        m.on_tick(true);
        m.on_controlword(0x80);
        assert_eq!(m.on_fault(), Some(13));
        assert_eq!(m.on_tick(true), Some(14));
        // Bit 7 was already high: no edge, no reset.
        assert!(m.on_controlword(0x80).is_empty());
        assert_eq!(m.state(), State::Fault);
        assert!(m.on_controlword(0x00).is_empty());
        assert_eq!(m.on_controlword(0x80), vec![15]);
        assert_eq!(m.state(), State::SwitchOnDisabled);
    }
}
