//! How big a run is: `smoke` (seconds: tests and CI), `quick` (minutes on a laptop or this
//! 2-core machine: smaller N, fewer seeds and shapes) and `paper` (the paper's N = 400, every
//! shape of the catalogue, 5 seeds: hours). Every table and figure records the scale that made it.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The size of a pipeline run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scale {
    Smoke,
    Quick,
    Paper,
}

impl Scale {
    pub const ALL: [Scale; 3] = [Scale::Smoke, Scale::Quick, Scale::Paper];

    /// Particles per packing.
    pub fn n(self) -> usize {
        match self {
            Scale::Smoke => 24,
            Scale::Quick => 128,
            Scale::Paper => 400,
        }
    }

    /// Independent initial conditions per shape (the paper averages over 5 to 10).
    pub fn seeds(self) -> u64 {
        match self {
            Scale::Smoke => 1,
            Scale::Quick => 2,
            Scale::Paper => 5,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Scale::Smoke => "smoke",
            Scale::Quick => "quick",
            Scale::Paper => "paper",
        }
    }
}

impl fmt::Display for Scale {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Scale {
    type Err = String;
    fn from_str(s: &str) -> Result<Scale, String> {
        Scale::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| format!("unknown scale {s:?} (expected smoke, quick or paper)"))
    }
}
