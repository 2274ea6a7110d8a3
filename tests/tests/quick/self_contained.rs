//! The repository is self-contained: no tracked file refers to a folder beside the checkout or
//! to an absolute path of one machine, and the data the tests read is inside it.

use stack_tests::workspace;
use std::path::{Path, PathBuf};

/// Tracked files (git ls-files), or every file below the root outside `target/` and `.git/`
/// when this is not a git checkout (a source archive).
fn tracked_files(root: &Path) -> Vec<PathBuf> {
    let out = std::process::Command::new("git")
        .args(["ls-files", "-z"])
        .current_dir(root)
        .output();
    if let Some(out) = out
        .ok()
        .filter(|o| o.status.success() && !o.stdout.is_empty())
    {
        return out
            .stdout
            .split(|&b| b == 0)
            .filter(|p| !p.is_empty())
            .map(|p| root.join(String::from_utf8_lossy(p).as_ref()))
            .collect();
    }
    let mut files = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
            let p = e.path();
            let name = e.file_name();
            if p.is_dir() {
                if name != "target" && name != ".git" {
                    stack.push(p);
                }
            } else {
                files.push(p);
            }
        }
    }
    files
}

/// The patterns no tracked file may contain, built at run time so this file does not match
/// itself: the shared folder beside a checkout, this checkout's own absolute path, and the
/// work and home folders of one machine.
fn forbidden(root: &Path) -> Vec<String> {
    let sep = '/';
    let mut p = vec![
        format!("..{sep}shared"),
        format!("{sep}home{sep}"),
        format!("{sep}root{sep}"),
        format!("{sep}Users{sep}"),
        format!("{sep}work{sep}"),
    ];
    let abs = root.canonicalize().unwrap_or_else(|_| root.to_path_buf());
    p.push(format!("{}{sep}", abs.display()));
    p
}

fn offending(root: &Path) -> Vec<String> {
    let patterns = forbidden(root);
    let mut found = Vec::new();
    for f in tracked_files(root) {
        let Ok(bytes) = std::fs::read(&f) else {
            continue;
        };
        if bytes.contains(&0) {
            continue; // binary (the EDF recordings)
        }
        let text = String::from_utf8_lossy(&bytes);
        for (n, line) in text.lines().enumerate() {
            if let Some(pat) = patterns.iter().find(|p| line.contains(p.as_str())) {
                let rel = f.strip_prefix(root).unwrap_or(&f);
                found.push(format!("{}:{}: {pat}", rel.display(), n + 1));
            }
        }
    }
    found
}

#[test]
fn no_tracked_file_refers_outside_the_checkout() {
    let root = workspace();
    assert!(
        tracked_files(&root).len() > 100,
        "the file list is the repository's"
    );
    let found = offending(&root);
    assert!(found.is_empty(), "{}", found.join("\n"));
}

/// Negative control: the same scan over a folder holding a file that names the shared folder
/// and one that names this checkout's absolute path finds both.
#[test]
fn the_scan_finds_what_it_forbids() {
    let dir = std::env::temp_dir().join(format!("stack-self-contained-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let sep = '/';
    std::fs::write(
        dir.join("a.md"),
        format!("see ..{sep}shared{sep}data{sep}x.edf\n"),
    )
    .unwrap();
    std::fs::write(
        dir.join("b.rs"),
        format!("// {}{sep}x\n", dir.canonicalize().unwrap().display()),
    )
    .unwrap();
    std::fs::write(dir.join("c.txt"), "clean\n").unwrap();
    let found = offending(&dir);
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(found.len(), 2, "{found:?}");
}

#[test]
fn the_data_the_tests_read_is_in_the_repository_with_its_credit() {
    let root = workspace();
    let data = root.join("data/eegmmidb");
    for run in [
        "S001R03", "S001R04", "S001R07", "S001R08", "S001R11", "S001R12", "S001R06", "S001R10",
        "S001R14", "S001R05", "S001R09", "S001R13",
    ] {
        let f = data.join(format!("S001/{run}.edf"));
        let len = std::fs::metadata(&f)
            .unwrap_or_else(|e| panic!("{}: {e}", f.display()))
            .len();
        assert_eq!(len, 2_596_896, "{run}: the PhysioNet file's size");
    }
    let readme = std::fs::read_to_string(data.join("README.md")).unwrap();
    assert!(readme.contains("ODC-By 1.0") && readme.contains("10.13026/C28G6P"));
    for note in ["architecture.md", "dac.md", "minimax.md", "youla.md"] {
        assert!(root.join("docs/design").join(note).is_file(), "{note}");
    }
    assert!(root.join("tests/golden/welch_scipy.json").is_file());
    assert!(root.join("docs/held-out-protocol.md").is_file());
}
