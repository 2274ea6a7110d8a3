//! `stack deploy CONFIG --systemd DIR`: systemd unit files for a graph on a target PC. The
//! launcher is one service that owns its children (they share its control group and die with
//! it); systemd stops it with SIGTERM to the launcher alone (`KillMode=mixed`), so the launcher
//! stops the graph in its order (the plant brakes to rest) before the rest of the group is
//! killed. The unit carries the real-time limits the config's `[processes.NAME.realtime]` need
//! (`LimitRTPRIO`, `LimitMEMLOCK`), absolute paths of the config, of `stack` and of every
//! process binary, and the graph's instance and iceoryx2 root as its environment. The graph runs
//! as a user of its own (`DynamicUser=yes`) with a private IPC root, so no other user's process
//! can reach it (the trust boundary: docs/operating/faults.md).

use crate::binaries;
use stack_config::{AnyConfig, Common};
use std::path::{Path, PathBuf};

/// What `deploy` wrote.
pub struct Written {
    /// The service unit.
    pub unit: PathBuf,
    /// The README beside it.
    pub readme: PathBuf,
}

fn absolute(p: &Path, what: &str) -> Result<PathBuf, String> {
    std::fs::canonicalize(p).map_err(|e| format!("{what} {}: {e}", p.display()))
}

/// A systemd value must not break its line or start an expansion.
fn unit_safe(what: &str, s: &str) -> Result<(), String> {
    if s.chars()
        .any(|c| c.is_control() || c == '%' || c == '$' || c == '"' || c == '\\' || c == ' ')
    {
        return Err(format!(
            "{what}: expected a path without spaces, quotes, '%', '$' or '\\' (systemd would split or expand it), found {s:?}"
        ));
    }
    Ok(())
}

/// What the unit names, resolved to absolute paths and checked for systemd.
struct Deployment<'a> {
    /// The config's common sections.
    common: Common<'a>,
    /// The graph instance.
    instance: String,
    /// The iceoryx2 root.
    root: String,
    /// The config file.
    config_abs: PathBuf,
    /// The `stack` binary.
    stack: PathBuf,
    /// The working directory of the service.
    workdir: PathBuf,
    /// Every process's binary, by process name.
    bins: Vec<(String, PathBuf)>,
    /// The directory the unit goes into.
    dir_abs: PathBuf,
}

/// Writes `stack-<instance>.service` and `README.md` into `dir` (created if missing).
pub fn systemd(
    cfg: &AnyConfig,
    config: &Path,
    dir: &Path,
    instance: Option<&str>,
) -> Result<Written, String> {
    let d = Deployment::resolve(cfg.common(), config, dir, instance)?;
    for w in d.unreadable() {
        eprintln!("{w}");
    }
    let unit_name = format!("stack-{}.service", d.instance);
    let unit = dir.join(&unit_name);
    std::fs::write(&unit, d.unit_text())
        .map_err(|e| format!("{}: cannot write: {e}", unit.display()))?;
    let readme = dir.join("README.md");
    std::fs::write(
        &readme,
        readme_text(&unit_name, &d.instance, &d.root, &d.config_abs),
    )
    .map_err(|e| format!("{}: cannot write: {e}", readme.display()))?;
    Ok(Written { unit, readme })
}

impl<'a> Deployment<'a> {
    /// Resolves the instance, root and paths of the unit and checks that systemd can take them;
    /// creates `dir` once everything else checked out.
    fn resolve(
        common: Common<'a>,
        config: &Path,
        dir: &Path,
        instance: Option<&str>,
    ) -> Result<Self, String> {
        let file = config.display().to_string();
        let instance = instance.unwrap_or(&common.ipc.instance).to_string();
        let root = common
            .ipc
            .root
            .clone()
            .unwrap_or_else(|| format!("/run/stack-{instance}/"));
        // The same checks a launch makes (instance characters, root absolute).
        stack_ipc::GraphId::new(&instance, &root).map_err(|e| format!("{file}: {e}"))?;
        let config_abs = absolute(config, "CONFIG")?;
        let stack = absolute(
            &std::env::current_exe().map_err(|e| format!("cannot find the stack binary: {e}"))?,
            "the stack binary",
        )?;
        let workdir = absolute(Path::new("."), "the working directory")?;
        let mut bins = Vec::new();
        for (name, spec) in common.processes {
            let b = absolute(&binaries::resolve(&file, name, spec)?, "a process binary")?;
            bins.push((name.clone(), b));
        }
        for (what, p) in [
            ("CONFIG", &config_abs),
            ("the stack binary", &stack),
            ("the working directory", &workdir),
        ] {
            unit_safe(what, &p.display().to_string())?;
        }
        for (name, b) in &bins {
            unit_safe(
                &format!("processes.{name}.binary"),
                &b.display().to_string(),
            )?;
        }
        unit_safe("ipc.root", &root)?;
        let dir_abs = absolute(dir_or_create(dir)?, "--systemd")?;
        unit_safe("--systemd", &dir_abs.display().to_string())?;
        Ok(Self {
            common,
            instance,
            root,
            config_abs,
            stack,
            workdir,
            bins,
            dir_abs,
        })
    }

