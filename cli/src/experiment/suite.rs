//! The suites that redo the seed paper's experiments, each a list of cases
//! (a plane, a target distribution, a coordination), every case run on the
//! same seeds.

use serde::{Deserialize, Serialize};

/// One setting of an experiment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Case {
    /// Its name in tables and records: `bench19`, `hex:500`, `two-phase`...
    pub name: String,
    /// `bench19`, `hex:N` or a layout file.
    pub layout: String,
    /// `uniform` or `normal`.
    pub targets: String,
    /// `direct` or `two-phase`.
    pub coordination: String,
}

/// The suites, by name.
pub const SUITES: [&str; 4] = ["bench19", "populations", "coordination", "distributions"];

/// The paper's population sizes (Table 2).
pub const POPULATIONS: [usize; 4] = [500, 1000, 3000, 5000];

/// The cases of `suite`. `layout` replaces the bench in the bench suites;
/// `sizes` the populations of `populations`.
pub fn cases(suite: &str, layout: Option<&str>, sizes: &[usize]) -> Result<Vec<Case>, String> {
    let case = |name: &str, layout: &str, targets: &str, coordination: &str| Case {
        name: name.into(),
        layout: layout.into(),
        targets: targets.into(),
        coordination: coordination.into(),
    };
    let bench = layout.unwrap_or("bench19");
    match suite {
        "bench19" => Ok(vec![case(bench, bench, "uniform", "direct")]),
        "coordination" => Ok(vec![
            case("direct", bench, "uniform", "direct"),
            case("two-phase", bench, "uniform", "two-phase"),
        ]),
        "distributions" => Ok(vec![
            case("uniform", bench, "uniform", "direct"),
            case("normal", bench, "normal", "direct"),
        ]),
        "populations" => {
            if layout.is_some() {
                return Err("populations runs hex planes; give --sizes, not --layout".into());
            }
            let sizes = if sizes.is_empty() {
                &POPULATIONS[..]
            } else {
                sizes
            };
            Ok(sizes
                .iter()
                .map(|n| {
                    let hex = format!("hex:{n}");
                    case(&hex, &hex, "uniform", "direct")
                })
                .collect())
        }
        other => Err(format!(
            "unknown suite {other:?}; expected one of {}",
            SUITES.join(", ")
        )),
    }
}

/// One slice of a suite: `K/N` takes every N-th scenario from the K-th.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// 1-based.
    pub index: u64,
    /// How many slices.
    pub count: u64,
}

impl Shard {
    /// Reads `K/N` with 1 <= K <= N.
    pub fn parse(text: &str) -> Result<Self, String> {
        let bad = || format!("--shard {text:?}: expected K/N with 1 <= K <= N, e.g. 2/8");
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let (index, count): (u64, u64) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }

    /// Whether job number `job` (over every case and seed, in order) is in
    /// this slice. Round robin, so every slice gets every case.
    pub fn takes(&self, job: u64) -> bool {
        job % self.count == self.index - 1
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_jobs() {
        let shards: Vec<Shard> = (1..=3)
            .map(|k| Shard::parse(&format!("{k}/3")).unwrap())
            .collect();
        for job in 0..100 {
            assert_eq!(shards.iter().filter(|s| s.takes(job)).count(), 1);
        }
        for bad in ["0/3", "4/3", "3", "a/b", "1/0", ""] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn suites_have_their_cases() {
        assert_eq!(cases("populations", None, &[]).unwrap().len(), 4);
        assert_eq!(
            cases("coordination", None, &[]).unwrap()[1].coordination,
            "two-phase"
        );
        assert!(cases("populations", Some("plane.csv"), &[]).is_err());
        assert!(
            cases("tables", None, &[])
                .unwrap_err()
                .contains("bench19, populations")
        );
    }
}
