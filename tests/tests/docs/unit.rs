//! The parser and the matcher on their own, with negative controls.

use crate::parse::{DEFAULT_TIMEOUT, examples, fences};
use crate::run::{Outcome, first_missing, judge, line_matches};
use std::time::Duration;

/// The examples of a page of `lines`, which must have no problems.
fn parsed(lines: &[&str]) -> crate::parse::Examples {
    let ex = examples("f.md", &md(lines));
    assert!(ex.problems.is_empty(), "{:?}", ex.problems);
    ex
}

/// The problems of a page `file` of `lines`.
fn problems(file: &str, lines: &[&str]) -> Vec<String> {
    examples(file, &md(lines)).problems
}

fn md(blocks: &[&str]) -> String {
    blocks.join("\n")
}

#[test]
fn fences_keep_line_numbers_and_strip_the_list_indentation() {
    let text = "x\n  ```console\n  $ echo a\n  a\n  ```\n~~~~sh\n```\nstack x\n~~~~\n";
    let f = fences(text);
    assert_eq!(f.len(), 2, "{f:?}");
    assert_eq!((f[0].info.as_str(), f[0].line), ("console", 2));
    assert_eq!(f[0].body, vec![(3, "$ echo a".into()), (4, "a".into())]);
    // A shorter or different fence inside does not close it.
    assert_eq!(f[1].info, "sh");
    assert_eq!(f[1].body.len(), 2, "{f:?}");
}

#[test]
fn a_command_with_continuation_and_its_expected_lines() {
    let ex = parsed(&[
        "```console",
        "$ stack bmi eval --edf a.edf \\",
        "  --json",
        "one",
        "",
        "two [..] three",
        "$ echo next",
        "```",
    ]);
    assert_eq!(ex.commands.len(), 2);
    let c = &ex.commands[0];
    assert_eq!((c.line, c.exit, c.timeout), (2, 0, DEFAULT_TIMEOUT));
    assert_eq!(c.script, "stack bmi eval --edf a.edf \\\n--json");
    let want: Vec<(usize, String)> = vec![(4, "one".into()), (6, "two [..] three".into())];
    assert_eq!(c.expected, want);
    assert_eq!(ex.commands[1].line, 7);
    assert!(ex.commands[1].expected.is_empty());
}

#[test]
fn exit_and_timeout_apply_to_their_command_or_above_the_first_to_all() {
    let ex = parsed(&[
        "```console",
        "# timeout: 600",
        "$ a",
        "# exit: 2",
        "$ b",
        "# timeout: 5",
        "```",
    ]);
    let c = &ex.commands;
    assert_eq!((c[0].exit, c[0].timeout), (2, Duration::from_secs(600)));
    assert_eq!((c[1].exit, c[1].timeout), (0, Duration::from_secs(5)));
}

#[test]
fn bad_directives_and_blocks_are_problems() {
    let p = problems(
        "f.md",
        &[
            "```console",
            "stray output",
            "$ a",
            "# exit: many",
            "# timeout: 0",
            "# no-run: but it runs",
            "```",
            "```console",
            "just output",
            "```",
            "```console,no-run",
            "# no-run:",
            "```",
        ],
    );
    assert_eq!(p.len(), 7, "{p:#?}");
    for (i, want) in [
        "f.md:2: output before",
        "f.md:4: `# exit: many`",
        "f.md:5: `# timeout: 0`",
        "f.md:6: `# no-run: but it runs` in a ```console block that runs",
        "f.md:9: output before",
        "f.md:8: a ```console block with no `$ ` command",
        "f.md:11: a ```console,no-run block must give its reason",
    ]
    .iter()
    .enumerate()
    {
        assert!(p[i].starts_with(want), "{i}: {want}\n{p:#?}");
    }
}

#[test]
fn a_stack_command_in_a_sh_block_is_an_error_and_other_sh_is_not() {
    let p = problems(
        "R.md",
        &[
            "```sh",
            "D=data",
            "stack launch --duration 10",
            "  ./dev.sh arm",
            "$ stack top",
            "cargo test  # stack is fine mid-line",
            "```",
            "```bash",
            "stackless",
            "```",
            "```",
            "stack launch",
            "```",
        ],
    );
    assert_eq!(p.len(), 3, "{p:#?}");
    assert!(p[0].starts_with("R.md:3: `stack launch --duration 10` in the ```sh block of line 1"));
    assert!(p[1].starts_with("R.md:4: `./dev.sh arm`"), "{}", p[1]);
    assert!(p[2].starts_with("R.md:5: `stack top`"), "{}", p[2]);
}

#[test]
fn dev_sh_demo_test_and_docs_are_skipped_and_arm_is_not() {
    let text = md(&[
        "```console",
        "$ ./dev.sh demo",
        "$ ./dev.sh test --quick",
        "$ ./dev.sh docs",
        "$ ./dev.sh arm",
        "```",
    ]);
    let skip: Vec<bool> = examples("f.md", &text)
        .commands
        .iter()
        .map(|c| c.skip.is_some())
        .collect();
    assert_eq!(skip, [true, true, true, false]);
}

#[test]
fn wildcards_match_any_text_within_one_line() {
    assert!(line_matches(
        "ok ([..] processes)",
        "c.toml: ok (4 processes)"
    ));
    assert!(line_matches("[..]b[..]", "abc"));
    assert!(line_matches("summary", "stack summary: 20 s"));
    // Negative controls: order within the line, and no wildcard across lines.
    assert!(!line_matches("b[..]a", "ab"));
    assert!(!line_matches(
        "ok (5 processes)",
        "c.toml: ok (4 processes)"
    ));
    assert!(first_missing(&[(1, "a[..]b".into())], "a\nb").is_some());
}

#[test]
fn expected_lines_are_found_in_order_with_other_lines_between() {
    let out = "header\none\nnoise\ntwo\nthree\n";
    let want = |v: &[&str]| -> Vec<(usize, String)> {
        v.iter()
            .enumerate()
            .map(|(i, s)| (i + 1, s.to_string()))
            .collect()
    };
    assert_eq!(first_missing(&want(&["one", "three"]), out), None);
    // Negative controls: a line not in the output, and two lines out of order.
    assert_eq!(
        first_missing(&want(&["one", "four"]), out),
        Some(&(2, "four".to_string()))
    );
    assert_eq!(
        first_missing(&want(&["three", "one"]), out),
        Some(&(2, "one".to_string()))
    );
}

#[test]
fn a_failure_names_file_line_command_code_missing_line_and_the_tail() {
    let ex = examples("g.md", "```console\n$ x\n# exit: 2\nwanted\n```\n");
    let cmd = &ex.commands[0];
    let output: String = (1..=30).map(|i| format!("line {i}\n")).collect();
    let o = Outcome {
        code: Some(2),
        output,
        timed_out: false,
        elapsed: Duration::ZERO,
    };
    let msg = judge(cmd, &o).expect("wanted is missing");
    for want in [
        "g.md:2: $ x",
        "exit code 2, expected 2",
        "expected line g.md:4 not found: wanted",
        "last 20 of 30 output lines",
        "| line 11\n",
        "| line 30\n",
    ] {
        assert!(msg.contains(want), "{want}\n{msg}");
    }
    assert!(!msg.contains("| line 10\n"), "{msg}");
    let ok = Outcome {
        output: "wanted\n".into(),
        ..o
    };
    assert_eq!(judge(cmd, &ok), None);
}
