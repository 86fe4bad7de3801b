//! A node's journal of its inputs (`RUN/journal/NODE.bin`): what a restarted stateful node
//! replays to be where it was. The map manager is a deterministic function of the poses it was
//! given and the plans it was answered, so replaying them rebuilds its belief and task exactly:
//! the restarted node's outputs, and so the whole mission, are the ones of a run without the
//! restart.
//!
//! Format: a sequence of entries, each a little-endian `u16` length, then a postcard body (an
//! [`Entry`]). Appended with one `write` per entry, which a killed process cannot half-lose from
//! the page cache; a tail cut short (a host that lost power) is dropped on reading.

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use anyhow::Context;
use scoutflow_transport::PoseSample;
use serde::{Deserialize, Serialize};

/// One journaled input.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Entry {
    /// A pose sample, before it was handled.
    Pose(PoseSample),
    /// The global planner's answer to the node's next plan request (a room, or none).
    Plan(Option<u32>),
}

/// An open journal, appending.
#[derive(Debug)]
pub struct Journal {
    file: File,
    path: PathBuf,
}

/// The journal of a node in a run folder.
pub fn journal_path(run_dir: &Path, node: &str) -> PathBuf {
    run_dir.join("journal").join(format!("{node}.bin"))
}

impl Journal {
    /// Opens (or creates) the journal at `path`; returns it and the entries already in it.
    pub fn open(path: &Path) -> anyhow::Result<(Self, Vec<Entry>)> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let mut bytes = Vec::new();
        if let Ok(mut f) = File::open(path) {
            f.read_to_end(&mut bytes)
                .with_context(|| format!("reading {}", path.display()))?;
        }
        let (entries, whole) = decode(&bytes);
        let file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .with_context(|| format!("opening {}", path.display()))?;
        // A cut tail goes, so that what is appended next follows a whole entry.
        file.set_len(whole as u64)
            .with_context(|| format!("trimming {}", path.display()))?;
        Ok((
            Self {
                file,
                path: path.to_path_buf(),
            },
            entries,
        ))
    }

    /// Appends one entry.
    pub fn append(&mut self, e: &Entry) -> anyhow::Result<()> {
        let body = postcard::to_allocvec(e).context("encoding a journal entry")?;
        let len = u16::try_from(body.len()).context("a journal entry over 64 KiB")?;
        let mut frame = Vec::with_capacity(2 + body.len());
        frame.extend_from_slice(&len.to_le_bytes());
        frame.extend_from_slice(&body);
        self.file
            .write_all(&frame)
            .with_context(|| format!("writing {}", self.path.display()))
    }
}

/// The whole entries of a journal's bytes, and how many bytes they take.
fn decode(bytes: &[u8]) -> (Vec<Entry>, usize) {
    let mut out = Vec::new();
    let mut at = 0;
    while let Some(len) = bytes.get(at..at + 2) {
        let n = usize::from(u16::from_le_bytes([len[0], len[1]]));
        let Some(body) = bytes.get(at + 2..at + 2 + n) else {
            break;
        };
        match postcard::from_bytes::<Entry>(body) {
            Ok(e) => out.push(e),
            Err(_) => break,
        }
        at += 2 + n;
    }
    (out, at)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_journal_reads_back_what_was_appended_and_drops_a_cut_tail() {
        let dir = std::env::temp_dir().join(format!("sf-journal-{}", std::process::id()));
        let path = dir.join("journal").join("mm.bin");
        let _ = std::fs::remove_dir_all(&dir);
        let pose = Entry::Pose(PoseSample::new(
            0.35,
            0,
            7,
            scoutflow_msg::Pose2::new(1.0, 2.0, 0.5),
            scoutflow_msg::BodyVelocity::new(0.1, 0.0, -0.2),
        ));
        {
            let (mut j, old) = Journal::open(&path).unwrap();
            assert!(old.is_empty());
            j.append(&pose).unwrap();
            j.append(&Entry::Plan(Some(3))).unwrap();
            j.append(&Entry::Plan(None)).unwrap();
        }
        // A cut tail: half of a fourth entry.
        let mut bytes = std::fs::read(&path).unwrap();
        let whole = bytes.len();
        bytes.extend_from_slice(&[9, 0, 1, 2]);
        std::fs::write(&path, &bytes).unwrap();
        let (mut j, back) = Journal::open(&path).unwrap();
        assert_eq!(back, vec![pose, Entry::Plan(Some(3)), Entry::Plan(None)]);
        assert_eq!(std::fs::metadata(&path).unwrap().len() as usize, whole);
        j.append(&Entry::Plan(Some(1))).unwrap();
        let (_, again) = Journal::open(&path).unwrap();
        assert_eq!(again.len(), 4);
        assert_eq!(again[3], Entry::Plan(Some(1)));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
