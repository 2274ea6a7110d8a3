//! Through the real binaries: two graphs whose instance names are
//! prefixes of each other run side by side in one root without touching each other; nothing a
//! running graph creates is writable by others; a root others can write is refused.

use stack_tests::*;
use std::os::unix::fs::PermissionsExt;
use std::time::Duration;

#[test]
fn graphs_whose_names_are_prefixes_run_side_by_side() {
    let g = TestGraph::new("iso");
    // `<g>` and `<g>b`: the first name is a prefix of the second (the `relp` / `relp_b` case).
    let other = format!("{}b", g.instance);
    let other_id = stack_ipc::GraphId::new(&other, &g.root.display().to_string()).unwrap();
    let long_json = g.root.join("long.json");
    let long = Running::start(&[
        "launch".into(),
        "--duration".into(),
        "10".into(),
        "--summary-json".into(),
        long_json.display().to_string(),
        "--instance".into(),
        other.clone(),
        "--ipc-root".into(),
        format!("{}/", g.root.display()),
    ]);
    assert!(
        wait_for(
            Duration::from_secs(30),
            || stack_ipc::cleanup::leftover_files(&other_id).len() > 10
        ),
        "the long graph did not start"
    );
    std::thread::sleep(Duration::from_secs(2));
    let before = stack_ipc::cleanup::leftover_files(&other_id);
    // Nothing of a running graph is open to other users.
    for f in &before {
        if let Ok(m) = std::fs::metadata(f) {
            let mode = m.permissions().mode();
            assert_eq!(mode & 0o022, 0, "{f} has mode {mode:o}");
        }
    }
    let root_mode = std::fs::metadata(&g.root).unwrap().permissions().mode();
    assert_eq!(root_mode & 0o022, 0, "root mode {root_mode:o}");
    // The short graph starts (its start-up purge), runs and ends (its final purge).
    let (args, short_json) = g.launch_args(None, Some("2"));
    let out = run_stack(&args, Duration::from_secs(60));
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(summary(&short_json)["collisions"].as_u64(), Some(0));
    let after = stack_ipc::cleanup::leftover_files(&other_id);
    let lost: Vec<&String> = before.iter().filter(|f| !after.contains(f)).collect();
    assert!(lost.is_empty(), "the short graph removed {lost:?}");
    let out = long.wait(Duration::from_secs(90));
    let t = text(&out);
    assert_eq!(out.status.code(), Some(0), "{t}");
    let s = summary(&long_json);
    assert_eq!(s["degraded"].as_array().map(Vec::len), Some(0), "{t}");
    assert_eq!(s["restarts"]["dac"].as_u64(), Some(0), "{t}");
    // The defect left the DAC in safe stop for the last 11 s; start-up takes about 0.1 s.
    assert!(
        s["dac_mode_ticks"]["safe_stop"].as_u64() < Some(1000),
        "{t}"
    );
    assert!(stack_ipc::cleanup::leftover_files(&other_id).is_empty());
}

#[test]
fn a_root_others_can_write_is_refused() {
    let g = TestGraph::new("isoroot");
    let open = g.root.join("open");
    std::fs::create_dir_all(&open).unwrap();
    std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o777)).unwrap();
    let launch = |timeout: u64| {
        run_stack(
            &[
                "launch".into(),
                "--duration".into(),
                "1".into(),
                "--instance".into(),
                g.instance.clone(),
                "--ipc-root".into(),
                format!("{}/", open.display()),
            ],
            Duration::from_secs(timeout),
        )
    };
    let out = launch(30);
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert_eq!(e.trim().lines().count(), 1, "{e}");
    assert!(
        e.contains(&open.display().to_string()) && e.contains("writable by others"),
        "{e}"
    );
    // Made private, the same root is accepted (so the refusal came from the mode).
    std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o700)).unwrap();
    let out = launch(60);
    assert!(out.status.success(), "{}", text(&out));
}
