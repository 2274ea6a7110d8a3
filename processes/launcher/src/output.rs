//! Files a command writes at its end (a summary, a matrix): checked writable before the run
//! starts, so a bad path costs no run, and written atomically at the end (a temporary file beside
//! the target, then a rename), so a command killed on the way leaves either the previous file or
//! the whole new one, never an empty or half-written file.

use std::io::Write;
use std::path::{Path, PathBuf};

/// The temporary file beside `path` that [`write_atomic`] renames into place.
fn temp_beside(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// Whether `path` can be written, without creating or changing it: an existing file is opened
/// for writing (not truncated); for a new one, a temporary file is made and removed beside it.
/// The error names `flag` and the path.
pub fn check_writable(flag: &str, path: &Path) -> Result<(), String> {
    let err = |e: std::io::Error| format!("{flag} {}: cannot write: {e}", path.display());
    if path.is_dir() {
        return Err(format!(
            "{flag} {}: cannot write: a directory",
            path.display()
        ));
    }
    if path.exists() {
        return std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map(drop)
            .map_err(err);
    }
    let tmp = temp_beside(path);
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .map_err(err)?;
    let _ = std::fs::remove_file(&tmp);
    Ok(())
}

/// Writes `bytes` to `path` atomically (temporary file, fsync, rename); errors name `flag`.
pub fn write_atomic(flag: &str, path: &Path, bytes: &[u8]) -> Result<(), String> {
    let err = |e: std::io::Error| format!("{flag} {}: cannot write: {e}", path.display());
    let tmp = temp_beside(path);
    let done = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if done.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    done.map_err(err)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checking_creates_nothing_and_writing_replaces_whole() {
        let d = std::env::temp_dir().join(format!("stack-output-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join("summary.json");
        let _ = std::fs::remove_file(&p);
        check_writable("--summary-json", &p).unwrap();
        assert!(!p.exists(), "a check must not leave an empty file behind");
        write_atomic("--summary-json", &p, b"{\"a\": 1}").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"{\"a\": 1}");
        check_writable("--summary-json", &p).unwrap();
        assert_eq!(
            std::fs::read(&p).unwrap(),
            b"{\"a\": 1}",
            "the check kept the file"
        );
        write_atomic("--summary-json", &p, b"{}").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"{}");
        let left: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .flatten()
            .map(|e| e.file_name())
            .collect();
        assert_eq!(left.len(), 1, "no temporary file left: {left:?}");
        let e = check_writable("--json", &d.join("no/such/dir/x.json")).unwrap_err();
        assert!(
            e.starts_with("--json ") && e.contains("cannot write"),
            "{e}"
        );
        let e = check_writable("--json", &d).unwrap_err();
        assert!(e.contains("a directory"), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
