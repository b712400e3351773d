//! `--shard K/N`: the K-th of N disjoint slices of a sweep, for cluster job arrays.
//!
//! Shards are numbered **from 1 to N**, as Slurm numbers the tasks of
//! `sbatch --array=1-N`, so `--shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT` works
//! as written (with `--array=0-(N-1)`, give `$((SLURM_ARRAY_TASK_ID + 1))/N`).
//!
//! The runs of a sweep are numbered `j = point × seeds + seed_index` in the sweep's point
//! order (see the sweep's module docs), and shard K takes the runs with `j mod N = K − 1`:
//! every run belongs to exactly one shard, the slices differ in size by at most one run,
//! and neighbouring points (which cost about the same) are spread over all shards, so no
//! shard gets all the long runs. The slice is a function of the sweep's definition alone.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// One slice of a sweep: shard `index` of `count`, 1 ≤ index ≤ count.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct Shard {
    /// K, from 1.
    pub index: u32,
    /// N ≥ 1.
    pub count: u32,
}

impl Shard {
    /// Whether run `j` (see the module docs) belongs to this shard.
    pub fn owns(&self, j: usize) -> bool {
        j % self.count as usize == (self.index - 1) as usize
    }

    /// The shard of `count` that run `j` belongs to.
    pub fn of(j: usize, count: u32) -> Shard {
        Shard {
            index: (j % count as usize) as u32 + 1,
            count,
        }
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl From<Shard> for String {
    fn from(s: Shard) -> String {
        s.to_string()
    }
}

impl TryFrom<String> for Shard {
    type Error = String;

    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

impl FromStr for Shard {
    type Err = String;

    /// Parses `K/N` (1 ≤ K ≤ N).
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let (k, n) = text.split_once('/').ok_or_else(|| {
            format!("expected K/N (shard K of N, K from 1 to N, e.g. 2/8), got {text:?}")
        })?;
        let number = |what: &str, t: &str| -> Result<u32, String> {
            let t = t.trim();
            if t.is_empty() {
                return Err(format!(
                    "{what} is empty in {text:?} (is $SLURM_ARRAY_TASK_ID or \
                     $SLURM_ARRAY_TASK_COUNT unset outside a job array?)"
                ));
            }
            t.parse()
                .map_err(|_| format!("{what} must be a whole number, got {t:?} in {text:?}"))
        };
        let (index, count) = (number("K", k)?, number("N", n)?);
        if count == 0 {
            return Err(format!(
                "the shard count N must be ≥ 1, got {text:?} (N = 0)"
            ));
        }
        if index == 0 {
            return Err(format!(
                "K = 0 in {text:?}: shards are numbered from 1 to N; with \
                 `sbatch --array=0-{}` give --shard $((SLURM_ARRAY_TASK_ID + 1))/{count}",
                count - 1
            ));
        }
        if index > count {
            return Err(format!(
                "K = {index} is greater than N = {count} in {text:?}: shards are numbered from 1 to N"
            ));
        }
        Ok(Shard { index, count })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_runs_evenly() -> Result<(), String> {
        let shards: Vec<Shard> = (1..=3)
            .map(|k| format!("{k}/3").parse())
            .collect::<Result<_, _>>()?;
        for j in 0..100 {
            let owners: Vec<&Shard> = shards.iter().filter(|s| s.owns(j)).collect();
            assert_eq!(owners.len(), 1, "run {j}");
            assert_eq!(*owners[0], Shard::of(j, 3));
        }
        let sizes: Vec<usize> = shards
            .iter()
            .map(|s| (0..100).filter(|&j| s.owns(j)).count())
            .collect();
        assert_eq!(sizes, [34, 33, 33]);
        assert_eq!("1/1".parse::<Shard>()?.to_string(), "1/1");
        Ok(())
    }

    #[test]
    fn bad_shards_are_named() {
        for (text, needle) in [
            ("3", "expected K/N"),
            ("0/4", "K = 0"),
            ("5/4", "K = 5 is greater than N = 4"),
            ("4/4x", "N must be a whole number"),
            ("1/0", "N must be ≥ 1"),
            ("0/0", "N must be ≥ 1"),
            ("/4", "K is empty"),
            ("-1/4", "K must be a whole number"),
        ] {
            let e = text.parse::<Shard>().expect_err(text);
            assert!(e.contains(needle), "{text}: {e}");
        }
    }
}
