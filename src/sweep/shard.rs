//! Shards: the K-th of N disjoint slices of a sweep's trials, for running one sweep on many
//! machines (a Kubernetes Indexed Job, a Slurm job array) and merging the outputs.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::SweepError;

/// Slice `index` (1-based) of `count`: the trials whose id is `index − 1` modulo `count`. Dealing
/// trials round-robin keeps shards equally loaded whatever the grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// 1-based slice number, `1..=count`.
    pub index: u32,
    /// Number of slices.
    pub count: u32,
}

impl Shard {
    /// The whole sweep, one slice.
    pub const ALL: Shard = Shard { index: 1, count: 1 };

    /// A shard, checked.
    pub fn new(index: u32, count: u32) -> Result<Shard, SweepError> {
        if count == 0 || index == 0 || index > count {
            return Err(SweepError::BadShard { spec: format!("{index}/{count}"), problem: "K must be between 1 and N".into() });
        }
        Ok(Shard { index, count })
    }

    /// Whether a trial belongs to this slice.
    pub fn contains(&self, trial_id: u64) -> bool {
        trial_id % u64::from(self.count) == u64::from(self.index - 1)
    }

    /// How many of the ids `0..total` are in this slice.
    pub fn len_of(&self, total: u64) -> u64 {
        total.saturating_sub(u64::from(self.index - 1)).div_ceil(u64::from(self.count))
    }

    /// The `k`-th id of this slice, `index − 1 + k·count` (which may be beyond the plan).
    pub fn nth_id(&self, k: u64) -> u64 {
        u64::from(self.index - 1) + k * u64::from(self.count)
    }

    /// The shard from the environment of an array job: `JOB_COMPLETION_INDEX` (Kubernetes Indexed
    /// Job, 0-based) or `SLURM_ARRAY_TASK_ID` (less `SLURM_ARRAY_TASK_MIN`, so `--array=1-4` works
    /// too); the count from `SLURM_ARRAY_TASK_COUNT` or `CELLTWIN_SHARD_COUNT` (set it to the Job's
    /// `completions`). `var` looks a variable up (`|k| std::env::var(k).ok()`).
    pub fn from_env(var: impl Fn(&str) -> Option<String>) -> Result<Shard, SweepError> {
        let num = |name: &str| -> Result<Option<u32>, SweepError> {
            var(name).map(|v| v.trim().parse::<u32>().map_err(|_| SweepError::BadShard { spec: format!("{name}={v}"), problem: "not a non-negative integer".into() })).transpose()
        };
        let index = match (num("JOB_COMPLETION_INDEX")?, num("SLURM_ARRAY_TASK_ID")?) {
            (Some(i), _) => i,
            (None, Some(i)) => i.checked_sub(num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0)).ok_or_else(|| SweepError::BadShard { spec: format!("SLURM_ARRAY_TASK_ID={i}"), problem: "below SLURM_ARRAY_TASK_MIN".into() })?,
            (None, None) => return Err(SweepError::BadShard { spec: "environment".into(), problem: "neither JOB_COMPLETION_INDEX nor SLURM_ARRAY_TASK_ID is set".into() }),
        };
        let count = match (num("CELLTWIN_SHARD_COUNT")?, num("SLURM_ARRAY_TASK_COUNT")?) {
            (Some(n), _) | (None, Some(n)) => n,
            (None, None) => return Err(SweepError::BadShard { spec: "environment".into(), problem: "the shard count is unknown: set CELLTWIN_SHARD_COUNT (or run as a Slurm array)".into() }),
        };
        Shard::new(index + 1, count)
    }
}

impl FromStr for Shard {
    type Err = SweepError;

    /// Parse `K/N`, 1-based (`1/4` … `4/4`).
    fn from_str(s: &str) -> Result<Shard, SweepError> {
        let bad = |problem: &str| SweepError::BadShard { spec: s.to_string(), problem: problem.to_string() };
        let (k, n) = s.split_once('/').ok_or_else(|| bad("expected K/N, e.g. 2/4"))?;
        let k = k.trim().parse().map_err(|_| bad("K is not a positive integer"))?;
        let n = n.trim().parse().map_err(|_| bad("N is not a positive integer"))?;
        Shard::new(k, n).map_err(|_| bad("K must be between 1 and N"))
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}
