//! `launch --record`: every sample a node's outputs send, whatever the transport (in memory,
//! iceoryx2 or Zenoh), logged by the sending process to a file of its own in the run folder
//! (`RUN/record/<process>-<pid>.rec`); the launcher merges the files into one MCAP at the end
//! (`scoutflow launch --record`).
//!
//! Frames sent on Zenoh outside the graph's ports (a fleet's ticks, reports and swarm frames, a
//! vehicle's status) are logged too, under their Zenoh key (`/scoutflow/<mission>/...`), through
//! the transport's send hook.
//!
//! Each entry is the sample's off-board frame (the one strict encoding of the wire, so that
//! one decoder reads every edge), its topic `/<node>/<output>` and the wall time of the send
//! (nanoseconds since the Unix epoch: one clock for the processes of a machine). An entry is a
//! little-endian u32 length and a postcard [`Sent`]. The file is buffered and flushed at most
//! every 50 ms and when the process ends; a process killed with SIGKILL loses at most the last
//! 50 ms of its sends, and a cut last entry is left out when read.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::Context;
use serde::{Deserialize, Serialize};

/// The folder of a run's send logs.
pub fn dir(run_dir: &Path) -> PathBuf {
    run_dir.join("record")
}

/// One logged send.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Sent {
    /// `/<node>/<output>`.
    pub topic: String,
    /// Wall time of the send, nanoseconds since the Unix epoch.
    pub ns: u64,
    /// The sample's off-board frame.
    pub frame: Vec<u8>,
}

struct Log {
    out: Mutex<(BufWriter<std::fs::File>, Instant)>,
}

static LOG: OnceLock<Log> = OnceLock::new();

/// How often the log is flushed.
const FLUSH_EVERY: Duration = Duration::from_millis(50);

/// Starts this process's send log in `dir` (the file `<name>-<pid>.rec`); every output opened
/// afterwards logs its sends.
pub fn start(dir: &Path, name: &str) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let path = dir.join(format!("{name}-{}.rec", std::process::id()));
    let file =
        std::fs::File::create(&path).with_context(|| format!("creating {}", path.display()))?;
    LOG.set(Log {
        out: Mutex::new((BufWriter::new(file), Instant::now())),
    })
    .map_err(|_| anyhow::anyhow!("the send log is already started"))?;
    // What goes out on Zenoh outside the graph's ports (the fleet's ticks, reports and swarm
    // frames, statuses): logged under its key.
    scoutflow_transport::set_send_hook(|key, frame| log(&format!("/{key}"), frame.to_vec()));
    Ok(())
}

/// Whether this process logs its sends.
pub fn enabled() -> bool {
    LOG.get().is_some()
}

/// Logs one send (nothing if the log is not started). A failed write is dropped: recording
/// never stops a mission.
pub fn log(topic: &str, frame: Vec<u8>) {
    let Some(log) = LOG.get() else { return };
    let ns = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    let Ok(bytes) = postcard::to_allocvec(&Sent {
        topic: topic.to_string(),
        ns,
        frame,
    }) else {
        return;
    };
    let mut g = log.out.lock().unwrap_or_else(|p| p.into_inner());
    let (w, last) = &mut *g;
    let _ = w.write_all(&(bytes.len() as u32).to_le_bytes());
    let _ = w.write_all(&bytes);
    if last.elapsed() >= FLUSH_EVERY {
        let _ = w.flush();
        *last = Instant::now();
    }
}

/// Flushes the log (the process is ending).
pub fn flush() {
    if let Some(log) = LOG.get() {
        let _ = log.out.lock().unwrap_or_else(|p| p.into_inner()).0.flush();
    }
}

/// Every send logged in `dir`, in time order (sends of one process in their order); the
/// number of cut or unreadable entries left out.
pub fn read(dir: &Path) -> anyhow::Result<(Vec<Sent>, u64)> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "rec"))
        .collect();
    files.sort();
    let mut all = Vec::new();
    let mut bad = 0;
    for f in files {
        let bytes = std::fs::read(&f).with_context(|| format!("reading {}", f.display()))?;
        let mut at = 0usize;
        while at + 4 <= bytes.len() {
            let len = u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
                as usize;
            let Some(body) = bytes.get(at + 4..at + 4 + len) else {
                bad += 1;
                break;
            };
            match postcard::from_bytes::<Sent>(body) {
                Ok(s) => all.push(s),
                Err(_) => bad += 1,
            }
            at += 4 + len;
        }
        if at < bytes.len() && at + 4 > bytes.len() {
            bad += 1;
        }
    }
    // A stable sort keeps each process's own order among equal times.
    all.sort_by_key(|s| s.ns);
    Ok((all, bad))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cut_last_entry_is_left_out_and_the_rest_read_back_in_time_order() {
        let dir = std::env::temp_dir().join(format!("sendlog-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut bytes = Vec::new();
        for (i, ns) in [(0u8, 30u64), (1, 10), (2, 20)] {
            let b = postcard::to_allocvec(&Sent {
                topic: format!("/n/o{i}"),
                ns,
                frame: vec![i; 3],
            })
            .unwrap();
            bytes.extend((b.len() as u32).to_le_bytes());
            bytes.extend(b);
        }
        bytes.extend([9, 0, 0, 0, 1, 2]);
        std::fs::write(dir.join("a-1.rec"), &bytes).unwrap();
        let (sent, bad) = read(&dir).unwrap();
        assert_eq!(bad, 1);
        let topics: Vec<&str> = sent.iter().map(|s| s.topic.as_str()).collect();
        assert_eq!(topics, ["/n/o1", "/n/o2", "/n/o0"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
