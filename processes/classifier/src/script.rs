//! The scripted BMI source: the command active at scenario time t.

use stack_config::ScriptedCommand;
use stack_ipc::{BmiCommand, Header, bmi_flags};

/// Scripted commands, sorted by start time.
#[derive(Debug, Clone)]
pub struct Script {
    commands: Vec<ScriptedCommand>,
}

impl Script {
    /// A script of `commands` (any order).
    pub fn new(mut commands: Vec<ScriptedCommand>) -> Self {
        commands.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        Self { commands }
    }

    /// (class, value) at scenario time `t`: the latest command that started at or before `t` and
    /// is still held; (0, 0) otherwise.
    pub fn at(&self, t: f64) -> (i8, f64) {
        self.commands
            .iter()
            .rev()
            .find(|c| c.at_s <= t && t < c.at_s + c.hold_s)
            .map(|c| (c.class, c.value))
            .unwrap_or((0, 0.0))
    }

    /// The command the scripted source publishes at scenario time `t`, stamped `stamp_ns`: the
    /// graph's classifier process and the scenario runner both send exactly this.
    pub fn command(&self, t: f64, stamp_ns: u64) -> BmiCommand {
        let (class, value) = self.at(t);
        BmiCommand {
            header: Header { seq: 0, stamp_ns },
            class,
            flags: bmi_flags::SCRIPTED,
            value,
            probabilities: probabilities(class),
            ..BmiCommand::default()
        }
    }
}

/// Class probabilities (0, 1, -1) of a scripted command: certain.
pub fn probabilities(class: i8) -> [f64; 3] {
    match class {
        1 => [0.0, 1.0, 0.0],
        -1 => [0.0, 0.0, 1.0],
        _ => [1.0, 0.0, 0.0],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_are_held_for_their_duration() {
        let s = Script::new(vec![
            ScriptedCommand {
                at_s: 5.0,
                class: -1,
                value: 0.2,
                hold_s: 1.0,
            },
            ScriptedCommand {
                at_s: 3.0,
                class: 1,
                value: 0.7,
                hold_s: 0.5,
            },
        ]);
        assert_eq!(s.at(2.9), (0, 0.0));
        assert_eq!(s.at(3.0), (1, 0.7));
        assert_eq!(s.at(3.49), (1, 0.7));
        assert_eq!(s.at(3.5), (0, 0.0));
        assert_eq!(s.at(5.5), (-1, 0.2));
        assert_eq!(probabilities(-1), [0.0, 0.0, 1.0]);
    }
}
