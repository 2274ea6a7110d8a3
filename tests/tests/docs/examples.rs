//! The harness over the repository's own Markdown, and over the fixtures that show it passes
//! what it should and reports every failure it should.

use crate::harness::{self, Report};
use std::path::PathBuf;

/// A scratch folder of this test binary for the commands' output files.
fn scratch(tag: &str) -> PathBuf {
    std::env::temp_dir()
        .join("stack-doc-examples")
        .join(format!("{tag}-{}", std::process::id()))
}

fn fixture(name: &str) -> PathBuf {
    stack_tests::workspace()
        .join("tests/fixtures/doc-examples")
        .join(name)
}

fn run(files: &[PathBuf], tag: &str, progress: bool) -> Report {
    let root = stack_tests::workspace();
    let dir = scratch(tag);
    let report = harness::run_files(&root, files, &stack_tests::bin_dir(), &dir, progress);
    let _ = std::fs::remove_dir_all(&dir);
    report
}

/// Every command shown in README.md and the book runs and prints what the page says.
#[test]
fn every_command_in_the_readme_and_the_book_runs() {
    let root = stack_tests::workspace();
    let _lock = crate::isolation::lock().expect("the doc examples' lock");
    let running = crate::isolation::running_graphs(&root);
    assert!(running.is_empty(), "{}", running.join("\n"));
    let report = run(&harness::doc_files(&root), "docs", true);
    harness::note(report.summary().lines().next().unwrap_or(""));
    assert!(report.ok(), "{}", report.summary());
}

/// The passing fixture passes: prompts, continuation, `[..]`, `# exit:`, `# timeout:`, no-run,
/// the skipped `./dev.sh` commands and the built `stack` on PATH.
#[test]
fn the_passing_fixture_passes() {
    let report = run(&[fixture("pass.md")], "pass", false);
    assert!(report.ok(), "{}", report.summary());
    assert_eq!(
        (report.blocks, report.no_run, report.ran, report.skipped),
        (5, 1, 6, 2),
        "{}",
        report.summary()
    );
}

/// The failing fixture: every failure and problem is listed, each naming its file and line.
#[test]
fn every_failure_of_the_failing_fixture_is_listed() {
    let report = run(&[fixture("fail.md")], "fail", false);
    let s = report.summary();
    let f = &report.failures;
    assert_eq!(f.len(), 4, "{s}");
    let has = |i: usize, want: &str| assert!(f[i].contains(want), "failure {i}: {want}\n{s}");
    has(0, "fail.md:6: $ echo one");
    has(
        0,
        "expected line tests/fixtures/doc-examples/fail.md:8 not found: three",
    );
    has(0, "| one");
    has(1, "fail.md:12: $ exit 3");
    has(1, "exit code 3, expected 0");
    has(2, "fail.md:16: $ true");
    has(2, "exit code 0, expected 2");
    has(3, "fail.md:22: $ echo started; sleep 30");
    has(3, "timed out after 1 s");
    has(3, "| started");
    let p = &report.problems;
    assert_eq!(p.len(), 3, "{s}");
    assert!(p[0].contains("fail.md:26: `stack check config/wheelchair.toml` in the ```sh block"));
    assert!(p[1].contains("fail.md:29: a ```console,no-run block must give its reason"));
    assert!(p[2].contains("fail.md:33: ```console,ignore"), "{s}");
}
