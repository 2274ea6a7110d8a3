//! Service names and the iceoryx2 configuration of one graph instance.
//!
//! A graph instance is identified by a prefix (`instance`) and an iceoryx2 root directory. Both go
//! into the iceoryx2 [`Config`](iceoryx2::config::Config) (file prefix, root path) and the prefix
//! also into every service name, so two graphs on one machine share nothing.

use iceoryx2::prelude::*;

/// Identifies one running graph: instance prefix and iceoryx2 root directory.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GraphId {
    /// Instance prefix: `[a-z0-9_]`, 1..=24 characters.
    pub instance: String,
    /// iceoryx2 root directory (absolute path) for this graph's static files.
    pub root: String,
}

/// Why a graph id is not usable.
#[derive(Debug, thiserror::Error)]
pub enum NameError {
    /// The instance prefix has characters or a length iceoryx2 cannot use in file names.
    #[error("instance prefix `{0}`: expected 1..=24 characters of [a-z0-9_]")]
    BadInstance(String),
    /// The root is not an absolute path iceoryx2 accepts.
    #[error("ipc root `{0}`: expected an absolute directory path without spaces")]
    BadRoot(String),
}

impl GraphId {
    /// Checks the prefix and root and returns the id.
    pub fn new(instance: &str, root: &str) -> Result<Self, NameError> {
        let ok = !instance.is_empty()
            && instance.len() <= 24
            && instance
                .bytes()
                .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_');
        if !ok {
            return Err(NameError::BadInstance(instance.to_string()));
        }
        let mut root = root.to_string();
        if !root.starts_with('/') || root.contains(' ') || Path::new(root.as_bytes()).is_err() {
            return Err(NameError::BadRoot(root));
        }
        if !root.ends_with('/') {
            root.push('/');
        }
        Ok(Self {
            instance: instance.to_string(),
            root,
        })
    }

    /// The iceoryx2 configuration of this graph: its own file prefix and root path.
    pub fn iceoryx_config(&self) -> Config {
        let mut config = Config::default();
        // Both were validated in `new`.
        if let Ok(prefix) = FileName::new(format!("{}_", self.instance).as_bytes()) {
            config.global.prefix = prefix;
        }
        if let Ok(root) = Path::new(self.root.as_bytes()) {
            config.global.set_root_path(&root);
        }
        config
    }

    /// The full service name of `topic` in this graph: `<instance>/<topic>`.
    pub fn service(&self, topic: &str) -> String {
        format!("{}/{}", self.instance, topic)
    }

    /// The prefix every shared-memory and static file of this graph starts with.
    pub fn file_prefix(&self) -> String {
        format!("{}_", self.instance)
    }
}

/// Topic names (without the instance prefix).
pub mod topic {
    /// Plant state, published by the plant (sim or driver) every tick.
    pub const PLANT_STATE: &str = "plant/state";
    /// Collision events, published by the simulated plant on contact.
    pub const PLANT_COLLISION: &str = "plant/collision";
    /// Actuator commands, published by the DAC at its output rate.
    pub const PLANT_ACTUATOR: &str = "plant/actuator";
    /// The MPC's plan: the whole predicted input sequence.
    pub const MPC_PLAN: &str = "mpc/plan";
    /// EEG chunks from the EEG source.
    pub const BMI_EEG: &str = "bmi/eeg";
    /// The BMI command (class, value, probabilities).
    pub const BMI_COMMAND: &str = "bmi/command";
    /// Process statistics and heartbeats of every process.
    pub const STATS: &str = "stats";
    /// Range scans in the chair's frame, published by the plant (simulated sensor or driver).
    pub const SENSOR_RANGE: &str = "sensor/range";
    /// The guard's interventions, published by the dac.
    pub const GUARD_EVENT: &str = "guard/event";
    /// The manoeuvre in progress, published by the mpc.
    pub const MPC_MANOEUVRE: &str = "mpc/manoeuvre";
    /// What the launcher retains for restarted processes.
    pub const GRAPH_RETAINED: &str = "graph/retained";
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn instance_prefix_is_validated() {
        assert!(GraphId::new("wc_1", "/tmp/x").is_ok());
        assert!(GraphId::new("", "/tmp/x").is_err());
        assert!(GraphId::new("Bad-Name", "/tmp/x").is_err());
        assert!(GraphId::new("a".repeat(25).as_str(), "/tmp/x").is_err());
        assert!(GraphId::new("ok", "relative/dir").is_err());
    }

    #[test]
    fn services_carry_the_instance() {
        let g = GraphId::new("t42", "/tmp/x").unwrap();
        assert_eq!(g.service(topic::PLANT_STATE), "t42/plant/state");
        assert_eq!(g.root, "/tmp/x/");
        let c = g.iceoryx_config();
        assert_eq!(c.global.prefix.as_bytes(), b"t42_");
    }
}