    /// The highest real-time priority of the config's processes (0: none).
    fn max_priority(&self) -> u32 {
        self.common
            .processes
            .values()
            .filter_map(|p| p.realtime.as_ref())
            .map(|r| r.priority)
            .max()
            .unwrap_or(0)
    }

    /// The service's PATH: the directories of `stack` and of the process binaries, then the
    /// system's.
    fn path_dirs(&self) -> Vec<String> {
        let mut path_dirs: Vec<String> = Vec::new();
        for d in std::iter::once(&self.stack)
            .chain(self.bins.iter().map(|(_, b)| b))
            .filter_map(|p| p.parent())
        {
            let d = d.display().to_string();
            if !path_dirs.contains(&d) {
                path_dirs.push(d);
            }
        }
        path_dirs.extend(["/usr/local/bin", "/usr/bin", "/bin"].map(String::from));
        path_dirs
    }

    /// The unit file's text.
    fn unit_text(&self) -> String {
        self.unit_comments() + &self.unit_sections()
    }

    /// The comments that open the unit: where it came from, the binaries, the run length and
    /// why there is no scheduling policy.
    fn unit_comments(&self) -> String {
        let mut u = String::new();
        u += &format!(
            "# Written by `stack deploy` from {}; edit the config and deploy again.\n",
            self.config_abs.display()
        );
        u += "# Process binaries, resolved now (the launcher finds them the same way through PATH):\n";
        for (name, b) in &self.bins {
            u += &format!("#   {name} = {}\n", b.display());
        }
        if let Some(d) = self.common.graph.duration_s {
            u += &format!(
                "# graph.duration_s = {d}: the service ends (exit 0, not restarted) after {d} s;\n# remove it from the config for a graph that runs until stopped.\n"
            );
        }
        u += "# No CPUSchedulingPolicy: every process applies its own [processes.NAME.realtime] to its\n";
        u += "# loop thread; the launcher and the other processes stay SCHED_OTHER (children would\n";
        u += "# inherit the launcher's policy).\n\n";
        u
    }

    /// The `[Unit]`, `[Service]` and `[Install]` sections.
    fn unit_sections(&self) -> String {
        let (instance, root) = (&self.instance, &self.root);
        let run_dir = root
            .trim_end_matches('/')
            .strip_prefix("/run/")
            .map(str::to_string);
        let mut u = String::new();
        u += "[Unit]\n";
        u += &format!(
            "Description=stack control graph {} (instance {instance})\n",
            self.common.graph.name.replace(['%', '\n'], " ")
        );
        u += &format!(
            "Documentation=file://{}/README.md\n",
            self.dir_abs.display()
        );
        u += "After=local-fs.target\n";
        u += "StartLimitIntervalSec=60\nStartLimitBurst=5\n\n";
        u += "[Service]\n";
        u += "Type=exec\n";
        u += &format!("Environment=STACK_INSTANCE={instance}\n");
        u += &format!("Environment=STACK_IPC_ROOT={root}\n");
        u += &format!("Environment=PATH={}\n", self.path_dirs().join(":"));
        if let Some(rd) = &run_dir {
            // systemd creates the root (0700) before the start and removes it after the stop.
            u += &format!("RuntimeDirectory={rd}\nRuntimeDirectoryMode=0700\n");
        }
        u += &format!("WorkingDirectory={}\n", self.workdir.display());
        u += "UMask=0077\n";
        u += "# The graph runs as a user of its own, made for the service: its processes and its files\n";
        u += "# (the IPC root, /dev/shm) are out of every other user's reach, and RemoveIPC removes\n";
        u += "# what it leaves. It reads the binaries and the config and writes only where it must.\n";
        u += "DynamicUser=yes\nNoNewPrivileges=yes\nProtectSystem=strict\nProtectHome=read-only\nPrivateTmp=yes\n";
        for dir in self.writable_dirs(run_dir.is_some()) {
            u += &format!("ReadWritePaths={}\n", dir.display());
        }
        u += &format!(
            "ExecStartPre={} check {}\n",
            self.stack.display(),
            self.config_abs.display()
        );
        u += &format!(
            "ExecStart={} launch {} --instance ${{STACK_INSTANCE}} --ipc-root ${{STACK_IPC_ROOT}}\n",
            self.stack.display(),
            self.config_abs.display()
        );
        u += "KillMode=mixed\nKillSignal=SIGTERM\nTimeoutStopSec=15\n";
        u += "Restart=on-failure\nRestartSec=2\n";
        u += "# Exit 2 is bad input (config, arguments, a required real-time setting refused).\n";
        u += "RestartPreventExitStatus=2\n";
        u += &format!(
            "LimitRTPRIO={}\nLimitMEMLOCK=infinity\n\n",
            self.max_priority()
        );
        u += "[Install]\nWantedBy=multi-user.target\n";
        u
    }
}

