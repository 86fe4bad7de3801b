//! The seed blocks of SPEC.md ("Seeds and held-out sets").
//!
//! Seeds below 1,000,000 are the **tuning block**: training, data collection, DAgger rounds,
//! gain sweeps and every choice between candidates use only these. Seeds 1,000,000 to
//! 1,999,999 are the **evaluation block**: `scoutflow eval` uses them by default, for trial
//! start poses and generated maps alike, and no tuning tool accepts them. Seeds from
//! 2,000,000 up belong to neither block; tuning tools refuse them too, so that a seed
//! arithmetic slip cannot walk into the evaluation block unseen.

use std::ops::Range;

/// The tuning block: seeds below 1,000,000.
pub const TUNING_SEEDS: Range<u64> = 0..1_000_000;

/// The evaluation block: seeds 1,000,000 to 1,999,999.
pub const EVALUATION_SEEDS: Range<u64> = 1_000_000..2_000_000;

/// The first seed `scoutflow eval` uses by default (trial i uses `EVAL_SEED + i`).
pub const EVAL_SEED: u64 = EVALUATION_SEEDS.start;

/// A tuning tool was given a seed outside the tuning block.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "{tool}: seeds {first}..={last} reach outside the tuning block (seeds below 1,000,000; \
     SPEC.md \"Seeds and held-out sets\"): seeds 1,000,000 to 1,999,999 are held out for \
     `scoutflow eval`, and no tuning tool takes them"
)]
pub struct HeldOutSeed {
    /// The tool that refused.
    pub tool: String,
    /// First seed asked for.
    pub first: u64,
    /// Last seed asked for.
    pub last: u64,
}

/// Refuses, naming `tool`, a run of `count` seeds from `first` (`first`, `first + 1`, ...) that
/// does not lie wholly in the tuning block.
pub fn tuning_seeds(tool: &str, first: u64, count: u64) -> Result<(), HeldOutSeed> {
    let last = first.saturating_add(count.saturating_sub(1));
    if last < TUNING_SEEDS.end && first.checked_add(count.saturating_sub(1)).is_some() {
        Ok(())
    } else {
        Err(HeldOutSeed {
            tool: tool.to_string(),
            first,
            last,
        })
    }
}

/// Whether `seed` lies in the evaluation block.
pub fn is_evaluation_seed(seed: u64) -> bool {
    EVALUATION_SEEDS.contains(&seed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tuning_tools_refuse_the_evaluation_block_by_name() {
        assert!(tuning_seeds("dart_collect", 0, 600).is_ok());
        assert!(tuning_seeds("dart_collect", 999_000, 1000).is_ok());
        let e = tuning_seeds("dart_collect", 999_500, 600).unwrap_err();
        assert_eq!((e.first, e.last), (999_500, 1_000_099));
        let msg = e.to_string();
        assert!(
            msg.contains("dart_collect") && msg.contains("held out"),
            "{msg}"
        );
        assert!(tuning_seeds("x", 1_000_000, 1).is_err());
        assert!(tuning_seeds("x", 2_500_000, 1).is_err());
        assert!(tuning_seeds("x", u64::MAX, 2).is_err());
        assert!(is_evaluation_seed(EVAL_SEED) && !is_evaluation_seed(999_999));
    }
}
