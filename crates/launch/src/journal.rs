//! A node's journal of its inputs (`RUN/journal/NODE.bin`): what a restarted stateful node
//! replays to be where it was. The map manager is a deterministic function of the poses it was
//! given and the plans it was answered, the simulator of the statuses and commands each tick
//! took (and its seed), so replaying them rebuilds the belief and task, or the world and its
//! record, exactly: the restarted node's outputs, and so the whole mission, are the ones of a
//! run without the restart.
//!
//! Format: a sequence of entries, each a little-endian `u16` length, then a postcard body (an
//! [`Entry`]); a zero length (the file grows in zeroed chunks of [`CHUNK`]) or a tail cut
//! short ends it. Appended as stores into a shared mapping of the file: what a killed process
//! stored is in the page cache, the kernel writes it out, and a tick pays no system call (a
//! `write` per entry was a tenth of the on-board loop's time in a process group). The body is
//! stored before its length, so a process killed mid-entry leaves a zero length: the entry is
//! not there, and its pose had not been handled.

use std::fs::{File, OpenOptions};
use std::io::Read;
use std::path::{Path, PathBuf};

use anyhow::Context;
use memmap2::MmapMut;
use scoutflow_transport::{MapStatusSample, PoseSample, VelocitySetpoint};
use serde::{Deserialize, Serialize};

/// How much the journal's file grows at a time (about 20,000 ticks of poses).
pub const CHUNK: u64 = 1 << 20;

/// One journaled input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Entry {
    /// A pose sample, before it was handled.
    Pose(PoseSample),
    /// The global planner's answer to the node's next plan request (a room, or none).
    Plan(Option<u32>),
    /// A map status the simulator took within a tick (journaled at the tick's end).
    Status(MapStatusSample),
    /// The command the simulator stepped a tick with: the tick's end.
    Command(VelocitySetpoint),
    /// What a fleet simulator's vehicles answered one tick, in the tick's order (`None`: that
    /// vehicle lost).
    Reports(Vec<Option<scoutflow_transport::fleet::FleetReport>>),
    /// A tick a fleet vehicle flew, with the peers' swarm messages delivered before it, in
    /// delivery order (journaled before it is flown).
    Flown(
        scoutflow_transport::fleet::FleetTick,
        Vec<scoutflow_transport::fleet::SwarmItem>,
    ),
}

/// An open journal, appending.
#[derive(Debug)]
pub struct Journal {
    file: File,
    path: PathBuf,
    /// The file from `base` on, mapped.
    map: MmapMut,
    base: u64,
    /// Where the next entry goes, from `base`.
    at: usize,
}

/// The journal of a node in a run folder.
pub fn journal_path(run_dir: &Path, node: &str) -> PathBuf {
    run_dir.join("journal").join(format!("{node}.bin"))
}

impl Journal {
    /// Opens (or creates) the journal at `path`; returns it and the entries already in it.
    pub fn open(path: &Path) -> anyhow::Result<(Self, Vec<Entry>)> {
        Self::open_keeping(path, <[Entry]>::len)
    }

    /// Opens (or creates) the journal at `path`, keeping the first `keep(entries)` of the
    /// entries already in it (the rest, an unfinished unit of its node's work, goes); returns
    /// it and the entries kept.
    pub fn open_keeping(
        path: &Path,
        keep: impl FnOnce(&[Entry]) -> usize,
    ) -> anyhow::Result<(Self, Vec<Entry>)> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let mut bytes = Vec::new();
        if let Ok(mut f) = File::open(path) {
            f.read_to_end(&mut bytes)
                .with_context(|| format!("reading {}", path.display()))?;
        }
        let (mut entries, ends) = decode(&bytes);
        let kept = keep(&entries).min(entries.len());
        entries.truncate(kept);
        let whole = if kept == 0 { 0 } else { ends[kept - 1] };
        let file = OpenOptions::new()
            .create(true)
            .truncate(false)
            .read(true)
            .write(true)
            .open(path)
            .with_context(|| format!("opening {}", path.display()))?;
        // A cut tail goes, so that what is appended next follows a whole entry.
        file.set_len(whole as u64)
            .with_context(|| format!("trimming {}", path.display()))?;
        let (map, base) = Self::map_from(&file, path, whole as u64)?;
        let at = (whole as u64 - base) as usize;
        Ok((
            Self {
                file,
                path: path.to_path_buf(),
                map,
                base,
                at,
            },
            entries,
        ))
    }

    /// Grows the file by a zeroed [`CHUNK`] past `end` and maps it from the page `end` is in.
    fn map_from(file: &File, path: &Path, end: u64) -> anyhow::Result<(MmapMut, u64)> {
        let page = 4096;
        let base = end / page * page;
        file.set_len(end + CHUNK)
            .with_context(|| format!("growing {}", path.display()))?;
        // Safety: the file is this node's own (its run folder, its name); nothing else writes
        // or truncates it while it is mapped (a restarted node maps it only after the one
        // before it died).
        #[allow(unsafe_code)]
        let map = unsafe {
            memmap2::MmapOptions::new()
                .offset(base)
                .len((end + CHUNK - base) as usize)
                .map_mut(file)
        }
        .with_context(|| format!("mapping {}", path.display()))?;
        Ok((map, base))
    }

    /// Appends one entry.
    pub fn append(&mut self, e: &Entry) -> anyhow::Result<()> {
        let mut buf = [0u8; 1024];
        let long;
        let body: &[u8] = match postcard::to_slice(e, &mut buf) {
            Ok(b) => b,
            Err(_) => {
                long = postcard::to_allocvec(e).context("encoding a journal entry")?;
                &long
            }
        };
        let n = body.len();
        let len = u16::try_from(n).context("a journal entry over 64 KiB")?;
        if self.at + 2 + n > self.map.len() {
            let end = self.base + self.at as u64;
            let (map, base) = Self::map_from(&self.file, &self.path, end)?;
            (self.map, self.base, self.at) = (map, base, (end - base) as usize);
        }
        let at = self.at;
        self.map[at + 2..at + 2 + n].copy_from_slice(body);
        // The length last: until it is stored the entry reads as the journal's end.
        std::sync::atomic::fence(std::sync::atomic::Ordering::Release);
        self.map[at..at + 2].copy_from_slice(&len.to_le_bytes());
        self.at += 2 + n;
        Ok(())
    }
}

