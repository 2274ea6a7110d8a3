//! Files a command writes at its end (a summary, a matrix): checked writable before the run
//! starts, so a bad path costs no run.

use std::path::Path;

/// Opens `path` for writing without truncating it; the error names `flag` and the path.
pub fn check_writable(flag: &str, path: &Path) -> Result<(), String> {
    std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(path)
        .map(drop)
        .map_err(|e| format!("{flag} {}: cannot write: {e}", path.display()))
}
