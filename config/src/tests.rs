use super::*;

fn with(edit: impl Fn(&str) -> String) -> Result<WheelchairConfig, ConfigError> {
    parse(&edit(DEFAULT_WHEELCHAIR), "test.toml")
}

#[test]
fn shipped_default_is_valid() {
    let c = parse(DEFAULT_WHEELCHAIR, "wheelchair.toml").unwrap();
    assert_eq!(c.mpc.horizon, 10);
    assert_eq!(c.processes.len(), 4);
    assert_eq!(c.mpc.q, vec![vec![125.0, 0.0], vec![0.0, 15.0]]);
}

#[test]
fn shipped_files_are_valid() {
    for f in [
        "wheelchair.toml",
        "wheelchair-nominal.toml",
        "wheelchair-eeg.toml",
        "wheelchair-lsl.toml",
    ] {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(f);
        let c = load(&path).unwrap_or_else(|e| panic!("{e}"));
        let want = if f == "wheelchair-nominal.toml" {
            Controller::Nominal
        } else {
            Controller::MinimaxRt
        };
        assert_eq!(c.mpc.controller, want, "{f}");
        assert_eq!(
            c.bmi.source == BmiSource::Eeg,
            f == "wheelchair-eeg.toml",
            "{f}"
        );
        assert_eq!(
            c.bmi.source == BmiSource::Lsl,
            f == "wheelchair-lsl.toml",
            "{f}"
        );
    }
    let e = with(|s| s.replace("source = \"scripted\"", "source = \"eeg\"")).unwrap_err();
    assert_eq!(e.key(), "bmi.eeg", "{e}");
}

#[test]
fn minimax_needs_its_table() {
    let e = with(|s| {
        let a = s.find("[mpc.minimax]").unwrap();
        let b = s[a..].find("\n\n").unwrap() + a;
        format!("{}{}", &s[..a], &s[b..])
    })
    .unwrap_err();
    assert_eq!(e.key(), "mpc.minimax", "{e}");
    let e = with(|s| {
        s.replace(
            "half_track_range_m = [0.08, 0.12]",
            "half_track_range_m = [0.11, 0.12]",
        )
    })
    .unwrap_err();
    assert_eq!(e.key(), "mpc.minimax.half_track_range_m", "{e}");
    let ok = with(|s| {
        s.replace(
            "# state_estimate = [0.05, 0.05]",
            "state_estimate = [0.05, 0.05]",
        )
    })
    .unwrap();
    assert_eq!(ok.mpc.minimax.unwrap().state_estimate, Some([0.05, 0.05]));
    let e = with(|s| {
        s.replace(
            "# state_estimate = [0.05, 0.05]",
            "state_estimate = [0.05, 0.0]",
        )
    })
    .unwrap_err();
    assert_eq!(e.key(), "mpc.minimax.state_estimate[1]", "{e}");
}

#[test]
fn unknown_key_names_file_line_and_key() {
    let e = with(|s| s.replace("horizon = 10", "horizon = 10\nhorizn = 3")).unwrap_err();
    let msg = e.to_string();
    assert_eq!(e.key(), "mpc.horizn", "{msg}");
    assert!(msg.starts_with("test.toml:"), "{msg}");
    assert!(!msg.contains('\n'), "one line: {msg}");
}

#[test]
fn wrong_type_names_key() {
    let e = with(|s| s.replace("horizon = 10", "horizon = \"ten\"")).unwrap_err();
    assert_eq!(e.key(), "mpc.horizon", "{e}");
    let ConfigError::Parse { line, .. } = &e else {
        panic!("{e}")
    };
    let expected_line = DEFAULT_WHEELCHAIR
        .lines()
        .position(|l| l.starts_with("horizon"))
        .unwrap()
        + 1;
    assert_eq!(*line, expected_line, "{e}");
}

#[test]
fn non_positive_rate_is_rejected() {
    let e = with(|s| s.replace("rate_hz = 1000.0\ntrue", "rate_hz = 0.0\ntrue")).unwrap_err();
    assert_eq!(e.key(), "plant.rate_hz", "{e}");
    assert!(
        e.to_string()
            .contains("expected a number in [1, 10000], found 0"),
        "{e}"
    );
}

