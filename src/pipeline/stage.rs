//! Figure stages: each figure of the paper is a named stage with a fixed seed, a compute step
//! (packings from the shared engine through the cache, one or more CSV tables in `data/`) and a
//! plot step that reads only those tables and draws `figures/<name>.png` and `.svg`. A plot step
//! never recomputes; a compute step never draws.

use super::batch::{BatchReport, Shard};
use super::figures;
use super::scale::Scale;
use crate::io::Cache;
use anyhow::{bail, Result};
use std::path::{Path, PathBuf};

/// Where a stage reads and writes, and how big the run is.
#[derive(Clone, Debug)]
pub struct Context {
    pub scale: Scale,
    /// Tables (`<data>/<stage>.csv`).
    pub data_dir: PathBuf,
    /// Figures (`<figures>/<stage>.png`, `.svg`).
    pub figures_dir: PathBuf,
    pub cache: Cache,
    /// Compute only this shard's packings (no tables are written unless every packing is
    /// cached).
    pub shard: Option<Shard>,
    /// Draw progress bars on stderr.
    pub progress: bool,
}

impl Context {
    /// The project's layout under `root`: `data/`, `figures/`, `data/cache/`.
    pub fn new(root: &Path, scale: Scale) -> Context {
        Context {
            scale,
            data_dir: root.join("data"),
            figures_dir: root.join("figures"),
            cache: Cache::new(root.join("data").join("cache")),
            shard: None,
            progress: false,
        }
    }

    /// The folder of the ledgers, `<data>/ledger/` ([`super::ledger`]).
    pub fn ledger_dir(&self) -> PathBuf {
        self.data_dir.join("ledger")
    }

    /// Path of the table `<stem>.csv`.
    pub fn table(&self, stem: &str) -> PathBuf {
        self.data_dir.join(format!("{stem}.csv"))
    }

    /// The rows of the table `<stem>.csv` (an error naming the file if it is missing or a row
    /// is malformed).
    pub fn read<T: serde::de::DeserializeOwned>(&self, stem: &str) -> Result<Vec<T>> {
        crate::io::files::read_csv(&self.table(stem))
    }

    /// Draws `fig` to `<figures>/<stem>.png` and `.svg` (a stage's plot step); returns both paths.
    pub fn draw(&self, stem: &str, fig: &impl crate::plot::Figure) -> Result<Vec<PathBuf>> {
        let (png, svg) = crate::plot::save(fig, &self.figures_dir, stem)?;
        Ok(vec![png, svg])
    }
}

/// What a compute step did.
#[derive(Clone, Debug, Default)]
pub struct Computed {
    /// Tables written (none when a shard left packings to others).
    pub tables: Vec<PathBuf>,
    /// The packing batch, for stages that need packings.
    pub batch: Option<BatchReport>,
}

/// One figure of the paper.
pub struct Stage {
    /// `fig3`, `fig5`, …
    pub name: &'static str,
    /// What the figure shows (for listings and the report).
    pub title: &'static str,
    /// Seed of the stage's first initial condition.
    pub seed: u64,
    pub compute: fn(&Context) -> Result<Computed>,
    pub plot: fn(&Context) -> Result<Vec<PathBuf>>,
}

impl Stage {
    /// Whether the tables the plot step reads exist.
    pub fn has_tables(&self, ctx: &Context) -> bool {
        ctx.table(self.name).exists()
    }
}

/// Every stage that exists, in figure order.
pub fn all() -> Vec<Stage> {
    vec![
        figures::fig02::stage(),
        figures::fig03::stage(),
        figures::fig04::stage(),
        figures::fig05::stage(),
        figures::fig06::stage(),
        figures::fig07::stage(),
        figures::fig08::stage(),
        figures::fig09::stage(),
        figures::fig10::stage(),
        figures::fig11::stage(),
        figures::fig12::stage(),
        figures::fig13::stage(),
        figures::fig14::stage(),
    ]
}

/// The stage named `fig5`, `5` or `fig05`.
pub fn find(name: &str) -> Result<Stage> {
    let digits = name.trim_start_matches("fig").trim_start_matches('0');
    let want = format!("fig{digits}");
    let names: Vec<&str> = all().iter().map(|s| s.name).collect();
    match all().into_iter().find(|s| s.name == want) {
        Some(s) => Ok(s),
        None => bail!(
            "no stage {name:?}; the stages that exist are {} (and `all`)",
            names.join(", ")
        ),
    }
}
