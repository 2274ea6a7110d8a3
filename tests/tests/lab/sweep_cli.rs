//! `stack sweep` and `stack plot` from outside: a 2 x 2 sweep writes its tables and figures, and
//! bad grid keys, ranges and `--set` keys are one-line errors naming the key (exit 2).

use stack_tests::*;
use std::time::Duration;

fn run(args: &[&str]) -> std::process::Output {
    let a: Vec<String> = args.iter().map(|s| s.to_string()).collect();
    run_stack(&a, Duration::from_secs(300))
}

#[test]
fn a_two_by_two_sweep_writes_tables_and_figures() {
    let g = TestGraph::new("sweep");
    let out_dir = g.root.join("sweep");
    let o = out_dir.display().to_string();
    let out = run(&[
        "sweep",
        "--grid",
        "l=0.08:0.12:2,c=0.03:0.07:2",
        "--controller",
        "nominal",
        "--set",
        "guard.enabled=false",
        "--duration",
        "5",
        "--out",
        &o,
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let csv = std::fs::read_to_string(out_dir.join("sweep.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows.len(), 5, "{csv}");
    assert!(rows[0].starts_with(
        "controller,plant.true_half_track_m,plant.true_friction,collisions,min_clearance_m"
    ));
    for (row, (l, c)) in rows[1..].iter().zip([
        ("0.08", "0.03"),
        ("0.08", "0.07"),
        ("0.12", "0.03"),
        ("0.12", "0.07"),
    ]) {
        assert!(row.starts_with(&format!("Nominal,{l},{c},")), "{row}");
    }
    let md = std::fs::read_to_string(out_dir.join("sweep.md")).unwrap();
    assert!(md.contains("| Nominal | 4 |"), "{md}");
    for f in ["sweep_trajectories", "sweep_clearance"] {
        let svg = std::fs::read_to_string(out_dir.join(format!("{f}.svg"))).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{f}"
        );
        let png = std::fs::read(out_dir.join(format!("{f}.png"))).unwrap();
        assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "{f}");
    }
    // Not a terminal: no progress bar drawn into the captured stderr.
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains('\r') && !err.contains("\x1b["), "{err}");
    let _ = std::fs::remove_dir_all(&g.root);
}

#[test]
fn bad_keys_and_ranges_are_one_line_errors_naming_the_key() {
    for (args, needle) in [
        (
            &["--grid", "plant.true_frictoin=0:1:2"][..],
            "--grid plant.true_frictoin",
        ),
        (
            &["--grid", "l=0.12:0.08:3"],
            "--grid plant.true_half_track_m: expected LO <= HI",
        ),
        (
            &["--grid", "c=-0.1:0.05:2"],
            "key `plant.true_friction`: expected",
        ),
        (
            &["--grid", "graph.name=0:1:2"],
            "--grid graph.name: expected a numeric config key",
        ),
        (&["--set", "mpc.horizn=5"], "mpc.horizn"),
        (
            &["--controller", "lqr"],
            "--controller: expected nominal, minimax-rt or minimax-exact",
        ),
    ] {
        let mut a = vec!["sweep", "--out", "/nonexistent-never-written"];
        a.extend_from_slice(args);
        let out = run(&a);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", text(&out));
        assert!(err.contains(needle), "{args:?}: {err}");
        assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    }
}