#[test]
fn indefinite_weight_is_rejected() {
    let e = with(|s| {
        s.replace(
            "q = [[125.0, 0.0], [0.0, 15.0]]",
            "q = [[125.0, 200.0], [200.0, 15.0]]",
        )
    })
    .unwrap_err();
    assert_eq!(e.key(), "mpc.q", "{e}");
    let e = with(|s| {
        s.replace(
            "q = [[125.0, 0.0], [0.0, 15.0]]",
            "q = [[125.0, 0.0, 1.0], [0.0, 15.0, 1.0]]",
        )
    })
    .unwrap_err();
    assert!(
        e.to_string().contains("expected a 2x2 matrix, found 2x3"),
        "{e}"
    );
}

#[test]
fn bad_orders_and_script_are_rejected() {
    let e = with(|s| s.replace("orders = [0, 1, 2]", "orders = [0, 3]")).unwrap_err();
    assert_eq!(e.key(), "dac.orders");
    assert!(with(|s| s.replace("orders = [0, 1, 2]", "orders = [1]")).is_ok());
    let e = with(|s| s.replace("orders = [0, 1, 2]", "orders = []")).unwrap_err();
    assert_eq!(e.key(), "dac.orders");
    let e = with(|s| s.replace("class = 1\n", "class = 2\n")).unwrap_err();
    assert_eq!(e.key(), "bmi.script[0].class");
    let e = with(|s| s.replace("value = 0.7", "value = 1.7")).unwrap_err();
    assert_eq!(e.key(), "bmi.script[0].value");
}

#[test]
fn bad_enum_value_names_key() {
    let e =
        with(|s| s.replace("controller = \"minimax-rt\"", "controller = \"magic\"")).unwrap_err();
    assert_eq!(e.key(), "mpc.controller", "{e}");
    let e = with(|s| {
        s.replace(
            "restart = \"on-failure\"\nmax_restarts = 3\nbackoff_ms = 100.0\n\n[processes.dac]",
            "restart = \"sometimes\"\n\n[processes.dac]",
        )
    })
    .unwrap_err();
    assert_eq!(e.key(), "processes.plant.restart", "{e}");
}

#[test]
fn bad_instance_is_rejected() {
    let e =
        with(|s| s.replace("instance = \"wheelchair\"", "instance = \"Has Space\"")).unwrap_err();
    assert_eq!(e.key(), "ipc.instance");
}

#[test]
fn missing_file_is_an_io_error_naming_it() {
    let e = load(std::path::Path::new("/nonexistent/graph.toml")).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("/nonexistent/graph.toml: cannot read"),
        "{e}"
    );
}

#[test]
fn flexible_arm_config_loads_and_rejects_bad_values() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("flexible_arm.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    match crate::parse_any(&text, "flexible_arm.toml").unwrap() {
        crate::AnyConfig::FlexibleArm(c) => {
            assert_eq!(c.controller.name, "rmpc1");
            assert_eq!(c.synth.youla.nq, 10);
        }
        other => panic!("wrong scenario: {other:?}"),
    }
    let bad = text.replace("name = \"rmpc1\"", "name = \"pid\"");
    let e = crate::parse_any(&bad, "f.toml").unwrap_err().to_string();
    assert!(e.contains("f.toml") && e.contains("controller.name"), "{e}");
    let bad = text.replace("rate_hz = 200.0", "rate_hz = 100.0");
    let e = crate::parse_any(&bad, "f.toml").unwrap_err().to_string();
    assert!(e.contains("controller.rate_hz") && e.contains("200"), "{e}");
    let bad = text.replace("n1 = 8", "n1 = 80");
    assert!(
        crate::parse_any(&bad, "f.toml")
            .unwrap_err()
            .to_string()
            .contains("synth.mpc.n1")
    );
    let bad = text.replace("gear_ratio = 400.0", "gear_ratio = 400.0\nmass = 3.0");
    let e = crate::parse_any(&bad, "f.toml").unwrap_err().to_string();
    assert!(e.contains("mass"), "{e}");
    let bad = text.replace("q = [1.0, 1.0, 1.0, 1.0, 80.0", "q = [1.0, 1.0, 80.0");
    assert!(
        crate::parse_any(&bad, "f.toml")
            .unwrap_err()
            .to_string()
            .contains("synth.mpc.q")
    );
    // The wheelchair default still parses through the same entry point.
    assert!(matches!(
        crate::parse_any(crate::DEFAULT_WHEELCHAIR, "w.toml").unwrap(),
        crate::AnyConfig::Wheelchair(_)
    ));
}

