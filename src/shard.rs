//! Splitting a frame list between the tasks of a render farm's job array.
//!
//! Shard `index` of `count` is the `index`-th of `count` contiguous, nearly equal chunks of the sorted
//! frame list: frames `[⌊index·len/count⌋, ⌊(index+1)·len/count⌋)`. The chunks cover the list once,
//! differ in length by at most one frame, and keep neighbouring frames together (a task's BVH cache
//! then refits from the frame before). Every process computes the same split from the same list, so a
//! task needs nothing but its index.
//!
//! Array schedulers pass the index in an environment variable; [`Shard::parse`] with `auto/N` reads
//! the first of [`INDEX_VARIABLES`] that is set.

use std::fmt;

/// The environment variables of the array schedulers raylit knows, in the order they are read, with
/// what to subtract to make the index count from 0: Slurm job arrays, Kubernetes Indexed Jobs, AWS
/// Batch array jobs (all from 0), Grid Engine (`qsub -t 1-N`, from 1) and PBS Pro (`qsub -J 0-N`, as
/// given).
pub const INDEX_VARIABLES: [(&str, u32); 5] = [
    ("SLURM_ARRAY_TASK_ID", 0),
    ("JOB_COMPLETION_INDEX", 0),
    ("AWS_BATCH_JOB_ARRAY_INDEX", 0),
    ("SGE_TASK_ID", 1),
    ("PBS_ARRAY_INDEX", 0),
];

/// One task's part of a frame list.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// From 0.
    pub index: u32,
    pub count: u32,
}

/// A `--shard` value that cannot be used.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum ShardError {
    #[error("--shard '{0}': expected I/N (I from 0 to N-1) or auto/N")]
    Syntax(String),
    #[error("--shard '{spec}': index {index} is not below the shard count {count}")]
    OutOfRange { spec: String, index: u32, count: u32 },
    #[error("--shard '{0}': no array index in the environment (none of SLURM_ARRAY_TASK_ID, JOB_COMPLETION_INDEX, AWS_BATCH_JOB_ARRAY_INDEX, SGE_TASK_ID, PBS_ARRAY_INDEX is set)")]
    NoIndex(String),
    #[error("--shard '{spec}': {variable}={value} is not an array index")]
    BadIndex { spec: String, variable: &'static str, value: String },
}

impl Shard {
    /// Parses `I/N` or `auto/N`, the latter reading the index from `env` (the process environment in
    /// the CLI; see [`INDEX_VARIABLES`]).
    ///
    /// ```
    /// use raylit::shard::Shard;
    /// let none = |_: &str| None;
    /// assert_eq!(Shard::parse("1/4", none).unwrap(), Shard { index: 1, count: 4 });
    /// let slurm = |v: &str| (v == "SLURM_ARRAY_TASK_ID").then(|| "3".to_string());
    /// assert_eq!(Shard::parse("auto/4", slurm).unwrap(), Shard { index: 3, count: 4 });
    /// assert!(Shard::parse("4/4", none).is_err());
    /// ```
    pub fn parse(spec: &str, env: impl Fn(&str) -> Option<String>) -> Result<Self, ShardError> {
        let syntax = || ShardError::Syntax(spec.to_string());
        let (i, n) = spec.split_once('/').ok_or_else(syntax)?;
        let count: u32 = n.trim().parse().map_err(|_| syntax())?;
        if count == 0 {
            return Err(syntax());
        }
        let index = if i.trim() == "auto" {
            let (variable, value, offset) = INDEX_VARIABLES
                .iter()
                .find_map(|&(v, offset)| env(v).filter(|s| !s.trim().is_empty()).map(|s| (v, s, offset)))
                .ok_or_else(|| ShardError::NoIndex(spec.to_string()))?;
            let bad = || ShardError::BadIndex { spec: spec.to_string(), variable, value: value.clone() };
            let raw: u32 = value.trim().parse().map_err(|_| bad())?;
            raw.checked_sub(offset).ok_or_else(bad)?
        } else {
            i.trim().parse().map_err(|_| syntax())?
        };
        if index >= count {
            return Err(ShardError::OutOfRange { spec: spec.to_string(), index, count });
        }
        Ok(Self { index, count })
    }

    /// This shard's chunk of `frames` (see the module doc); empty when there are fewer frames than
    /// shards and this one gets none.
    pub fn frames<'a>(&self, frames: &'a [u32]) -> &'a [u32] {
        let bound = |i: u32| (i as u64 * frames.len() as u64 / self.count as u64) as usize;
        &frames[bound(self.index)..bound(self.index + 1)]
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_cover_the_list_once_in_nearly_equal_contiguous_chunks() {
        for len in [0usize, 1, 2, 5, 47, 48, 100] {
            let frames: Vec<u32> = (0..len as u32).map(|f| f * 3 + 1).collect();
            for count in [1u32, 2, 3, 4, 7, 48, 200] {
                let chunks: Vec<&[u32]> = (0..count).map(|index| Shard { index, count }.frames(&frames)).collect();
                assert_eq!(chunks.concat(), frames, "len {len}, {count} shards");
                let (lo, hi) = (chunks.iter().map(|c| c.len()).min().unwrap(), chunks.iter().map(|c| c.len()).max().unwrap());
                assert!(hi - lo <= 1, "len {len}, {count} shards: {lo}..{hi}");
            }
        }
    }

    #[test]
    fn auto_reads_the_first_scheduler_variable_set() {
        let env = |pairs: &'static [(&'static str, &'static str)]| move |v: &str| pairs.iter().find(|p| p.0 == v).map(|p| p.1.to_string());
        assert_eq!(Shard::parse("auto/3", env(&[("JOB_COMPLETION_INDEX", "2")])).unwrap().index, 2);
        assert_eq!(Shard::parse("auto/3", env(&[("SGE_TASK_ID", "1")])).unwrap().index, 0, "Grid Engine counts from 1");
        assert_eq!(
            Shard::parse("auto/3", env(&[("PBS_ARRAY_INDEX", "0"), ("SLURM_ARRAY_TASK_ID", "1")])).unwrap().index,
            1,
            "Slurm's variable is read first"
        );
        assert_eq!(Shard::parse("auto/3", env(&[])), Err(ShardError::NoIndex("auto/3".into())));
        assert!(matches!(Shard::parse("auto/3", env(&[("SGE_TASK_ID", "0")])), Err(ShardError::BadIndex { .. })));
        assert!(matches!(Shard::parse("auto/3", env(&[("SLURM_ARRAY_TASK_ID", "x")])), Err(ShardError::BadIndex { .. })));
        assert!(matches!(Shard::parse("auto/3", env(&[("SLURM_ARRAY_TASK_ID", "3")])), Err(ShardError::OutOfRange { .. })));
        for bad in ["3", "1/0", "a/2", "1/b", "-1/2"] {
            assert!(matches!(Shard::parse(bad, env(&[])), Err(ShardError::Syntax(_))), "{bad}");
        }
    }
}