/// The whole entries of a journal's bytes, and where each ends.
fn decode(bytes: &[u8]) -> (Vec<Entry>, Vec<usize>) {
    let mut out = Vec::new();
    let mut ends = Vec::new();
    let mut at = 0;
    while let Some(len) = bytes.get(at..at + 2) {
        let n = usize::from(u16::from_le_bytes([len[0], len[1]]));
        if n == 0 {
            // The zeroed room a journal grows into.
            break;
        }
        let Some(body) = bytes.get(at + 2..at + 2 + n) else {
            break;
        };
        match postcard::from_bytes::<Entry>(body) {
            Ok(e) => out.push(e),
            Err(_) => break,
        }
        at += 2 + n;
        ends.push(at);
    }
    (out, ends)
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
        // The file holds the three entries, then zeroed room to grow into.
        let bytes = std::fs::read(&path).unwrap();
        let whole = *decode(&bytes).1.last().unwrap();
        assert!(whole > 0 && bytes[whole..].iter().all(|&b| b == 0));
        assert!(bytes.len() as u64 >= CHUNK);
        // A cut tail: half of a fourth entry (a host that lost power).
        let mut cut = bytes[..whole].to_vec();
        cut.extend_from_slice(&[9, 0, 1, 2]);
        std::fs::write(&path, &cut).unwrap();
        let (mut j, back) = Journal::open(&path).unwrap();
        assert_eq!(back, vec![pose, Entry::Plan(Some(3)), Entry::Plan(None)]);
        j.append(&Entry::Plan(Some(1))).unwrap();
        let (_, again) = Journal::open(&path).unwrap();
        assert_eq!(again.len(), 4);
        assert_eq!(again[3], Entry::Plan(Some(1)));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_journal_grows_past_its_first_chunk() {
        let dir = std::env::temp_dir().join(format!("sf-journal-grow-{}", std::process::id()));
        let path = dir.join("mm.bin");
        let _ = std::fs::remove_dir_all(&dir);
        let pose = |k: u64| {
            Entry::Pose(PoseSample::new(
                k as f64 * 0.05,
                0,
                k,
                scoutflow_msg::Pose2::new(k as f64, -(k as f64), 0.25),
                scoutflow_msg::BodyVelocity::new(0.1, 0.0, -0.2),
            ))
        };
        // More than two chunks of entries, over two openings (a restart in between).
        let n = 3 * CHUNK as usize / 40;
        {
            let (mut j, _) = Journal::open(&path).unwrap();
            for k in 0..n as u64 / 2 {
                j.append(&pose(k)).unwrap();
            }
        }
        {
            let (mut j, old) = Journal::open(&path).unwrap();
            assert_eq!(old.len(), n / 2);
            for k in n as u64 / 2..n as u64 {
                j.append(&pose(k)).unwrap();
            }
        }
        let (_, all) = Journal::open(&path).unwrap();
        assert_eq!(all.len(), n);
        assert!(all.iter().enumerate().all(|(k, e)| *e == pose(k as u64)));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_journal_opened_keeping_whole_ticks_drops_an_unfinished_one() {
        let dir = std::env::temp_dir().join(format!("sf-journal-keep-{}", std::process::id()));
        let path = dir.join("sim.bin");
        let _ = std::fs::remove_dir_all(&dir);
        let status = |k: u64| {
            Entry::Status(MapStatusSample {
                pose_seq: k,
                ..MapStatusSample::default()
            })
        };
        let command = |k: u64| {
            Entry::Command(VelocitySetpoint {
                pose_seq: k,
                ..VelocitySetpoint::default()
            })
        };
        let whole_ticks = |e: &[Entry]| {
            e.iter()
                .rposition(|e| matches!(e, Entry::Command(_)))
                .map_or(0, |i| i + 1)
        };
        {
            let (mut j, _) = Journal::open(&path).unwrap();
            for e in [status(0), command(0), status(1), command(1), status(2)] {
                j.append(&e).unwrap();
            }
        }
        // Tick 2 has its status but not its command: it goes, and what follows is tick 2 again.
        let (mut j, kept) = Journal::open_keeping(&path, whole_ticks).unwrap();
        assert_eq!(kept, vec![status(0), command(0), status(1), command(1)]);
        j.append(&status(2)).unwrap();
        j.append(&command(2)).unwrap();
        drop(j);
        let (_, all) = Journal::open_keeping(&path, whole_ticks).unwrap();
        assert_eq!(all.len(), 6);
        assert_eq!(all[4..], [status(2), command(2)]);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