/// The process, launcher and IPC sections are checked by one path for both scenarios: what the
/// wheelchair rejects, the arm rejects with the same key.
#[test]
fn common_sections_are_validated_alike_for_both_scenarios() {
    let arm = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("flexible_arm.toml"),
    )
    .unwrap();
    let extra = |spec: &str| format!("\n[processes.extra]\nrestart = \"never\"\n{spec}\n");
    let cases: [(String, &str, &str); 7] = [
        (
            extra("binary = \"\""),
            "processes.extra.binary",
            "an empty binary",
        ),
        (
            "\n[processes.\"pl ant\"]\nbinary = \"x\"\nrestart = \"never\"\n".into(),
            "processes.pl ant",
            "a name with a space",
        ),
        (
            extra("binary = \"x\"\nbackoff_ms = -5.0"),
            "processes.extra.backoff_ms",
            "a negative backoff",
        ),
        (
            extra("binary = \"x\"\nhang_timeout_ms = nan"),
            "processes.extra.hang_timeout_ms",
            "a NaN hang timeout",
        ),
        (
            extra("binary = \"x\"\nstartup_timeout_ms = 10.0"),
            "processes.extra.startup_timeout_ms",
            "a start-up timeout below 50 ms",
        ),
        (
            "\n[launcher]\nstop_timeout_ms = 0.0\nstatus_interval_ms = 1000.0\n".into(),
            "launcher.stop_timeout_ms",
            "a zero stop timeout",
        ),
        (String::new(), "ipc.instance", "a bad instance"),
    ];
    for (append, key, what) in &cases {
        for (scenario, text) in [("wheelchair", DEFAULT_WHEELCHAIR), ("arm", arm.as_str())] {
            let text = if *key == "launcher.stop_timeout_ms" {
                // Both files have a [launcher] table: replace it rather than add a second.
                text.replace("stop_timeout_ms = 2000.0", "stop_timeout_ms = 0.0")
            } else if *key == "ipc.instance" {
                let a = text.find("instance = ").unwrap();
                let b = text[a..].find('\n').unwrap() + a;
                format!("{}instance = \"Bad Name\"{}", &text[..a], &text[b..])
            } else {
                format!("{text}{append}")
            };
            let e = crate::parse_any(&text, "t.toml").expect_err(what);
            assert_eq!(e.key(), *key, "{scenario}, {what}: {e}");
        }
    }
}

