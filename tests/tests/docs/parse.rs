//! The examples of a Markdown file: its fenced blocks, the commands of its ```console blocks
//! with their expected output, and the problems that would let a command hide from the harness.

use std::time::Duration;

/// A command's timeout when its block states none (`# timeout: S`).
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(180);

/// Info-string languages whose blocks may not hold a `stack` or `./dev.sh` command.
const SHELL_LANGS: [&str; 3] = ["sh", "bash", "shell"];

/// `./dev.sh` commands the harness does not run, and why.
const NOT_RERUN: [(&str, &str); 3] = [
    (
        "demo",
        "a release build and a 20 s graph; `stack launch` runs it in the book",
    ),
    ("test", "the whole suite, of which this harness is a part"),
    (
        "docs",
        "the book's build (or its server), which `./dev.sh test` runs",
    ),
];

/// How to fix a command in a ```sh block, said once under the list of them.
pub const HIDDEN_HINT: &str = "a `stack` or `./dev.sh` command in a ```sh/```bash/```shell block is \
    hidden from the harness: write the block as ```console (`$ ` before each command, its output \
    below), or as ```console,no-run with `# no-run: <reason>` on its first line";

/// One fenced code block.
#[derive(Debug, PartialEq)]
pub struct Fence {
    /// The info string after the opening fence, trimmed.
    pub info: String,
    /// 1-based line number of the opening fence.
    pub line: usize,
    /// The lines inside the fences, each with its 1-based line number.
    pub body: Vec<(usize, String)>,
}

/// One command of a ```console block.
#[derive(Debug, Clone, PartialEq)]
pub struct Command {
    /// The file, as shown in messages.
    pub file: String,
    /// 1-based line of its `$ `.
    pub line: usize,
    /// What `bash -c` runs: the text after `$ `, continuation lines joined by `\` + newline.
    pub script: String,
    /// The expected output lines (non-empty ones), with their line numbers.
    pub expected: Vec<(usize, String)>,
    /// Its timeout.
    pub timeout: Duration,
    /// Its expected exit code.
    pub exit: i32,
    /// Why it is not run (`./dev.sh demo|test|docs`), if it is not.
    pub skip: Option<String>,
}

/// What a file holds: the commands to run, and the problems that fail the harness by themselves.
#[derive(Debug, Default)]
pub struct Examples {
    /// Commands of its ```console blocks, in order.
    pub commands: Vec<Command>,
    /// ```console blocks seen (run or not).
    pub blocks: usize,
    /// ```console,no-run blocks seen.
    pub no_run: usize,
    /// `FILE:LINE: what is wrong`.
    pub problems: Vec<String>,
    /// How many of the problems are commands in a shell block ([`HIDDEN_HINT`]).
    pub hidden: usize,
}

/// The fenced blocks of `text` (``` or ~~~, three or more, indented or not; an unclosed fence
/// runs to the end of the file). Lines inside lose the opening fence's indentation.
pub fn fences(text: &str) -> Vec<Fence> {
    let mut out = Vec::new();
    let mut open: Option<(char, usize, usize, Fence)> = None;
    for (i, raw) in text.lines().enumerate() {
        let n = i + 1;
        let indent = raw.len() - raw.trim_start().len();
        let trimmed = raw.trim_start();
        match open.take() {
            None => {
                if let Some((ch, len)) = fence_marker(trimmed) {
                    let info = trimmed[len..].trim().to_string();
                    let fence = Fence {
                        info,
                        line: n,
                        body: Vec::new(),
                    };
                    open = Some((ch, len, indent, fence));
                }
            }
            Some((ch, len, ind, mut fence)) => {
                let closes = fence_marker(trimmed)
                    .is_some_and(|(c, l)| c == ch && l >= len && trimmed[l..].trim().is_empty());
                if closes {
                    out.push(fence);
                } else {
                    let strip = indent.min(ind);
                    fence.body.push((n, raw[strip..].to_string()));
                    open = Some((ch, len, ind, fence));
                }
            }
        }
    }
    out.extend(open.map(|(_, _, _, f)| f));
    out
}

/// The fence character and run length that `line` (without indentation) opens with.
fn fence_marker(line: &str) -> Option<(char, usize)> {
    let ch = line.chars().next().filter(|c| *c == '`' || *c == '~')?;
    let len = line.chars().take_while(|c| *c == ch).count();
    (len >= 3).then_some((ch, len))
}

/// The examples of the Markdown `text` of `file`.
pub fn examples(file: &str, text: &str) -> Examples {
    let mut ex = Examples::default();
    for fence in fences(text) {
        let lang = fence.info.split([',', ' ', '{']).next().unwrap_or("");
        if fence.info == "console" {
            ex.blocks += 1;
            console_block(file, &fence, &mut ex);
        } else if lang == "console" {
            ex.blocks += 1;
            not_run_block(file, &fence, &mut ex);
        } else if SHELL_LANGS.contains(&lang) {
            shell_block(file, &fence, &mut ex);
        }
    }
    ex
}

