//! Only the graph drives the chair, checked from outside with an independent client: a
//! publisher written against the PyPI iceoryx2 bindings alone (tools/iox2_client/
//! rogue_publisher.py, pinned in its requirements.txt; installed by `./dev.sh test` into
//! target/py-iox2) takes the DAC's publisher slot right after the DAC is killed and sends a spin
//! command at 1 kHz. With the origin binding the plant refuses every one of them and brakes, the
//! launcher names the holder and restarts the DAC once it has left; without it (the negative
//! control) the chair spins and the launcher gives up. A process of another user cannot reach
//! the graph at all.
//!
//! Without that Python environment the tests say SKIPPED and check nothing.

use stack_ipc::{GraphNode, PlantState, WheelchairState};
use stack_tests::*;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// The Python with iceoryx2: $STACK_IOX2_PYTHON or target/py-iox2/bin/python.
fn python() -> Option<PathBuf> {
    client_python(
        "STACK_IOX2_PYTHON",
        "py-iox2",
        "import iceoryx2",
        "iox2_client",
        "the independent-publisher checks",
    )
}

/// The rogue's command: `python rogue_publisher.py --instance I --ipc-root R ...`.
fn rogue(py: &Path, instance: &str, root: &str, wait_s: &str, for_s: &str) -> Command {
    let mut c = Command::new(py);
    c.arg(workspace().join("tools/iox2_client/rogue_publisher.py"))
        .args(["--instance", instance, "--ipc-root", root])
        .args(["--wait", wait_s, "--for", for_s]);
    c
}