/// Values that would panic or hang the launcher and the plant are refused
/// at load, naming the key and the range.
#[test]
fn numbers_that_no_loop_can_honour_are_refused() {
    let cases: [(&str, &str, &str); 14] = [
        (
            "status_interval_ms = 1000.0",
            "status_interval_ms = 1e300",
            "launcher.status_interval_ms",
        ),
        (
            "stop_timeout_ms = 2000.0",
            "stop_timeout_ms = 1e300",
            "launcher.stop_timeout_ms",
        ),
        (
            "backoff_ms = 100.0",
            "backoff_ms = 1e300",
            "processes.plant.backoff_ms",
        ),
        (
            "rate_hz = 1000.0\ntrue",
            "rate_hz = 2e9\ntrue",
            "plant.rate_hz",
        ),
        ("duration_s = 20.0", "duration_s = 1e20", "graph.duration_s"),
        ("mass_kg = 50.0", "mass_kg = 1e300", "model.mass_kg"),
        // Physically absurd values: a real chair has none of them.
        ("mass_kg = 50.0", "mass_kg = 1e-300", "model.mass_kg"),
        ("mass_kg = 50.0", "mass_kg = 5000.0", "model.mass_kg"),
        (
            "wheel_radius_m = 0.2",
            "wheel_radius_m = 30.0",
            "model.wheel_radius_m",
        ),
        (
            "cruise_speed_mps = 1.0",
            "cruise_speed_mps = 300.0",
            "reference.cruise_speed_mps",
        ),
        // Found by tests/tests/lab/fuzz.rs (config_loader, 50 000 mutants).
        (
            "half_track_range_m = [0.08, 0.12]",
            "half_track_range_m = [0.08, 1e20]",
            "mpc.minimax.half_track_range_m",
        ),
        (
            "noise = [0.02, 0.02]",
            "noise = [0.02, 0.02]\nexact_guide_weight = 1e4",
            "mpc.minimax.exact_guide_weight",
        ),
        (
            "noise = [0.02, 0.02]",
            "noise = [0.02, 0.02]\nexact_guide_weight = 0.0",
            "mpc.minimax.exact_guide_weight",
        ),
        (
            "noise = [0.02, 0.02]",
            "noise = [0.02, 0.02]\nexact_guide_weight = nan",
            "mpc.minimax.exact_guide_weight",
        ),
    ];
    for (from, to, key) in cases {
        assert!(DEFAULT_WHEELCHAIR.contains(from), "{from}");
        let e = with(|s| s.replacen(from, to, 1)).unwrap_err();
        assert_eq!(e.key(), key, "{e}");
        assert!(e.to_string().contains("expected"), "{e}");
    }
}

/// minimax-exact's guide weight: absent by default, a value in range loads.
#[test]
fn the_exact_guide_weight_is_optional() {
    let cfg = with(|s| s.to_string()).unwrap();
    assert_eq!(cfg.mpc.minimax.unwrap().exact_guide_weight, None);
    let cfg = with(|s| {
        s.replacen(
            "noise = [0.02, 0.02]",
            "noise = [0.02, 0.02]\nexact_guide_weight = 1000.0",
            1,
        )
    })
    .unwrap();
    assert_eq!(cfg.mpc.minimax.unwrap().exact_guide_weight, Some(1000.0));
}

/// `config/wheelchair-lsl.toml` with `edit` applied to its text.
fn lsl_with(edit: impl Fn(&str) -> String) -> Result<WheelchairConfig, ConfigError> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("wheelchair-lsl.toml");
    let text = std::fs::read_to_string(path).unwrap();
    parse(&edit(&text), "lsl.toml")
}

#[test]
fn lsl_input_and_outlet_are_checked() {
    assert!(lsl_with(|s| s.to_string()).is_ok());
    let key = |edit: &dyn Fn(&str) -> String| lsl_with(edit).unwrap_err().key().to_string();
    // The stream table is required for source = "lsl", and read only then.
    let cut = |s: &str, from: &str, to: &str| {
        let a = s.find(from).unwrap();
        let b = s[a..].find(to).unwrap() + a;
        format!("{}{}", &s[..a], &s[b..])
    };
    assert_eq!(
        key(&|s| cut(s, "\n[bmi.lsl]\n", "\n[bmi.decisions_outlet]")),
        "bmi.lsl"
    );
    assert_eq!(
        key(&|s| s.replace("source = \"lsl\"", "source = \"eeg\"")),
        "bmi.lsl"
    );
    assert_eq!(
        key(&|s| cut(s, "\n[bmi.eeg]\n", "# The stream to read")),
        "bmi.eeg"
    );
    assert_eq!(
        key(&|s| s
            .replace("stream_name = \"S001R08\"\n", "")
            .replace("stream_type = \"EEG\"\n", "")),
        "bmi.lsl"
    );
    assert_eq!(
        key(&|s| s.replace("stream_name = \"S001R08\"", "stream_name = \" \"")),
        "bmi.lsl.stream_name"
    );
    assert_eq!(
        key(&|s| s.replace("resolve_timeout_ms = 2000.0", "resolve_timeout_ms = 0.0")),
        "bmi.lsl.resolve_timeout_ms"
    );
    assert_eq!(
        key(&|s| s.replace("stall_ms = 500.0", "stall_ms = 1e9")),
        "bmi.lsl.stall_ms"
    );
    assert_eq!(
        key(&|s| s.replace("known_peers = []", "known_peers = [\"a, b\"]")),
        "bmi.lsl.known_peers[0]"
    );
    assert!(lsl_with(|s| s.replace("known_peers = []", "known_peers = [\"127.0.0.1\"]")).is_ok());
    assert_eq!(
        key(&|s| s.replace(
            "stale_ms = 300.0",
            "stale_ms = 300.0\nrecording = \"x.edf\""
        )),
        "bmi.eeg.recording"
    );
    assert_eq!(
        // A cued replay needs a recording, which source = "lsl" has not.
        key(&|s| s.replace("stale_ms = 300.0", "stale_ms = 300.0\nreplay = \"cued\"")),
        "bmi.eeg.recording"
    );
    assert_eq!(
        key(&|s| s.replace("name = \"stack-bmi-decisions\"", "name = \"\"")),
        "bmi.decisions_outlet.name"
    );
    // The outlet carries the classifier's decisions: none with scripted commands.
    let scripted = with(|s| format!("{s}\n[bmi.decisions_outlet]\nname = \"d\"\n"));
    assert_eq!(scripted.unwrap_err().key(), "bmi.decisions_outlet");
    let e = key(&|s| s.replace("stall_ms = 500.0", "stall_ms = -1.0"));
    assert_eq!(e, "bmi.lsl.stall_ms");
}

