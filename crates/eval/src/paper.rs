//! The paper's printed figures (`data/paper/walker2019.json`), reference data to compare with.

use serde::Deserialize;

/// One row of the paper's case 1 tables.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct PaperCase1 {
    /// Policy, in Scoutflow's names (`basic-general`, ...).
    pub policy: String,
    /// `empty` or `one-obstacle`.
    pub environment: String,
    /// `clean` or `noisy`.
    pub pose: String,
    /// Trials.
    pub trials: usize,
    /// Mean time, seconds.
    pub mean_time_s: f64,
    /// Mean area, percent.
    pub mean_area_pct: f64,
    /// Collisions.
    pub collisions: usize,
}

/// One pose of the paper's case 2 table.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct PaperCase2 {
    /// `clean` or `noisy`.
    pub pose: String,
    /// Trials.
    pub trials: usize,
    /// Trials that reached.
    pub reached: usize,
    /// Times, seconds.
    pub times_s: Vec<f64>,
}

impl PaperCase2 {
    /// Mean of the times.
    pub fn mean_time_s(&self) -> f64 {
        crate::common::mean(self.times_s.iter().copied())
    }
}

/// One world x pose of the paper's case 3 figures: the time until every room was searched.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct PaperCase3 {
    /// World, in Scoutflow's map names (`case3-four-rooms`, ...).
    pub world: String,
    /// `clean` or `noisy`.
    pub pose: String,
    /// Time until every room was searched, seconds.
    pub time_s: f64,
}

/// The reference file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct PaperReference {
    /// Citation.
    pub source: String,
    /// Case 1 rows.
    pub case1: Vec<PaperCase1>,
    /// Case 2 rows.
    pub case2: Vec<PaperCase2>,
    /// Case 3 rows (empty in a reference file that has none).
    #[serde(default)]
    pub case3: Vec<PaperCase3>,
}

impl PaperReference {
    /// Reads the reference file.
    pub fn load(path: &std::path::Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// The paper's case 1 row for a policy name; the policy names may carry a model prefix
    /// (`search-basic-general` matches `basic-general`).
    pub fn case1_row(&self, policy: &str, environment: &str, pose: &str) -> Option<&PaperCase1> {
        let p = policy.strip_prefix("search-").unwrap_or(policy);
        self.case1
            .iter()
            .find(|r| r.policy == p && r.environment == environment && r.pose == pose)
    }

    /// The paper's case 2 row for a pose.
    pub fn case2_row(&self, pose: &str) -> Option<&PaperCase2> {
        self.case2.iter().find(|r| r.pose == pose)
    }

    /// The paper's case 3 row for a world and pose.
    pub fn case3_row(&self, world: &str, pose: &str) -> Option<&PaperCase3> {
        self.case3
            .iter()
            .find(|r| r.world == world && r.pose == pose)
    }
}
