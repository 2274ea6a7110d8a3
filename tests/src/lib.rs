//! Test harness for the process graph: builds the binaries once, gives every test its own
//! iceoryx2 instance prefix and root directory, runs `stack` with a watchdog timeout and always
//! reaps what it spawned.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::Once;
use std::time::{Duration, Instant};

static BUILD: Once = Once::new();
static EXAMPLES: Once = Once::new();

/// The workspace root.
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// The text of the shipped `config/NAME`, ready to be edited and written anywhere: an overlay's
/// `extends = "base.toml"` names its base by absolute path, so the copy still finds it.
pub fn shipped_config(name: &str) -> String {
    let dir = workspace().join("config");
    let text =
        std::fs::read_to_string(dir.join(name)).unwrap_or_else(|e| panic!("config/{name}: {e}"));
    let mut out = String::new();
    for line in text.lines() {
        match line
            .strip_prefix("extends = \"")
            .and_then(|r| r.strip_suffix('"'))
        {
            Some(base) => out.push_str(&format!(
                "extends = {:?}",
                dir.join(base).display().to_string()
            )),
            None => out.push_str(line),
        }
        out.push('\n');
    }
    out
}

/// Directory of the built binaries (beside this test's executable), building them once.
pub fn bin_dir() -> PathBuf {
    BUILD.call_once(|| {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let status = Command::new(cargo)
            .args(["build", "--workspace", "--bins"])
            .current_dir(workspace())
            .status()
            .expect("run cargo build");
        assert!(status.success(), "cargo build --workspace --bins failed");
    });
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test> -> target/<profile>
    exe.parent()
        .and_then(Path::parent)
        .expect("target dir")
        .to_path_buf()
}

/// Directory of the built examples (`examples/`), building them once.
pub fn examples_dir() -> PathBuf {
    EXAMPLES.call_once(|| {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let status = Command::new(cargo)
            .args(["build", "-p", "stack-examples", "--examples"])
            .current_dir(workspace())
            .status()
            .expect("run cargo build");
        assert!(
            status.success(),
            "cargo build -p stack-examples --examples failed"
        );
    });
    bin_dir().join("examples")
}

/// The `stack` binary.
pub fn stack() -> PathBuf {
    bin_dir().join("stack")
}

/// The machine's load, between the tests of one binary: an ordinary graph test shares it, a
/// test that loads every core (CPU stress, the parallel fault matrix) or checks rates and
/// accuracy against time holds it alone, so no test's load lands on another's timing (the integration tests are a few binaries, each
/// running its tests on parallel threads).
static LOAD: std::sync::RwLock<()> = std::sync::RwLock::new(());

