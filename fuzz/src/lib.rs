//! What Scoutflow's fuzz targets assert, shared by the targets in `fuzz_targets/` and by the
//! seed generator (`seed/main.rs`). Each checker takes what a decoder gave back and panics (the
//! fuzzer's signal) when a property the decoder promises does not hold. `docs/fuzzing.md` lists
//! the targets and their properties.
//!
//! No unsafe code: every decoder under test is safe Rust, and so is this harness.
#![forbid(unsafe_code)]
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

#[cfg(feature = "graph")]
pub mod graph;
#[cfg(feature = "transport")]
pub mod keys;
pub mod map;
#[cfg(feature = "mavlink")]
pub mod mavlink;
#[cfg(feature = "transport")]
pub mod seeds;
#[cfg(feature = "policy")]
pub mod sidecar;
#[cfg(feature = "transport")]
pub mod swarm;
#[cfg(feature = "transport")]
pub mod wire;

/// The environment variable naming the folder a target writes its generated seeds into.
pub const SEEDS_ENV: &str = "SCOUTFLOW_FUZZ_SEEDS";

/// Writes `seeds` into the folder `SCOUTFLOW_FUZZ_SEEDS` names, as `gen-<name>`; nothing when
/// it is unset. Failures are reported, never fatal (the target still runs).
pub fn write_seeds(seeds: impl FnOnce() -> Vec<(String, Vec<u8>)>) {
    let Some(dir) = std::env::var_os(SEEDS_ENV) else {
        return;
    };
    let dir = std::path::Path::new(&dir);
    if let Err(e) = std::fs::create_dir_all(dir) {
        eprintln!("cannot create {}: {e}", dir.display());
        return;
    }
    for (name, bytes) in seeds() {
        let path = dir.join(format!("gen-{name}"));
        if let Err(e) = std::fs::write(&path, bytes) {
            eprintln!("cannot write {}: {e}", path.display());
        }
    }
}

/// The text of a fuzz input when it is UTF-8 (file decoders take `&str`; a file that is not
/// UTF-8 is refused by `read_to_string` before any of them sees it).
pub fn text(data: &[u8]) -> Option<&str> {
    std::str::from_utf8(data).ok()
}

/// Lines of a YAML text as the YAML parser counts them (at least 1): `\r\n`, a lone `\r`, `\n`,
/// and the YAML 1.1 breaks NEL, LS and PS each end a line.
pub fn yaml_lines(text: &str) -> usize {
    let mut lines = 1;
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\r' => {
                if chars.peek() == Some(&'\n') {
                    chars.next();
                }
                lines += 1;
            }
            '\n' | '\u{85}' | '\u{2028}' | '\u{2029}' => lines += 1,
            _ => {}
        }
    }
    lines
}
