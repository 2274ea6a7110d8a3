//! Running one command of the book and judging its output.

use crate::parse::Command;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

/// How long a timed-out command's process group has after SIGTERM before SIGKILL.
const TERM_GRACE: Duration = Duration::from_secs(5);

/// Lines of output a failure shows.
const TAIL: usize = 20;

/// What a command did.
#[derive(Debug)]
pub struct Outcome {
    /// Its exit code (None: killed by a signal, or timed out).
    pub code: Option<i32>,
    /// stdout and stderr interleaved as written (one file both write to).
    pub output: String,
    /// Whether it ran past its timeout and was killed.
    pub timed_out: bool,
    /// How long it ran.
    pub elapsed: Duration,
}

/// Runs `script` with `bash -c` in `cwd`, `path_first` ahead of `$PATH`, stdin on /dev/null, its
/// output into `out_file`, in its own process group; after `timeout` the group gets SIGTERM,
/// then SIGKILL, and is reaped. Whatever the command left running in its group is killed too.
pub fn run(
    script: &str,
    cwd: &Path,
    path_first: &Path,
    timeout: Duration,
    out_file: &Path,
) -> std::io::Result<Outcome> {
    let out = std::fs::File::create(out_file)?;
    let path = match std::env::var_os("PATH") {
        Some(p) => format!("{}:{}", path_first.display(), p.to_string_lossy()),
        None => path_first.display().to_string(),
    };
    let started = Instant::now();
    let mut child = std::process::Command::new("bash")
        .arg("-c")
        .arg(script)
        .current_dir(cwd)
        .env("PATH", path)
        .stdin(Stdio::null())
        .stdout(out.try_clone()?)
        .stderr(out)
        .process_group(0)
        .spawn()?;
    let pgid = child.id() as i32;
    let mut timed_out = false;
    let status = loop {
        if let Some(s) = child.try_wait()? {
            break Some(s);
        }
        if started.elapsed() > timeout {
            timed_out = true;
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let status = match status {
        Some(s) => s,
        None => stop_group(pgid, &mut child)?,
    };
    // SAFETY: signalling the process group this command was started in (stray background jobs).
    unsafe { libc::killpg(pgid, libc::SIGKILL) };
    let elapsed = started.elapsed();
    let bytes = std::fs::read(out_file)?;
    Ok(Outcome {
        code: if timed_out { None } else { status.code() },
        output: String::from_utf8_lossy(&bytes).into_owned(),
        timed_out,
        elapsed,
    })
}

/// SIGTERM to the group, SIGKILL after [`TERM_GRACE`], and the leader reaped.
fn stop_group(
    pgid: i32,
    child: &mut std::process::Child,
) -> std::io::Result<std::process::ExitStatus> {
    // SAFETY: signalling the process group this command was started in.
    unsafe { libc::killpg(pgid, libc::SIGTERM) };
    let t0 = Instant::now();
    while t0.elapsed() < TERM_GRACE {
        if let Some(s) = child.try_wait()? {
            return Ok(s);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    // SAFETY: as above; whatever ignored SIGTERM.
    unsafe { libc::killpg(pgid, libc::SIGKILL) };
    child.wait()
}

/// Whether `line` holds `pattern` (anywhere in it), where `[..]` in the pattern matches any
/// text: the pieces between the `[..]`s appear in the line in order.
pub fn line_matches(pattern: &str, line: &str) -> bool {
    let mut rest = line;
    for part in pattern.split("[..]").filter(|p| !p.is_empty()) {
        match rest.find(part) {
            Some(at) => rest = &rest[at + part.len()..],
            None => return false,
        }
    }
    true
}

/// The first expected line (with its line number) not found in `output`, the expected lines
/// taken in order, each in a later line than the one before.
pub fn first_missing<'a>(
    expected: &'a [(usize, String)],
    output: &str,
) -> Option<&'a (usize, String)> {
    let mut lines = output.lines();
    expected
        .iter()
        .find(|(_, want)| !lines.any(|got| line_matches(want, got)))
}

/// The failure message of `cmd`, or None if it did what its block says.
pub fn judge(cmd: &Command, o: &Outcome) -> Option<String> {
    let missing = first_missing(&cmd.expected, &o.output);
    let code_ok = o.code == Some(cmd.exit);
    if code_ok && missing.is_none() {
        return None;
    }
    let mut msg = format!("{}:{}: $ {}\n", cmd.file, cmd.line, cmd.script);
    if o.timed_out {
        let t = cmd.timeout.as_secs();
        msg.push_str(&format!(
            "    timed out after {t} s and was killed (`# timeout: S` in the block raises it)\n"
        ));
    } else {
        let code = o
            .code
            .map_or("none (killed by a signal)".into(), |c| c.to_string());
        msg.push_str(&format!("    exit code {code}, expected {}\n", cmd.exit));
    }
    if let Some((n, want)) = missing {
        msg.push_str(&format!(
            "    expected line {}:{n} not found: {want}\n",
            cmd.file
        ));
    }
    let lines: Vec<&str> = o.output.lines().collect();
    let tail = &lines[lines.len().saturating_sub(TAIL)..];
    msg.push_str(&format!(
        "    last {} of {} output lines:\n",
        tail.len(),
        lines.len()
    ));
    for l in tail {
        msg.push_str(&format!("    | {l}\n"));
    }
    Some(msg)
}