/// minimax-exact under the continuous boundary is flagged (it never applies u(k|k)); with the
/// fresh boundary, with orders = [0] (no interpolation) or with another controller it is not.
#[test]
fn minimax_exact_with_the_continuous_boundary_is_an_advisory() {
    let mut c = crate::default_wheelchair();
    assert!(c.advisories().is_empty(), "{:?}", c.advisories());
    c.mpc.controller = crate::Controller::MinimaxExact;
    c.dac.boundary = crate::Boundary::Continuous;
    let a = c.advisories();
    assert_eq!(a.len(), 1, "{a:?}");
    assert!(
        a[0].contains("dac.boundary") && a[0].contains("mpc.controller"),
        "{a:?}"
    );
    c.dac.boundary = crate::Boundary::Fresh;
    assert!(c.advisories().is_empty());
    c.dac.boundary = crate::Boundary::Continuous;
    c.dac.orders = vec![0];
    assert!(c.advisories().is_empty());
    c.dac.orders = vec![0, 1, 2];
    c.mpc.controller = crate::Controller::MinimaxRt;
    assert!(c.advisories().is_empty());
}

/// A fresh directory with `files` written in it.
fn dir_with(name: &str, files: &[(&str, &str)]) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("stack-config-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    for (f, text) in files {
        std::fs::write(d.join(f), text).unwrap();
    }
    d
}

#[test]
fn an_overlay_changes_only_what_it_names() {
    let d = dir_with(
        "ovl",
        &[
            ("wheelchair.toml", DEFAULT_WHEELCHAIR),
            (
                "fast.toml",
                "extends = \"wheelchair.toml\"\n[mpc]\nhorizon = 12\n[dac]\nrate_hz = 500.0\n",
            ),
        ],
    );
    let c = load(&d.join("fast.toml")).unwrap_or_else(|e| panic!("{e}"));
    let base = default_wheelchair();
    assert_eq!(c.mpc.horizon, 12);
    assert_eq!(c.dac.rate_hz, 500.0);
    // Everything else is the base's: set the two back and the configs are equal.
    let mut back = c.clone();
    back.mpc.horizon = base.mpc.horizon;
    back.dac.rate_hz = base.dac.rate_hz;
    assert_eq!(back, base);
    let r = resolve(&d.join("fast.toml")).unwrap();
    let fast = d.join("fast.toml").display().to_string();
    let wc = d.join("wheelchair.toml").display().to_string();
    assert_eq!(r.origin_of("mpc.horizon"), fast);
    assert_eq!(r.origin_of("mpc.q"), wc);
    assert_eq!(r.origin_of("world.obstacles[0].x_m"), wc);
    let shown = r.show();
    assert!(shown.contains(&format!("# {fast}")), "{shown}");
    let line = shown.lines().find(|l| l.starts_with("horizon = ")).unwrap();
    assert!(line.ends_with(&format!("# {fast}")), "{line}");
    // What `show` prints is TOML that parses back to the same config.
    let again: toml::Table = shown.parse().unwrap();
    assert_eq!(again, r.table);
}