/// The one JSON line the rogue prints.
fn report(out: &std::process::Output) -> serde_json::Value {
    let s = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(s.trim()).unwrap_or_else(|e| {
        panic!(
            "rogue_publisher.py printed no report ({e}):\n{s}\n{}",
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

/// Watches `plant/state` from this test process (an observer of its own) and keeps the largest
/// |omega| seen, rad/s, until dropped.
struct Spin {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<f64>>,
}

impl Spin {
    fn watch(g: &TestGraph) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let id = g.id();
        let name = format!("{}_spin", g.instance);
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let node = GraphNode::new(&id, &name).expect("observer node");
            let sub = node.subscriber::<PlantState>().expect("plant/state");
            let mut max = 0.0f64;
            while !flag.load(Ordering::Relaxed) {
                while let Ok(Some(s)) = sub.receive() {
                    if let Ok(w) = WheelchairState::from_sample(&s) {
                        max = max.max(w.omega.abs());
                    }
                }
                std::thread::sleep(Duration::from_millis(2));
            }
            max
        });
        Self {
            stop,
            thread: Some(thread),
        }
    }

    fn max_omega(mut self) -> f64 {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.take().map_or(0.0, |t| t.join().unwrap_or(0.0))
    }
}

impl Drop for Spin {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

/// Launches `config` for 12 s, kills the DAC 4 s in with the rogue already trying to take its
/// slot, and returns the launch's output, its summary, the rogue's report and the largest yaw
/// rate seen.
fn squat_after_a_crash(
    g: &TestGraph,
    py: &Path,
    config: Option<&Path>,
) -> (String, serde_json::Value, serde_json::Value, f64) {
    let (args, json) = g.launch_args(config, Some("12"));
    let run = g.start_running_all(
        &args,
        &["stack-plant", "stack-dac", "stack-mpc"],
        Duration::from_secs(3),
    );
    let spin = Spin::watch(g);
    let dac = g.pids_of("stack-dac");
    assert_eq!(dac.len(), 1, "one DAC: {dac:?}");
    let root = format!("{}/", g.root.display());
    let squatter = rogue(py, &g.instance, &root, "8", "1.5")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("start rogue_publisher.py");
    std::thread::sleep(Duration::from_millis(300));
    stack_ipc::procs::signal(dac[0], libc::SIGKILL).expect("kill the DAC");
    let rogue_out = squatter.wait_with_output().expect("the rogue ends");
    let out = run.wait(Duration::from_secs(120));
    let max_omega = spin.max_omega();
    let t = text(&out);
    (t, summary(&json), report(&rogue_out), max_omega)
}

#[test]
fn a_python_squatter_after_a_crash_is_refused_named_and_outlived() {
    let Some(py) = python() else { return };
    let g = TestGraph::new("pysq");
    let (t, s, r, max_omega) = squat_after_a_crash(&g, &py, None);
    assert_eq!(
        r["took_slot"], true,
        "the squatter got the free slot: {r}\n{t}"
    );
    let sent = r["sent"].as_u64().unwrap_or(0);
    assert!(sent > 300, "{r}");
    // The plant refused what reached it (its buffer keeps the newest two between ticks).
    let refused = s["foreign_samples"]["plant"].as_u64().unwrap_or(0);
    assert!(
        refused > sent / 2 && refused <= sent,
        "refused {refused} of {sent}\n{t}"
    );
    for p in ["dac", "mpc", "classifier"] {
        assert_eq!(s["foreign_samples"][p].as_u64(), Some(0), "{p}: {s}");
    }
    // The launcher named the holder, with the rogue's pid, and restarted the DAC after it left.
    let holders = s["slot_holders"].to_string();
    let pid = r["pid"].as_u64().unwrap_or(0);
    assert!(
        holders.contains("plant/actuator: held by node `py_rogue`")
            && holders.contains(&format!("(pid {pid}: ")),
        "{holders}\n{t}"
    );
    assert!(t.contains("restarting when it leaves"), "{t}");
    assert!(t.contains("dac's slots are free: restarting it"), "{t}");
    assert!(s["restarts"]["dac"].as_u64() >= Some(1), "{s}");
    assert_eq!(s["failed"], false, "{t}");
    assert_eq!(s["collisions"].as_u64(), Some(0), "{t}");
    // Nothing of the spin was applied: the graph's own evasion stays below 1 rad/s.
    assert!(
        max_omega < 1.0,
        "the chair turned at {max_omega} rad/s\n{t}"
    );
    eprintln!("squat: {sent} sent, {refused} refused, max |omega| {max_omega:.2} rad/s");
}

/// The negative control: the same squat with `[launcher] bind_origins = false`.
#[test]
fn without_origin_binding_the_python_squatter_drives_the_chair() {
    let Some(py) = python() else { return };
    let g = TestGraph::new("pysqn");
    let unbound = g.config("unbound.toml", |s| {
        s.replace("bind_origins = true", "bind_origins = false")
    });
    let (t, s, r, max_omega) = squat_after_a_crash(&g, &py, Some(&unbound));
    assert_eq!(r["took_slot"], true, "{r}\n{t}");
    assert_eq!(s["foreign_samples"]["plant"].as_u64(), Some(0), "{s}");
    assert!(
        max_omega > 5.0,
        "the chair turned at only {max_omega} rad/s\n{t}"
    );
    assert!(
        t.contains("process dac failed"),
        "the launcher gave up: {t}"
    );
    eprintln!("unbound squat: max |omega| {max_omega:.2} rad/s");
}

/// The operating system's boundary, which the origin binding does not replace: a graph run as
/// one user (as `stack deploy --systemd` runs it, `DynamicUser=yes`) with a private root is out
/// of reach of another user's process, while a process of the same user reaches it (and only
/// the one-publisher slot and the origin binding stand in its way). Needs root for the two
/// users.
#[test]
fn another_users_process_cannot_reach_the_graph() {
    let Some(py) = python() else { return };
    if unsafe { libc::geteuid() } != 0 {
        eprintln!("SKIPPED the other-user check: needs root to run the graph as another user");
        return;
    }
    let g = TestGraph::new("pyuser");
    let (owner, other) = (61_234u32, 61_235u32);
    let root = g.root.join("private");
    std::fs::create_dir_all(&root).unwrap();
    let c = std::ffi::CString::new(root.display().to_string()).unwrap();
    // SAFETY: chown/chmod of a directory this test made, by a NUL-terminated path.
    unsafe {
        assert_eq!(libc::chown(c.as_ptr(), owner, owner), 0);
        assert_eq!(libc::chmod(c.as_ptr(), 0o700), 0);
    }
    let as_user = |uid: u32, program: &Path| {
        let mut cmd = Command::new("setpriv");
        cmd.arg(format!("--reuid={uid}"))
            .arg(format!("--regid={uid}"))
            .arg("--clear-groups")
            .arg(program);
        cmd
    };
    let root_arg = format!("{}/", root.display());
    // The owner must be able to run the graph, and both users the client, or the check below
    // proves nothing.
    if !as_user(owner, &stack())
        .arg("--help")
        .output()
        .is_ok_and(|o| o.status.success())
    {
        eprintln!(
            "SKIPPED the other-user check: uid {owner} cannot run {}",
            stack().display()
        );
        return;
    }
    for uid in [owner, other] {
        let ran = as_user(uid, &py)
            .args(["-c", "import iceoryx2"])
            .output()
            .is_ok_and(|o| o.status.success());
        if !ran {
            eprintln!(
                "SKIPPED the other-user check: uid {uid} cannot run {}",
                py.display()
            );
            return;
        }
    }
    let mut launch = as_user(owner, &stack());
    launch
        .args(["launch", "--duration", "10", "--instance", &g.instance])
        .args(["--ipc-root", &root_arg])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped());
    let launched = launch.spawn().expect("setpriv stack launch");
    assert!(
        wait_for(Duration::from_secs(30), || g.pids_of("stack-dac").len()
            == 1),
        "the graph did not start as uid {owner}"
    );
    std::thread::sleep(Duration::from_secs(1));
    let attempt = |uid: u32| {
        let r = rogue(&py, &g.instance, &root_arg, "1", "0.2");
        let mut cmd = as_user(uid, Path::new(r.get_program()));
        cmd.args(r.get_args());
        cmd.output().expect("run the rogue")
    };
    let same = attempt(owner);
    let foreign = attempt(other);
    let out = launched.wait_with_output().expect("the launch ends");
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    // The same user reaches the running graph: only the held slot refuses it.
    let r = report(&same);
    assert_eq!(r["took_slot"], false, "{r}");
    assert!(
        r["error"]
            .as_str()
            .unwrap_or("")
            .contains("ExceedsMaxSupportedPublishers"),
        "{r}"
    );
    // Another user cannot even join: the root and every file of the instance are private.
    let err = String::from_utf8_lossy(&foreign.stderr);
    assert!(
        !foreign.status.success(),
        "uid {other} joined the graph: {err}"
    );
    assert!(
        err.contains("NodeCreationFailure") || err.contains("OpenError"),
        "iceoryx2 itself refused uid {other}: {err}"
    );
}
