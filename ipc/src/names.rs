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
    /// The root (or a folder above it) could be changed by another user.
    #[error("ipc root `{root}`: {problem}; use a private directory of yours (--ipc-root)")]
    Unsafe {
        /// The root.
        root: String,
        /// What is wrong.
        problem: String,
    },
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

    /// The root a graph uses: the command line's, else the config's, else
    /// [`Self::default_root`].
    pub fn root_from(cli: Option<&str>, config: Option<&str>) -> String {
        cli.or(config)
            .map(str::to_string)
            .unwrap_or_else(Self::default_root)
    }

    /// The graph named by the command line's overrides over the config's `ipc` section.
    pub fn resolve(
        cli_instance: Option<&str>,
        config_instance: &str,
        cli_root: Option<&str>,
        config_root: Option<&str>,
    ) -> Result<Self, NameError> {
        Self::new(
            cli_instance.unwrap_or(config_instance),
            &Self::root_from(cli_root, config_root),
        )
    }

    /// The default iceoryx2 root of this user: `$XDG_RUNTIME_DIR/stack-iceoryx2/` when that is
    /// a private directory of the user, else `/tmp/stack-iceoryx2-<uid>/`.
    pub fn default_root() -> String {
        // SAFETY: getuid(2) has no failure mode.
        let uid = unsafe { libc::getuid() };
        if let Some(x) = std::env::var_os("XDG_RUNTIME_DIR") {
            let p = std::path::Path::new(&x);
            use std::os::unix::fs::MetadataExt;
            let private = p
                .metadata()
                .is_ok_and(|m| m.is_dir() && m.uid() == uid && m.mode() & 0o077 == 0);
            if private && p.is_absolute() && !p.to_string_lossy().contains(' ') {
                return format!("{}/stack-iceoryx2/", p.display());
            }
        }
        format!("/tmp/stack-iceoryx2-{uid}/")
    }

    /// Creates the root if it is missing (mode 0700) and checks that no other user can change
    /// it: the root and every folder above it must belong to this user or to root, and may be
    /// writable by others only with the sticky bit (as /tmp is).
    pub fn prepare_root(&self) -> Result<(), NameError> {
        use std::os::unix::fs::{DirBuilderExt, MetadataExt};
        let unsafe_root = |problem: String| NameError::Unsafe {
            root: self.root.clone(),
            problem,
        };
        let root = std::path::Path::new(&self.root);
        if !root.exists() {
            std::fs::DirBuilder::new()
                .recursive(true)
                .mode(0o700)
                .create(root)
                .map_err(|e| unsafe_root(format!("cannot create it: {e}")))?;
        }
        // SAFETY: getuid(2) has no failure mode.
        let uid = unsafe { libc::getuid() };
        let mut dir = Some(root);
        let mut first = true;
        while let Some(d) = dir {
            let m = d
                .metadata()
                .map_err(|e| unsafe_root(format!("{}: {e}", d.display())))?;
            if !m.is_dir() {
                return Err(unsafe_root(format!("{} is not a directory", d.display())));
            }
            if m.uid() != uid && m.uid() != 0 {
                return Err(unsafe_root(format!(
                    "{} belongs to uid {}, not to you (uid {uid})",
                    d.display(),
                    m.uid()
                )));
            }
            let others_write = m.mode() & 0o022 != 0;
            let sticky = m.mode() & 0o1000 != 0;
            if others_write && (first || !sticky) {
                return Err(unsafe_root(format!(
                    "{} is writable by others (mode {:o})",
                    d.display(),
                    m.mode() & 0o7777
                )));
            }
            first = false;
            dir = d.parent();
        }
        Ok(())
    }

    /// The iceoryx2 configuration of this graph: its own file prefix and root path.
    pub fn iceoryx_config(&self) -> Config {
        let mut config = Config::default();
        // Both were validated in `new`.
        if let Ok(prefix) = FileName::new(self.file_prefix().as_bytes()) {
            config.global.prefix = prefix;
        }
        if let Ok(root) = Path::new(self.root.as_bytes()) {
            config.global.set_root_path(&root);
        }
        config
    }

    /// [`Self::iceoryx_config`] as an iceoryx2 config file (TOML): written as
    /// `config/iceoryx2.toml` in the current folder, it lets the upstream `iox2` CLI see this
    /// instance (`iox2 service list`, `iox2 service hz`).
    pub fn iceoryx_config_file(&self) -> Result<String, toml::ser::Error> {
        let body = toml::to_string(&self.iceoryx_config())?;
        Ok(format!(
            "# iceoryx2 config of graph instance `{}` (root {}), written by `stack iox2-config`:\n\
             # the upstream `iox2` CLI reads ./config/iceoryx2.toml.\n\n{body}",
            self.instance, self.root
        ))
    }

    /// The full service name of `topic` in this graph: `<instance>/<topic>`.
    pub fn service(&self, topic: &str) -> String {
        format!("{}/{}", self.instance, topic)
    }

    /// The prefix every shared-memory and static file of this graph starts with: the instance
    /// and a `-`, which no instance name contains, so instance `relp` never matches `relp_b`.
    pub fn file_prefix(&self) -> String {
        format!("{}-", self.instance)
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
        assert_eq!(c.global.prefix.as_bytes(), b"t42-");
    }

    /// The file iceoryx2 itself reads back gives this graph's prefix and root.
    #[test]
    fn the_config_file_is_read_back_by_iceoryx2() {
        let root = std::env::temp_dir().join(format!("stack-iox2cfg-{}", std::process::id()));
        let g = GraphId::new("wc_cfg", &root.display().to_string()).unwrap();
        let text = g.iceoryx_config_file().unwrap();
        std::fs::create_dir_all(&root).unwrap();
        let path = root.join("iceoryx2.toml");
        std::fs::write(&path, text).unwrap();
        let file = iceoryx2::prelude::FilePath::new(path.display().to_string().as_bytes()).unwrap();
        let back = Config::from_file(&file).expect("iceoryx2 reads the file");
        let want = g.iceoryx_config();
        assert_eq!(back.global.prefix, want.global.prefix);
        assert_eq!(back.global.root_path(), want.global.root_path());
        assert_eq!(back.global.prefix.as_bytes(), b"wc_cfg-");
        // Another instance's file differs (so the test can fail).
        let other = GraphId::new("wc_other", &root.display().to_string()).unwrap();
        assert_ne!(other.iceoryx_config().global.prefix, back.global.prefix);
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn no_instance_prefix_is_a_prefix_of_another() {
        let a = GraphId::new("relp", "/tmp/x").unwrap();
        let b = GraphId::new("relp_b", "/tmp/x").unwrap();
        assert!(!b.file_prefix().starts_with(&a.file_prefix()));
        assert!(!a.file_prefix().starts_with(&b.file_prefix()));
    }

    #[test]
    fn roots_others_can_change_are_refused() {
        use std::os::unix::fs::PermissionsExt;
        let base = std::env::temp_dir().join(format!("stack-root-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        let root = base.join("private");
        let g = GraphId::new("t1", &root.display().to_string()).unwrap();
        g.prepare_root().unwrap();
        let mode = std::fs::metadata(&root).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o700, "created private");
        std::fs::set_permissions(&root, std::fs::Permissions::from_mode(0o777)).unwrap();
        let e = g.prepare_root().unwrap_err().to_string();
        assert!(
            e.contains("writable by others") && e.contains("private"),
            "{e}"
        );
        std::fs::set_permissions(&root, std::fs::Permissions::from_mode(0o700)).unwrap();
        // A folder above it that others can write without the sticky bit.
        std::fs::set_permissions(&base, std::fs::Permissions::from_mode(0o777)).unwrap();
        assert!(g.prepare_root().is_err());
        std::fs::set_permissions(&base, std::fs::Permissions::from_mode(0o1777)).unwrap();
        assert!(g.prepare_root().is_ok(), "sticky like /tmp");
        // Owned by another user (only root can make one here).
        // SAFETY: getuid(2) and chown(2) on a path of this test.
        if unsafe { libc::getuid() } == 0 {
            let c = std::ffi::CString::new(root.display().to_string()).unwrap();
            assert_eq!(unsafe { libc::chown(c.as_ptr(), 4242, 4242) }, 0);
            let e = g.prepare_root().unwrap_err().to_string();
            assert!(e.contains("belongs to uid 4242"), "{e}");
        }
        let _ = std::fs::remove_dir_all(&base);
    }
}
