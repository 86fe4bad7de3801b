//! Python with the pinned pymavlink for the tests that fly the autopilot stand-in
//! (`crates/mavlink/autopilot/standin.py`): this crate's `pymavlink_standin.rs` and the root
//! package's `tests/mavlink_graph.rs` include this file (`#[path]`).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

const PYMAVLINK: &str = "2.4.50";

/// A Python with the pinned pymavlink, installed from the stand-in's `requirements.txt` in
/// `autopilot_dir` when missing; or why there is none.
pub fn python_with_pymavlink(autopilot_dir: &Path) -> Result<PathBuf, String> {
    let python = match std::env::var_os("SCOUTFLOW_PYTHON") {
        Some(p) => PathBuf::from(p),
        None => {
            let home = std::env::var_os("HOME").ok_or("HOME is not set")?;
            let venv = Path::new(&home).join(".cache/scoutflow-venv");
            let python = venv.join("bin/python");
            if !python.exists() {
                let ok = Command::new("python3")
                    .args(["-m", "venv"])
                    .arg(&venv)
                    .status()
                    .map_err(|e| format!("python3 -m venv: {e}"))?
                    .success();
                if !ok || !python.exists() {
                    return Err(format!("python3 -m venv {} failed", venv.display()));
                }
            }
            python
        }
    };
    let has_it = || {
        Command::new(&python)
            .args([
                "-c",
                &format!(
                    "import importlib.metadata as m, pymavlink; \
                     raise SystemExit(m.version('pymavlink') != '{PYMAVLINK}')"
                ),
            ])
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    };
    if has_it() {
        return Ok(python);
    }
    let out = Command::new(&python)
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
            "-r",
        ])
        .arg(autopilot_dir.join("requirements.txt"))
        .output()
        .map_err(|e| format!("{} -m pip: {e}", python.display()))?;
    if !out.status.success() || !has_it() {
        return Err(format!(
            "pip install pymavlink=={PYMAVLINK} into {} failed: {}",
            python.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        ));
    }
    Ok(python)
}
