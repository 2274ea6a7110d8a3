//! The book's Reference pages (`docs/reference/`) are generated from the code by
//! `stack-docgen`: regenerated here, each must equal its committed file, so a change to a
//! config key, a subcommand, a topic or a JSON field that is not regenerated fails.

use stack_tests::{stack, workspace};
use std::sync::OnceLock;

/// The generated pages (once per test binary: the CLI page runs `stack --help` for every
/// subcommand).
fn pages() -> &'static [(&'static str, String)] {
    static PAGES: OnceLock<Vec<(&'static str, String)>> = OnceLock::new();
    PAGES.get_or_init(|| {
        stack_docgen::pages(&workspace(), &stack()).unwrap_or_else(|e| panic!("docgen: {e}"))
    })
}

#[test]
fn the_committed_reference_pages_are_the_generated_ones() {
    let p = pages();
    let names: Vec<&str> = p.iter().map(|(n, _)| *n).collect();
    assert_eq!(
        names,
        ["config.md", "cli.md", "topics.md", "summary-json.md"]
    );
    let stale = stack_docgen::stale(&workspace(), p);
    assert!(
        stale.is_empty(),
        "stale reference pages; run `{}` and commit docs/reference/:\n{}",
        stack_docgen::REGENERATE,
        stale.join("\n")
    );
}

/// Negative control: the committed pages copied with one line of `config.md` altered are
/// reported, naming the page and that line; the other pages are not.
#[test]
fn an_altered_page_is_reported_with_its_line() {
    let root = std::env::temp_dir().join(format!("stack-docgen-{}", std::process::id()));
    let dir = root.join(stack_docgen::REFERENCE_DIR);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    let committed = workspace().join(stack_docgen::REFERENCE_DIR);
    for (name, _) in pages() {
        let text = std::fs::read_to_string(committed.join(name)).expect("committed page");
        let text = if *name == "config.md" {
            text.replacen("| `rate_hz` |", "| `rate_khz` |", 1)
        } else {
            text
        };
        std::fs::write(dir.join(name), text).expect("copy");
    }
    let line = pages()[0]
        .1
        .lines()
        .position(|l| l.starts_with("| `rate_hz` |"))
        .expect("a rate_hz row")
        + 1;
    let stale = stack_docgen::stale(&root, pages());
    let _ = std::fs::remove_dir_all(&root);
    assert_eq!(stale.len(), 1, "{stale:?}");
    let want = format!("docs/reference/config.md:{line}: committed `| `rate_khz` |");
    assert!(stale[0].starts_with(&want), "{} vs {want}", stale[0]);
}
