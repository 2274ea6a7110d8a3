//! `docgen --write`: regenerate the book's Reference pages into `docs/reference/`;
//! `docgen --check`: exit 1 listing the stale ones. The `stack` binary whose `--help` the CLI
//! page shows is built first (`cargo build -p stack-launcher --bin stack`) unless `--stack
//! PATH` names one.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

fn usage() -> ExitCode {
    eprintln!("usage: docgen (--write | --check) [--stack PATH]");
    ExitCode::from(2)
}

/// The workspace root (this crate is `tools/docgen`).
fn root() -> PathBuf {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    here.ancestors().nth(2).unwrap_or(here).to_path_buf()
}

/// `stack` beside this binary, built first.
fn build_stack(root: &Path) -> Result<PathBuf, String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let status = std::process::Command::new(&cargo)
        .args(["build", "-p", "stack-launcher", "--bin", "stack"])
        .current_dir(root)
        .status()
        .map_err(|e| format!("{cargo} build -p stack-launcher --bin stack: {e}"))?;
    if !status.success() {
        return Err(format!(
            "cargo build -p stack-launcher --bin stack: {status}"
        ));
    }
    let exe = std::env::current_exe().map_err(|e| format!("this binary's path: {e}"))?;
    Ok(exe.with_file_name("stack"))
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mode = match args.first().map(String::as_str) {
        Some(m @ ("--write" | "--check")) => m.to_string(),
        _ => return usage(),
    };
    let root = root();
    let stack = match args.get(1).map(String::as_str) {
        Some("--stack") => match args.get(2) {
            Some(p) => Ok(PathBuf::from(p)),
            None => return usage(),
        },
        Some(_) => return usage(),
        None => build_stack(&root),
    };
    let pages = stack.and_then(|s| stack_docgen::pages(&root, &s).map_err(|e| e.to_string()));
    let pages = match pages {
        Ok(p) => p,
        Err(e) => {
            eprintln!("docgen: {e}");
            return ExitCode::from(2);
        }
    };
    if mode == "--write" {
        if let Err(e) = stack_docgen::write(&root, &pages) {
            eprintln!("docgen: {e}");
            return ExitCode::from(2);
        }
        for (name, _) in &pages {
            println!("wrote {}/{name}", stack_docgen::REFERENCE_DIR);
        }
        return ExitCode::SUCCESS;
    }
    let stale = stack_docgen::stale(&root, &pages);
    if stale.is_empty() {
        println!("docgen: every reference page is up to date");
        return ExitCode::SUCCESS;
    }
    for s in &stale {
        eprintln!("stale: {s}");
    }
    eprintln!("docgen: run `{}`", stack_docgen::REGENERATE);
    ExitCode::from(1)
}
