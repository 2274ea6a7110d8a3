//! `stack deploy CONFIG --systemd DIR`: the unit it writes names the absolute paths and the
//! real-time limits the config needs, and `systemd-analyze verify` (where installed) prints
//! nothing about it. That tool exits 0 on a parse error and only prints it, so any message
//! fails the test; a deliberately broken copy of the unit shows that messages are seen.

use stack_tests::*;
use std::path::Path;
use std::time::Duration;

/// Every line `systemd-analyze verify UNIT` prints; None where the tool is not installed.
fn verify(unit: &Path) -> Option<String> {
    let out = std::process::Command::new("systemd-analyze")
        .arg("verify")
        .arg(unit)
        .output()
        .ok()?;
    Some(format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    ))
}

#[test]
fn the_unit_names_absolute_paths_and_real_time_limits_and_systemd_accepts_it() {
    let g = TestGraph::new("deploy");
    let dir = g.root.join("units");
    let config = workspace().join("config/wheelchair-rt.toml");
    let out = deploy(&config, &dir, Some(&g.instance));
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    let unit_path = dir.join(format!("stack-{}.service", g.instance));
    let unit = std::fs::read_to_string(&unit_path).expect("the unit");
    assert!(dir.join("README.md").is_file());
    let stack = std::fs::canonicalize(stack()).unwrap();
    let config = std::fs::canonicalize(config).unwrap();
    for line in [
        format!(
            "ExecStart={} launch {} --instance ${{STACK_INSTANCE}} --ipc-root ${{STACK_IPC_ROOT}}",
            stack.display(),
            config.display()
        ),
        format!("Environment=STACK_INSTANCE={}", g.instance),
        format!("Environment=STACK_IPC_ROOT=/run/stack-{}/", g.instance),
        format!("RuntimeDirectory=stack-{}", g.instance),
        "KillMode=mixed".into(),
        "Restart=on-failure".into(),
        "RestartPreventExitStatus=2".into(),
        // The highest priority of config/wheelchair-rt.toml (the dac's).
        "LimitRTPRIO=80".into(),
        "LimitMEMLOCK=infinity".into(),
        // Its own user, and only its own folders writable.
        "DynamicUser=yes".into(),
        "NoNewPrivileges=yes".into(),
        "ProtectSystem=strict".into(),
        "ProtectHome=read-only".into(),
        "PrivateTmp=yes".into(),
    ] {
        assert!(unit.lines().any(|l| l == line), "no `{line}` in\n{unit}");
    }
    let bin_dir = stack.parent().unwrap().display().to_string();
    assert!(
        unit.contains(&format!("#   dac = {bin_dir}/stack-dac")),
        "{unit}"
    );
    // The IPC root is the runtime directory systemd makes; nothing else is written.
    assert!(!unit.contains("ReadWritePaths="), "{unit}");

    match verify(&unit_path) {
        None => eprintln!("skipped systemd-analyze verify: not installed (./dev.sh installs it)"),
        Some(msg) => {
            assert!(msg.trim().is_empty(), "systemd-analyze verify said:\n{msg}");
            // Negative control: the same unit with an invalid kill mode is reported.
            let broken = dir.join(format!("stack-{}-broken.service", g.instance));
            std::fs::write(
                &broken,
                unit.replace("KillMode=mixed", "KillMode=sometimes"),
            )
            .unwrap();
            let msg = verify(&broken).unwrap();
            assert!(
                msg.contains("kill mode"),
                "no message for a broken unit: {msg:?}"
            );
        }
    }
}

/// `stack deploy CONFIG --systemd DIR [--instance I]`, run to its end.
fn deploy(config: &Path, dir: &Path, instance: Option<&str>) -> std::process::Output {
    let mut args = vec![
        "deploy".to_string(),
        config.display().to_string(),
        "--systemd".into(),
        dir.display().to_string(),
    ];
    if let Some(i) = instance {
        args.extend(["--instance".to_string(), i.to_string()]);
    }
    run_stack(&args, Duration::from_secs(60))
}

/// A recording and a root outside /run are the only other folders the service may write; a
/// config its user cannot read is warned about (the unit is still written).
#[test]
fn the_service_writes_only_its_root_and_recording_and_must_read_its_files() {
    use std::os::unix::fs::PermissionsExt;
    let g = TestGraph::new("deployrw");
    let private = g.root.join("private");
    std::fs::create_dir_all(&private).unwrap();
    std::fs::set_permissions(&private, std::fs::Permissions::from_mode(0o700)).unwrap();
    let config = private.join("rec.toml");
    std::fs::write(
        &config,
        "extends = \"WHEEL\"\n\n[recorder]\nenabled = true\npath = \"runs/last.mcap\"\n\n[ipc]\nroot = \"/var/tmp/stack-rw/\"\n"
            .replace("WHEEL", &workspace().join("config/wheelchair.toml").display().to_string()),
    )
    .unwrap();
    let dir = g.root.join("units");
    let out = deploy(&config, &dir, Some(&g.instance));
    let t = text(&out);
    assert_eq!(out.status.code(), Some(0), "{t}");
    let unit = std::fs::read_to_string(dir.join(format!("stack-{}.service", g.instance))).unwrap();
    // The recording's path is from the working directory (the one `stack deploy` ran in).
    let cwd = std::env::current_dir().unwrap().canonicalize().unwrap();
    for line in [
        "ReadWritePaths=/var/tmp/stack-rw".to_string(),
        format!("ReadWritePaths={}/runs", cwd.display()),
    ] {
        assert!(unit.lines().any(|l| l == line), "no `{line}` in\n{unit}");
    }
    assert!(!unit.contains("RuntimeDirectory="), "{unit}");
    let err = String::from_utf8_lossy(&out.stderr);
    let warned = format!(
        "{} is not readable by other users",
        config.canonicalize().unwrap().display()
    );
    assert!(err.contains(&warned), "{err}");
    // Negative control: the shipped config, readable by all, is not warned about.
    let shipped = [
        "deploy".to_string(),
        workspace()
            .join("config/wheelchair-rt.toml")
            .display()
            .to_string(),
        "--systemd".into(),
        g.root.join("units2").display().to_string(),
    ];
    let out = run_stack(&shipped, Duration::from_secs(60));
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        !String::from_utf8_lossy(&out.stderr).contains("not readable"),
        "{}",
        text(&out)
    );
}

#[test]
fn a_path_systemd_would_split_is_refused_with_one_line() {
    let g = TestGraph::new("deploysp");
    let spaced = g.root.join("a b");
    std::fs::create_dir_all(&spaced).unwrap();
    let config = spaced.join("rt.toml");
    std::fs::write(&config, shipped_config("wheelchair-rt.toml")).unwrap();
    let dir = g.root.join("units");
    let out = deploy(&config, &dir, None);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.starts_with("stack: error: CONFIG: expected a path without spaces"),
        "{err}"
    );
    assert!(!dir.join("stack-wheelchair_rt.service").exists());
}