#[test]
fn unset_removes_a_base_key_and_names_a_missing_one() {
    let d = dir_with(
        "unset",
        &[
            ("wheelchair.toml", DEFAULT_WHEELCHAIR),
            (
                "a.toml",
                "extends = \"wheelchair.toml\"\nunset = [\"bmi.script\"]\n",
            ),
            (
                "b.toml",
                "extends = \"wheelchair.toml\"\nunset = [\"bmi.nothing\"]\n",
            ),
            ("c.toml", "unset = [\"bmi.script\"]\n"),
        ],
    );
    assert!(default_wheelchair().bmi.script.len() == 1);
    let a = load(&d.join("a.toml")).unwrap_or_else(|e| panic!("{e}"));
    assert!(a.bmi.script.is_empty());
    let e = load(&d.join("b.toml")).unwrap_err().to_string();
    assert!(
        e.contains("b.toml: key `unset`") && e.contains("bmi.nothing"),
        "{e}"
    );
    let e = load(&d.join("c.toml")).unwrap_err().to_string();
    assert!(
        e.contains("c.toml: key `unset`") && e.contains("extends"),
        "{e}"
    );
}

#[test]
fn overlay_errors_name_the_file_and_key() {
    let bad_base = DEFAULT_WHEELCHAIR.replace("horizon = 10", "horizon = 0");
    assert_ne!(bad_base, DEFAULT_WHEELCHAIR);
    let d = dir_with(
        "ovlerr",
        &[
            ("wheelchair.toml", DEFAULT_WHEELCHAIR),
            ("bad-base.toml", &bad_base),
            ("missing.toml", "extends = \"nowhere.toml\"\n"),
            ("loop-a.toml", "extends = \"loop-b.toml\"\n"),
            ("loop-b.toml", "extends = \"loop-a.toml\"\n"),
            ("self.toml", "extends = \"self.toml\"\n"),
            (
                "unknown.toml",
                "extends = \"wheelchair.toml\"\n\n[mpc]\nhorizonn = 3\n",
            ),
            (
                "bad-value.toml",
                "extends = \"wheelchair.toml\"\n[mpc]\nhorizon = 0\n",
            ),
            (
                "on-bad.toml",
                "extends = \"bad-base.toml\"\n[dac]\nrate_hz = 1000.0\n",
            ),
            ("number.toml", "extends = 3\n"),
            ("syntax.toml", "extends = \"wheelchair.toml\"\n[mpc\n"),
        ],
    );
    let err = |f: &str| -> String {
        let e = load(&d.join(f)).unwrap_err().to_string();
        assert_eq!(e.lines().count(), 1, "{e}");
        e
    };
    let p = |f: &str| d.join(f).display().to_string();
    let e = err("missing.toml");
    assert!(
        e.starts_with(&format!("{}: key `extends`", p("missing.toml"))),
        "{e}"
    );
    assert!(e.contains("nowhere.toml"), "{e}");
    for f in ["loop-a.toml", "self.toml"] {
        let e = err(f);
        assert!(e.contains("key `extends`") && e.contains("cycle"), "{e}");
    }
    let e = err("unknown.toml");
    assert!(
        e.starts_with(&format!("{}:4: key `mpc.horizonn`", p("unknown.toml"))),
        "{e}"
    );
    let e = err("bad-value.toml");
    assert!(
        e.starts_with(&format!("{}: key `mpc.horizon`", p("bad-value.toml"))),
        "{e}"
    );
    // The base's own bad value is the base's, though the overlay was asked for.
    let e = err("on-bad.toml");
    assert!(
        e.starts_with(&format!("{}: key `mpc.horizon`", p("bad-base.toml"))),
        "{e}"
    );
    let e = err("number.toml");
    assert!(e.contains("key `extends`: expected a file name"), "{e}");
    let e = err("syntax.toml");
    assert!(e.starts_with(&format!("{}:", p("syntax.toml"))), "{e}");
    // A plain file keeps its line numbers and its messages.
    let e = with(|s| s.replace("horizon = 10", "horizonn = 10"))
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("test.toml:") && e.contains("mpc.horizonn"),
        "{e}"
    );
}