/// A test's hold on [`LOAD`].
enum Load {
    /// Shared with the other ordinary tests.
    Shared(#[allow(dead_code)] std::sync::RwLockReadGuard<'static, ()>),
    /// The machine to itself.
    Alone(#[allow(dead_code)] std::sync::RwLockWriteGuard<'static, ()>),
}

/// One test's isolated graph instance.
pub struct TestGraph {
    /// Instance prefix.
    pub instance: String,
    /// iceoryx2 root and scratch directory.
    pub root: PathBuf,
    _load: Load,
}

impl TestGraph {
    /// A fresh instance named after `tag` and this process (tags are unique within a test
    /// binary); it shares the machine with the binary's other ordinary tests.
    pub fn new(tag: &str) -> Self {
        let load = Load::Shared(LOAD.read().unwrap_or_else(|e| e.into_inner()));
        Self::with_load(tag, load)
    }

    /// [`TestGraph::new`] for a test that loads every core: it waits until no other graph
    /// test of this binary runs, and none starts until it ends.
    pub fn alone(tag: &str) -> Self {
        let load = Load::Alone(LOAD.write().unwrap_or_else(|e| e.into_inner()));
        Self::with_load(tag, load)
    }

    fn with_load(tag: &str, load: Load) -> Self {
        let instance = format!("t{}_{}", tag, std::process::id() % 100_000);
        assert!(instance.len() <= 24, "instance {instance} too long");
        let root = std::env::temp_dir().join("stack-tests").join(&instance);
        let _ = std::fs::remove_dir_all(&root);
        std::fs::create_dir_all(&root).expect("test root");
        Self {
            instance,
            root,
            _load: load,
        }
    }

    /// The graph id.
    pub fn id(&self) -> stack_ipc::GraphId {
        stack_ipc::GraphId::new(&self.instance, &self.root.display().to_string()).expect("valid id")
    }

    /// `--instance I --ipc-root R`.
    pub fn ipc_args(&self) -> Vec<String> {
        vec![
            "--instance".into(),
            self.instance.clone(),
            "--ipc-root".into(),
            format!("{}/", self.root.display()),
        ]
    }

    /// `stack launch [config] [--duration d] --summary-json <root>/summary.json --instance .. --ipc-root ..`
    /// and the summary's path.
    pub fn launch_args(
        &self,
        config: Option<&Path>,
        duration: Option<&str>,
    ) -> (Vec<String>, PathBuf) {
        let json = self.root.join("summary.json");
        let mut args = vec!["launch".to_string()];
        args.extend(config.map(|c| c.display().to_string()));
        if let Some(d) = duration {
            args.extend(["--duration".to_string(), d.to_string()]);
        }
        args.extend(["--summary-json".to_string(), json.display().to_string()]);
        args.extend(self.ipc_args());
        (args, json)
    }

    /// Writes a synthetic EEG recording (`trials` imagery trials, `seed`) as `<root>/<name>`.
    pub fn synthetic_edf(&self, name: &str, trials: usize, seed: u64) -> PathBuf {
        use stack_classifier::synthetic::{Settings, generate, write_edf};
        let p = self.root.join(name);
        write_edf(
            &generate(&Settings {
                trials,
                seed,
                ..Settings::default()
            }),
            &p,
        )
        .expect("write synthetic EDF");
        p
    }

    /// `stack bmi train --edf <edf> --out <root>/model.json --step-ms 400` (windows every 400 ms
    /// keep debug-build tests short; the procedure is the same); the output and the model path.
    pub fn train_model(&self, edf: &Path) -> (Output, PathBuf) {
        // In a folder that does not exist yet, as the shipped configs' target/models/: the
        // command makes it.
        let model = self.root.join("models").join("model.json");
        let args = [
            "bmi",
            "train",
            "--edf",
            &edf.display().to_string(),
            "--out",
            &model.display().to_string(),
            "--step-ms",
            "400",
        ]
        .map(String::from);
        (run_stack(&args, Duration::from_secs(600)), model)
    }

    /// Writes a config file derived from the default scenario by `edit`.
    pub fn config(&self, name: &str, edit: impl Fn(&str) -> String) -> PathBuf {
        let p = self.root.join(name);
        std::fs::write(&p, edit(stack_config::DEFAULT_WHEELCHAIR)).expect("write config");
        p
    }

    /// Files of this instance left in /dev/shm or under its root.
    pub fn leftovers(&self) -> Vec<String> {
        stack_ipc::cleanup::leftover_files(&self.id())
    }

    /// Starts `stack` with `args` (a launch of this graph), waits up to 30 s for its DAC to be
    /// up, then lets the graph settle for `settle`; panics with "graph did not start" otherwise.
    pub fn start_running(&self, args: &[String], settle: Duration) -> Running {
        self.start_running_all(args, &["stack-dac"], settle)
    }

    /// As [`Self::start_running`], waiting for one process of each of `binaries`.
    pub fn start_running_all(
        &self,
        args: &[String],
        binaries: &[&str],
        settle: Duration,
    ) -> Running {
        let run = Running::start(args);
        assert!(
            wait_for(Duration::from_secs(30), || binaries
                .iter()
                .all(|b| self.pids_of(b).len() == 1)),
            "graph did not start"
        );
        std::thread::sleep(settle);
        run
    }

    /// PIDs of processes whose command line has `--instance <this>` (children of the graph).
    pub fn pids_of(&self, binary: &str) -> Vec<i32> {
        stack_shell::procs::list()
            .into_iter()
            .filter(|p| p.is(binary) && p.value("--instance") == Some(self.instance.as_str()))
            .map(|p| p.pid)
            .collect()
    }
}

impl Drop for TestGraph {
    fn drop(&mut self) {
        for b in [
            "stack-plant",
            "stack-dac",
            "stack-mpc",
            "stack-classifier",
            "stack-eeg-source",
            "stack-recorder",
            "stack-replay",
            "plant_driver",
            "bmi_source",
            "stack-odrive-driver",
            "stack-odrive-sim",
            "stack-arm-drive",
            "stack-sim-cia402",
            "stack",
        ] {
            for pid in self.pids_of(b) {
                // SAFETY: signalling a leftover process of this test.
                unsafe { libc::kill(pid, libc::SIGKILL) };
            }
        }
        let _ = stack_ipc::cleanup::remove_dead_nodes(&self.id());
        for f in self.leftovers() {
            let _ = std::fs::remove_file(f);
        }
        let _ = std::fs::remove_dir_all(&self.root);
    }
}

/// A running `stack` child with a watchdog.
pub struct Running {
    child: Option<Child>,
    started: Instant,
}

impl Running {
    /// Starts `stack args...` with captured output.
    pub fn start(args: &[String]) -> Self {
        let child = Command::new(stack())
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn stack");
        Self {
            child: Some(child),
            started: Instant::now(),
        }
    }

    /// PID of the launcher.
    pub fn pid(&self) -> i32 {
        self.child.as_ref().map(|c| c.id() as i32).unwrap_or(0)
    }

    /// Waits for exit; kills it after `timeout` (and fails the test).
    pub fn wait(mut self, timeout: Duration) -> Output {
        let mut child = self.child.take().expect("running");
        loop {
            if let Ok(Some(_)) = child.try_wait() {
                return child.wait_with_output().expect("collect output");
            }
            if self.started.elapsed() > timeout {
                let _ = child.kill();
                let out = child.wait_with_output().expect("collect output");
                panic!(
                    "stack did not finish within {timeout:?}\nstdout:\n{}\nstderr:\n{}",
                    String::from_utf8_lossy(&out.stdout),
                    String::from_utf8_lossy(&out.stderr)
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The Python of one of the tests' independent clients: `$ENV` or `target/<venv>/bin/python`
/// (where `./dev.sh test` installs `tools/<tool>/requirements.txt`), if it runs `check` (a
/// line of Python importing what the client needs); else None, and `what` is said to skip.
pub fn client_python(
    env: &str,
    venv: &str,
    check: &str,
    tool: &str,
    what: &str,
) -> Option<PathBuf> {
    let p = std::env::var_os(env)
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace().join("target").join(venv).join("bin/python"));
    let ok = Command::new(&p)
        .args(["-c", check])
        .output()
        .is_ok_and(|o| o.status.success());
    if !ok {
        eprintln!(
            "SKIPPED {what}: no {} that runs `{check}` \
             (./dev.sh test installs tools/{tool}/requirements.txt there)",
            p.display()
        );
    }
    ok.then_some(p)
}

/// Runs `stack args...` to completion with a watchdog.
pub fn run_stack(args: &[String], timeout: Duration) -> Output {
    Running::start(args).wait(timeout)
}

/// `stack bmi eval --model <model> --edf <edf> --json` (120 s at most): its JSON report.
pub fn bmi_eval_json(model: &Path, edf: &str) -> serde_json::Value {
    let args = [
        "bmi",
        "eval",
        "--model",
        &model.display().to_string(),
        "--edf",
        edf,
        "--json",
    ];
    let out = run_stack(&args.map(String::from), Duration::from_secs(120));
    serde_json::from_slice(&out.stdout).unwrap_or_else(|_| panic!("{}", text(&out)))
}

/// `stack bmi replay --model <model> --edf <edf> --decisions <decisions>` (120 s at most), which
/// must succeed: the decisions it wrote, one JSON value a line.
pub fn bmi_replay_decisions(model: &Path, edf: &str, decisions: &Path) -> Vec<serde_json::Value> {
    let args = [
        "bmi",
        "replay",
        "--model",
        &model.display().to_string(),
        "--edf",
        edf,
        "--decisions",
        &decisions.display().to_string(),
    ];
    let out = run_stack(&args.map(String::from), Duration::from_secs(120));
    assert!(out.status.success(), "{}", text(&out));
    std::fs::read_to_string(decisions)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// Polls `cond` every 20 ms until it holds or `timeout` passes.
pub fn wait_for(timeout: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < timeout {
        if cond() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    false
}

/// Reads a summary JSON file.
pub fn summary(path: &Path) -> serde_json::Value {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("summary {}: {e}", path.display()));
    serde_json::from_str(&text).expect("summary is JSON")
}

/// Output as text, for assertion messages.
pub fn text(out: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}