impl Deployment<'_> {
    /// The folders the service writes besides its runtime directory: the IPC root when it is
    /// not under /run (systemd makes that one), and the folder of the run's recording.
    fn writable_dirs(&self, root_is_runtime_dir: bool) -> Vec<PathBuf> {
        let mut dirs = Vec::new();
        if !root_is_runtime_dir {
            dirs.push(PathBuf::from(self.root.trim_end_matches('/')));
        }
        if self.common.recorder.enabled
            && let Some(path) = &self.common.recorder.path
        {
            let file = self.workdir.join(path);
            if let Some(parent) = file.parent() {
                dirs.push(parent.to_path_buf());
            }
        }
        dirs
    }

    /// The paths the service user must read that another user cannot: a warning each (the
    /// unit is still written: the operator may install elsewhere or use `User=` instead).
    fn unreadable(&self) -> Vec<String> {
        let mut paths: Vec<&Path> = vec![&self.stack, &self.config_abs, &self.workdir];
        paths.extend(self.bins.iter().map(|(_, b)| b.as_path()));
        paths
            .into_iter()
            .filter(|p| !readable_by_others(p))
            .map(|p| {
                format!(
                    "stack deploy: warning: {} is not readable by other users, so the unit's DynamicUser cannot read it: install it where every user can, or replace DynamicUser=yes with User=",
                    p.display()
                )
            })
            .collect()
    }
}

/// Whether a user other than the owner (and not in its group) can read `p`: every folder above
/// it searchable by others, the path itself readable by them.
fn readable_by_others(p: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    let mode = |q: &Path| {
        std::fs::metadata(q)
            .map(|m| m.permissions().mode())
            .unwrap_or(0)
    };
    p.ancestors()
        .skip(1)
        .all(|d| d.as_os_str().is_empty() || mode(d) & 0o001 != 0)
        && mode(p) & 0o004 != 0
}

fn dir_or_create(dir: &Path) -> Result<&Path, String> {
    std::fs::create_dir_all(dir)
        .map_err(|e| format!("--systemd {}: cannot create: {e}", dir.display()))?;
    Ok(dir)
}

fn readme_text(unit: &str, instance: &str, root: &str, config: &Path) -> String {
    format!(
        "# {unit}\n\n\
         Written by `stack deploy` for the graph of `{config}` (instance `{instance}`, iceoryx2\n\
         root `{root}`).\n\n\
         ```sh\n\
         sudo cp {unit} /etc/systemd/system/\n\
         sudo systemctl daemon-reload\n\
         sudo systemctl enable --now {unit}\n\
         journalctl -u {unit} -f                 # the launcher's and every process's output\n\
         sudo stack top {config} --instance {instance} --ipc-root {root}\n\
         sudo systemctl stop {unit}              # SIGTERM to the launcher: the graph stops in order\n\
         ```\n\n\
         - The launcher owns the graph: every process is its child in the unit's control group and\n  \
           dies with it. `KillMode=mixed` sends the stop's SIGTERM to the launcher alone, which stops\n  \
           the processes (the plant brakes to rest first); whatever is left after `TimeoutStopSec`\n  \
           is killed.\n\
         - `Restart=on-failure`: a graph that failed (exit 1) or ended degraded (exit 3) starts\n  \
           again; exit 2 (bad config, a required real-time setting refused) does not.\n\
         - `DynamicUser=yes`: the graph runs as a user systemd makes for the service, so its\n  \
           processes and its files (the IPC root, /dev/shm, mode 0600) are out of every other\n  \
           user's reach; `stack top` needs root (`sudo stack top ...`) to read them. The binaries\n  \
           and the config must be readable by every user (`stack deploy` warns when they are\n  \
           not); a serial drive needs `SupplementaryGroups=dialout`.\n\
         - `LimitRTPRIO` is the highest `priority` of the config's `[processes.NAME.realtime]` and\n  \
           `LimitMEMLOCK=infinity` lets `mlockall = true` succeed under that user.\n\
           No `CPUSchedulingPolicy`: each process sets its own loop thread; the rest stays\n  \
           SCHED_OTHER.\n\
         - `ExecStartPre` runs `stack check`, so a broken config or a missing binary fails the start\n  \
           with a one-line error in the journal.\n\
         - Edit the config, not the unit, and run `stack deploy` again.\n",
        config = config.display()
    )
}
