//! The trace of a run: JSON Lines, one header, one sample per tick, events, one summary.
//! Nothing in it depends on the wall clock, so two runs with one seed write the same bytes.

use std::io::BufRead;

use serde::{Deserialize, Serialize};

/// The first line of a trace: what was run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceHeader {
    /// Trace format version.
    pub version: u32,
    /// Map name.
    pub map: String,
    /// Vehicle model name.
    pub model: String,
    /// Whether pose noise was on.
    pub noisy: bool,
    /// The seed.
    pub seed: u64,
    /// Local planner name.
    pub planner: String,
    /// Global planner name.
    pub global_planner: String,
    /// Clock tick, seconds.
    pub dt_s: f64,
    /// View radius, metres.
    pub view_radius_m: f64,
    /// Body radius, metres.
    pub body_radius_m: f64,
    /// Search threshold (area fraction).
    pub search_threshold: f64,
}

/// One tick of one vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TraceSample {
    /// Simulated time, seconds.
    pub t: f64,
    /// True pose: x, y (metres), yaw (radians).
    pub pose: [f64; 3],
    /// Pose estimate the vehicle used.
    pub est: [f64; 3],
    /// Measured body velocity: vx, vy (m/s), yaw rate (rad/s).
    pub vel: [f64; 3],
    /// Setpoint commanded: vx, vy, yaw rate.
    pub sp: [f64; 3],
    /// Room the map manager works on (target room while in transit).
    pub room: usize,
    /// 0 idle, 1 search, 2 transit.
    pub mode: u8,
}

/// One line of a trace.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum TraceRecord {
    /// The header.
    Header(TraceHeader),
    /// A tick.
    Sample(TraceSample),
    /// Something happened (`searched`, `arrived`, `action`, `collision`, `done`, ...).
    Event {
        /// Simulated time, seconds.
        t: f64,
        /// What happened.
        what: String,
        /// The room concerned, if any.
        room: Option<usize>,
        /// Why, for a `stuck` event (a room given up).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        reason: Option<String>,
    },
    /// The run's summary (without wall-clock figures).
    Summary(serde_json::Value),
}

/// Reads a trace; errors name the line.
pub fn read_trace(reader: impl BufRead) -> Result<Vec<TraceRecord>, String> {
    let mut out = Vec::new();
    for (i, line) in reader.lines().enumerate() {
        let line = line.map_err(|e| format!("line {}: {e}", i + 1))?;
        if line.trim().is_empty() {
            continue;
        }
        let rec: TraceRecord =
            serde_json::from_str(&line).map_err(|e| format!("line {}: {e}", i + 1))?;
        out.push(rec);
    }
    match out.first() {
        Some(TraceRecord::Header(_)) => Ok(out),
        _ => Err("line 1: a trace starts with a header record".to_string()),
    }
}
