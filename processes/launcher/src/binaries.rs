//! Finding a process's executable: a bare name is looked up beside `stack` (as cargo finds its
//! external subcommands), then on PATH; a name with a slash is a path.

use stack_config::{ConfigError, ProcessSpec};
use std::path::{Path, PathBuf};

fn is_executable(p: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    p.metadata()
        .map(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
        .unwrap_or(false)
}

/// The executable of process `name`, or an error naming the file and key.
pub fn resolve(file: &str, name: &str, spec: &ProcessSpec) -> Result<PathBuf, String> {
    let key = format!("processes.{name}.binary");
    let b = &spec.binary;
    let mut tried = Vec::new();
    if b.contains('/') {
        let p = PathBuf::from(b);
        if is_executable(&p) {
            return Ok(p);
        }
        tried.push(p.display().to_string());
    } else {
        if let Some(dir) = std::env::current_exe()
            .ok()
            .and_then(|e| e.parent().map(Path::to_path_buf))
        {
            let p = dir.join(b);
            if is_executable(&p) {
                return Ok(p);
            }
            tried.push(dir.display().to_string());
        }
        if let Some(path) = std::env::var_os("PATH") {
            for dir in std::env::split_paths(&path) {
                let p = dir.join(b);
                if is_executable(&p) {
                    return Ok(p);
                }
            }
            tried.push("PATH".into());
        }
    }
    Err(ConfigError::invalid(
        file,
        key,
        format!("an executable (looked in {})", tried.join(", ")),
        format!("{b:?}"),
    )
    .to_string())
}