/// A ```console,ATTR block: only `no-run`, with its reason on the first line.
fn not_run_block(file: &str, fence: &Fence, ex: &mut Examples) {
    if fence.info != "console,no-run" {
        ex.problems.push(format!(
            "{file}:{}: ```{} : the only console attribute is `no-run` (```console,no-run)",
            fence.line, fence.info
        ));
        return;
    }
    ex.no_run += 1;
    let reason = fence
        .body
        .first()
        .and_then(|(_, l)| l.trim().strip_prefix("# no-run:"))
        .map(str::trim)
        .unwrap_or("");
    if reason.is_empty() {
        ex.problems.push(format!(
            "{file}:{}: a ```console,no-run block must give its reason on its first line: \
             `# no-run: <reason>`",
            fence.line
        ));
    }
}

/// A ```sh / ```bash / ```shell block: an error if a line is a `stack` or `./dev.sh` command.
fn shell_block(file: &str, fence: &Fence, ex: &mut Examples) {
    for (n, line) in &fence.body {
        let l = line.trim_start();
        let l = l.strip_prefix("$ ").unwrap_or(l);
        if l.starts_with("stack ") || l.starts_with("./dev.sh ") || l == "stack" {
            ex.hidden += 1;
            ex.problems.push(format!(
                "{file}:{n}: `{}` in the ```{} block of line {}",
                l.trim_end(),
                fence.info,
                fence.line
            ));
        }
    }
}

/// A directive line of a console block that runs: `# timeout: S` or `# exit: N`.
enum Directive {
    Timeout(Duration),
    Exit(i32),
}

/// `line` as a directive: None if it is none, Some(Err) if it is one with a bad value.
fn directive(line: &str) -> Option<Result<Directive, String>> {
    let l = line.trim();
    if let Some(v) = l.strip_prefix("# timeout:") {
        return Some(match v.trim().parse::<u64>() {
            Ok(s) if s > 0 => Ok(Directive::Timeout(Duration::from_secs(s))),
            _ => Err(format!("`{l}`: expected whole seconds > 0")),
        });
    }
    if let Some(v) = l.strip_prefix("# exit:") {
        return Some(match v.trim().parse::<i32>() {
            Ok(c) if (0..=255).contains(&c) => Ok(Directive::Exit(c)),
            _ => Err(format!("`{l}`: expected an exit code 0..=255")),
        });
    }
    if l.starts_with("# no-run:") {
        return Some(Err(format!(
            "`{l}` in a ```console block that runs: make it ```console,no-run"
        )));
    }
    None
}

/// The commands of a ```console block.
fn console_block(file: &str, fence: &Fence, ex: &mut Examples) {
    let (mut timeout, mut exit) = (DEFAULT_TIMEOUT, 0);
    let first = ex.commands.len();
    let mut lines = fence.body.iter();
    while let Some((n, line)) = lines.next() {
        let in_command = ex.commands.len() > first;
        match directive(line) {
            Some(Err(e)) => ex.problems.push(format!("{file}:{n}: {e}")),
            Some(Ok(d)) => {
                let cmd = ex.commands.last_mut().filter(|_| in_command);
                match (d, cmd) {
                    (Directive::Timeout(t), Some(c)) => c.timeout = t,
                    (Directive::Exit(e), Some(c)) => c.exit = e,
                    (Directive::Timeout(t), None) => timeout = t,
                    (Directive::Exit(e), None) => exit = e,
                }
            }
            None if line.starts_with("$ ") || line.trim_end() == "$" => {
                let mut script = line[1..].trim().to_string();
                while script.ends_with('\\') {
                    let Some((_, next)) = lines.next() else { break };
                    let next = next.trim();
                    script.push('\n');
                    script.push_str(next.strip_prefix("> ").unwrap_or(next));
                }
                if script.is_empty() {
                    ex.problems.push(format!("{file}:{n}: `$` with no command"));
                    continue;
                }
                let skip = not_rerun(&script);
                let (line, file) = (*n, file.to_string());
                let expected = Vec::new();
                ex.commands.push(Command {
                    file,
                    line,
                    script,
                    expected,
                    timeout,
                    exit,
                    skip,
                });
            }
            None if line.trim().is_empty() => {}
            None if in_command => {
                if let Some(c) = ex.commands.last_mut() {
                    c.expected.push((*n, line.trim().to_string()));
                }
            }
            None if line.trim_start().starts_with('#') => {}
            None => ex.problems.push(format!(
                "{file}:{n}: output before the block's first `$ ` command"
            )),
        }
    }
    if ex.commands.len() == first {
        ex.problems.push(format!(
            "{file}:{}: a ```console block with no `$ ` command (use ```text for output alone)",
            fence.line
        ));
    }
}

/// Why `script` is not run, if it is `./dev.sh demo|test|docs ...`.
fn not_rerun(script: &str) -> Option<String> {
    let mut words = script.split_whitespace();
    let (Some("./dev.sh"), Some(sub)) = (words.next(), words.next()) else {
        return None;
    };
    let (_, why) = NOT_RERUN.iter().find(|(name, _)| *name == sub)?;
    Some(format!("`./dev.sh {sub}` is not run by the harness: {why}"))
}
