//! `superjam cache-merge SRC… --into DST`: merges the packing caches of shards run apart (each
//! entry checked before it is copied). Two entries of one key that differ only in their wall
//! time are the same packing computed twice, not a conflict.

use super::usage_bail;
use crate::io::Cache;
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Debug, Args)]
pub struct CacheMergeArgs {
    /// Caches to merge from.
    #[arg(required = true)]
    sources: Vec<PathBuf>,
    /// The cache to merge into (created if missing).
    #[arg(long)]
    into: PathBuf,
}

pub fn run(args: CacheMergeArgs) -> Result<ExitCode> {
    let dest = Cache::new(&args.into);
    let mut bad = 0;
    for src in &args.sources {
        if !src.is_dir() {
            usage_bail!("{} is not a cache folder", src.display());
        }
        let s = dest.merge_from(&Cache::new(src))?;
        println!(
            "{}: {} copied, {} already present ({} of them with another wall time), {} chain \
             indexes merged, {} conflicting (kept), {} corrupt (skipped)",
            src.display(),
            s.copied,
            s.present + s.present_timing_differs,
            s.present_timing_differs,
            s.indexes_merged,
            s.conflicts,
            s.corrupt
        );
        bad += s.conflicts + s.corrupt;
    }
    Ok(if bad > 0 {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}