#[test]
fn every_shipped_variant_is_an_overlay() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut variants = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        if !name.ends_with(".toml") || name == "Cargo.toml" {
            continue;
        }
        let r = resolve(&path).unwrap_or_else(|e| panic!("{e}"));
        load_any(&path).unwrap_or_else(|e| panic!("{e}"));
        if name == "wheelchair.toml" || name == "flexible_arm.toml" {
            assert!(!r.is_overlay(), "{name}");
            continue;
        }
        variants += 1;
        assert!(r.is_overlay(), "{name} is a full copy: make it an overlay");
        // An overlay sets little of the whole (the HIL graph's [odrive] is the largest).
        let own = r.origin.values().filter(|f| f.ends_with(&name)).count();
        assert!(
            own * 3 < r.origin.len(),
            "{name}: {own} of {} keys",
            r.origin.len()
        );
    }
    assert_eq!(variants, 6);
}

#[test]
fn checked_ranges_name_each_key_and_its_expectation() {
    let seen = crate::checked_ranges(DEFAULT_WHEELCHAIR, DEFAULT_NAME).unwrap();
    let find = |k: &str| {
        seen.iter()
            .find(|(key, _)| key == k)
            .map(|(_, e)| e.as_str())
    };
    assert_eq!(find("dac.rate_hz"), Some("a number in [1, 10000]"));
    assert_eq!(find("mpc.horizon"), Some("an integer in 1..=64"));
    assert_eq!(
        find("mpc.q"),
        Some("a symmetric positive definite 2x2 matrix")
    );
    assert_eq!(
        find("plant.initial_pose[2]"),
        Some("a number in [-1000000, 1000000]")
    );
    // A matrix entry's finiteness is part of the matrix check, not a key of its own.
    assert_eq!(find("mpc.q[0][0]"), None);
    // The recording ends with the validation: the normal path records nothing.
    assert!(crate::validate::recording(|| Ok(())).unwrap().is_empty());
    parse(DEFAULT_WHEELCHAIR, DEFAULT_NAME).unwrap();
    assert!(crate::validate::recording(|| Ok(())).unwrap().is_empty());
}

#[test]
fn checked_ranges_of_an_invalid_file_is_its_error_and_the_recording_ends() {
    let bad = DEFAULT_WHEELCHAIR.replacen("rate_hz = 1000.0", "rate_hz = -1.0", 1);
    assert_ne!(bad, DEFAULT_WHEELCHAIR);
    let e = crate::checked_ranges(&bad, "bad.toml").unwrap_err();
    assert!(e.to_string().contains("rate_hz"), "{e}");
    assert!(crate::validate::recording(|| Ok(())).unwrap().is_empty());
}

/// minimax-exact is refused past its longest horizon, naming the key and the bound; at the
/// bound, and minimax-rt past it, the config passes (the negative controls).
#[test]
fn minimax_exact_horizon_is_bounded() {
    let exact = |n: usize| {
        with(move |s| {
            s.replace("horizon = 10", &format!("horizon = {n}"))
                .replace(
                    "controller = \"minimax-rt\"",
                    "controller = \"minimax-exact\"",
                )
        })
    };
    let e = exact(MAX_EXACT_HORIZON + 1).unwrap_err();
    assert_eq!(e.key(), "mpc.horizon", "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("1..=20 with mpc.controller = \"minimax-exact\""),
        "{msg}"
    );
    assert!(msg.contains("found 21"), "{msg}");
    let ok = exact(MAX_EXACT_HORIZON).expect("at the bound");
    assert_eq!(ok.mpc.controller, Controller::MinimaxExact);
    let rt = with(|s| s.replace("horizon = 10", "horizon = 40")).expect("minimax-rt at 40");
    assert_eq!(rt.mpc.controller, Controller::MinimaxRt);
}
