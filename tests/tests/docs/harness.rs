//! The harness over a set of Markdown files: every problem of every file, then every command of
//! every ```console block run in order, all failures collected.

use crate::parse::{self, Command};
use crate::run;
use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// What a run of the harness found.
#[derive(Debug, Default)]
pub struct Report {
    /// Markdown files read.
    pub files: usize,
    /// ```console blocks (run or not).
    pub blocks: usize,
    /// ```console,no-run blocks.
    pub no_run: usize,
    /// Commands run.
    pub ran: usize,
    /// Commands skipped (`./dev.sh demo|test|docs`).
    pub skipped: usize,
    /// Commands judged against the output of the same command run earlier ([`reusable`]).
    pub reused: usize,
    /// Problems of the files themselves (a hidden command, a bad directive).
    pub problems: Vec<String>,
    /// How many problems are commands hidden in shell blocks.
    pub hidden: usize,
    /// Commands that failed, each message naming file, line, command, exit code, output.
    pub failures: Vec<String>,
    /// Time spent running commands.
    pub elapsed: Duration,
}

impl Report {
    /// Everything wrong, ready for a panic message.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "{} files, {} console blocks ({} no-run), {} commands run, {} reused, {} skipped, \
             {:.1} s; {} problems, {} failures\n",
            self.files,
            self.blocks,
            self.no_run,
            self.ran,
            self.reused,
            self.skipped,
            self.elapsed.as_secs_f64(),
            self.problems.len(),
            self.failures.len()
        );
        for p in &self.problems {
            s.push_str(&format!("problem: {p}\n"));
        }
        if self.hidden > 0 {
            s.push_str(&format!(
                "({} of them) {}\n",
                self.hidden,
                parse::HIDDEN_HINT
            ));
        }
        for f in &self.failures {
            s.push_str(&format!("FAILED: {f}"));
        }
        s
    }

    /// Whether nothing is wrong.
    pub fn ok(&self) -> bool {
        self.problems.is_empty() && self.failures.is_empty()
    }
}

/// README.md and every `.md` under docs/ except docs/reference/ (generated help text), sorted.
pub fn doc_files(root: &Path) -> Vec<PathBuf> {
    let mut files = vec![root.join("README.md")];
    let mut dirs = vec![root.join("docs")];
    while let Some(dir) = dirs.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            let rel = p.strip_prefix(root).unwrap_or(&p);
            if rel.starts_with("docs/reference") || rel.starts_with("target") {
                continue;
            }
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "md") {
                files.push(p);
            }
        }
    }
    files.sort();
    files
}

/// A line straight to the test's stderr: libtest captures `eprintln!`, not this, so the
/// progress and the skip notes show in `cargo test` output.
pub fn note(line: &str) {
    let _ = writeln!(std::io::stderr(), "docs: {line}");
}

/// Reads `files` (named relative to `root` in messages) and runs their commands from `root`
/// with `bin` first on PATH, each one's output in a file under `scratch`; `progress`: a line per
/// command on stderr (off for the fixtures, whose failures are wanted).
pub fn run_files(
    root: &Path,
    files: &[PathBuf],
    bin: &Path,
    scratch: &Path,
    progress: bool,
) -> Report {
    let mut report = Report::default();
    let mut commands = Vec::new();
    for f in files {
        let name = f.strip_prefix(root).unwrap_or(f).display().to_string();
        let text = match std::fs::read_to_string(f) {
            Ok(t) => t,
            Err(e) => {
                report.problems.push(format!("{name}: cannot read: {e}"));
                continue;
            }
        };
        let ex = parse::examples(&name, &text);
        report.files += 1;
        report.blocks += ex.blocks;
        report.no_run += ex.no_run;
        report.problems.extend(ex.problems);
        report.hidden += ex.hidden;
        commands.extend(ex.commands);
    }
    if let Err(e) = std::fs::create_dir_all(scratch) {
        report.problems.push(format!("{}: {e}", scratch.display()));
        return report;
    }
    let t0 = Instant::now();
    let mut done = HashMap::new();
    for (i, cmd) in commands.iter().enumerate() {
        let out = scratch.join(format!("out-{i}.txt"));
        run_one(root, bin, &out, cmd, progress, &mut report, &mut done);
    }
    report.elapsed = t0.elapsed();
    report
}

/// Whether a command may be judged against an earlier run of the same text instead of running
/// again: a plain command (no redirection, pipe, background job or list), so running it twice
/// from the same state does the same thing. The book repeats a few slow ones on purpose (each
/// page names the `stack synth` or `stack bmi train` it needs); they run once per harness run.
pub fn reusable(script: &str) -> bool {
    !script.contains(['>', '<', '|', '&', ';', '$', '`'])
}

/// Runs (or skips, or reuses: [`reusable`]) one command and records the outcome in `report`;
/// `done` holds the successful outcomes of reusable commands by their text.
fn run_one(
    root: &Path,
    bin: &Path,
    out: &Path,
    cmd: &Command,
    progress: bool,
    report: &mut Report,
    done: &mut HashMap<String, run::Outcome>,
) {
    let one_line = cmd.script.replace("\\\n", " ");
    if let Some(why) = &cmd.skip {
        report.skipped += 1;
        progress.then(|| note(&format!("{}:{}: skipped: {why}", cmd.file, cmd.line)));
        return;
    }
    if let Some(o) = done.get(&cmd.script) {
        report.reused += 1;
        let verdict = match run::judge(cmd, o) {
            Some(f) => {
                report.failures.push(f);
                "FAILED"
            }
            None => "ok",
        };
        progress.then(|| {
            note(&format!(
                "{}:{}: {verdict}, the output of its earlier run: $ {one_line}",
                cmd.file, cmd.line
            ))
        });
        return;
    }
    report.ran += 1;
    match run::run(&cmd.script, root, bin, cmd.timeout, out) {
        Ok(o) => {
            let verdict = match run::judge(cmd, &o) {
                Some(f) => {
                    report.failures.push(f);
                    "FAILED"
                }
                None => "ok",
            };
            let secs = o.elapsed.as_secs_f64();
            progress.then(|| {
                note(&format!(
                    "{}:{}: {verdict} in {secs:.1} s: $ {one_line}",
                    cmd.file, cmd.line
                ))
            });
            if verdict == "ok" && reusable(&cmd.script) {
                done.insert(cmd.script.clone(), o);
            }
        }
        Err(e) => report.failures.push(format!(
            "{}:{}: $ {one_line}\n    could not run it: {e}\n",
            cmd.file, cmd.line
        )),
    }
}
