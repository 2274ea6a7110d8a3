//! `cli.md`: every `stack` subcommand's `--help`, found by running the built binary from
//! `stack --help` down, grouped as `stack --help` groups them.

use crate::{DocError, header};
use std::path::Path;

/// The page; `stack` is the built binary.
pub fn cli_page(stack: &Path) -> Result<String, DocError> {
    let top = help(stack, &[])?;
    let mut out = header(
        "Command-line reference",
        "`stack --help` and every `stack COMMAND --help` of the built binary",
    );
    out.push_str("## `stack`\n\n");
    push_help(&mut out, &top);
    for (group, commands) in groups(&top) {
        out.push_str(&format!("## {group}\n\n"));
        for c in commands {
            command(stack, &[c.as_str()], 3, &mut out)?;
        }
    }
    Ok(out)
}

/// `stack ARGS... --help`.
fn help(stack: &Path, args: &[&str]) -> Result<String, DocError> {
    let command = format!("stack {} --help", args.join(" ")).replace("  ", " ");
    let out = std::process::Command::new(stack)
        .args(args)
        .arg("--help")
        .env("NO_COLOR", "1")
        .env_remove("CLICOLOR_FORCE")
        .output()
        .map_err(|e| DocError::Run {
            command: command.clone(),
            reason: format!("{} ({e})", stack.display()),
        })?;
    if !out.status.success() {
        return Err(DocError::Run {
            command,
            reason: format!("{}: {}", out.status, String::from_utf8_lossy(&out.stderr)),
        });
    }
    String::from_utf8(out.stdout).map_err(|e| DocError::Run {
        command,
        reason: e.to_string(),
    })
}

fn push_help(out: &mut String, text: &str) {
    out.push_str("```text\n");
    out.push_str(text.trim_end());
    out.push_str("\n```\n\n");
}

/// The help of `stack PATH...` at heading `level`, then its subcommands one level down.
fn command(stack: &Path, path: &[&str], level: usize, out: &mut String) -> Result<(), DocError> {
    let text = help(stack, path)?;
    out.push_str(&format!(
        "{} `stack {}`\n\n",
        "#".repeat(level.min(6)),
        path.join(" ")
    ));
    push_help(out, &text);
    for (_, subs) in groups(&text) {
        for s in subs {
            let mut p = path.to_vec();
            p.push(&s);
            command(stack, &p, level + 1, out)?;
        }
    }
    Ok(())
}

/// The subcommand lists of a help text: each heading (`Commands:`, or a custom group) with
/// the commands under it, `help` left out; commands listed after a blank line inside a group
/// stay in it.
pub(crate) fn groups(help: &str) -> Vec<(String, Vec<String>)> {
    let mut out: Vec<(String, Vec<String>)> = Vec::new();
    let mut current: Option<usize> = None;
    for line in help.lines() {
        if !line.starts_with(' ') && line.ends_with(':') && !line.is_empty() {
            let name = line.trim_end_matches(':');
            current = if ["Usage", "Options", "Arguments"].contains(&name) {
                None
            } else {
                out.push((name.to_string(), Vec::new()));
                Some(out.len() - 1)
            };
            continue;
        }
        let Some(i) = current else { continue };
        let Some(rest) = line.strip_prefix("  ") else {
            continue;
        };
        if rest.starts_with(' ') || rest.starts_with('-') {
            continue;
        }
        if let Some(word) = rest.split_whitespace().next()
            && word != "help"
        {
            out[i].1.push(word.to_string());
        }
    }
    out.retain(|(_, c)| !c.is_empty());
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn groups_keep_their_headings_and_leave_help_out() {
        let text = "About\n\nUsage: stack <COMMAND>\n\nOperate a graph:\n  launch   start\n  \
                    check    validate\n\nStudy:\n  bmi      train\n\n  help     this\n\n\
                    Options:\n  -h, --help  Print help\n";
        assert_eq!(
            groups(text),
            [
                (
                    "Operate a graph".to_string(),
                    vec!["launch".to_string(), "check".into()]
                ),
                ("Study".to_string(), vec!["bmi".to_string()]),
            ]
        );
        assert!(groups("Usage: stack x\n\nOptions:\n  -h  help\n").is_empty());
    }
}
