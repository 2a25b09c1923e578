//! `superjam fig NAME`: one figure stage (or `all`): compute its tables through the cache, then
//! draw it. Without `--scale`, a stage whose table is already in `data/` is only redrawn.

use super::usage_bail;
use crate::pipeline::batch::Shard;
use crate::pipeline::scale::Scale;
use crate::pipeline::stage::{self, Context, Stage};
use anyhow::{bail, Result};
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Debug, Args)]
pub struct FigArgs {
    /// Stage: `3`, `fig5`, …, `all` (every stage that exists), or `list`.
    pub name: String,
    /// Compute at this scale (smoke: seconds; quick: minutes; paper: hours), then draw. Without
    /// it, a stage with a table in data/ is redrawn from it, and one without is computed at quick.
    #[arg(long)]
    scale: Option<Scale>,
    /// Only redraw from the tables in data/ (an error if they are missing).
    #[arg(long, conflicts_with = "scale")]
    replot: bool,
    /// Compute only shard K of N of the packings (then merge the shards' caches with
    /// `superjam cache-merge` and run once more without --shard to write the tables).
    #[arg(long)]
    shard: Option<Shard>,
    /// Project folder holding data/ and figures/.
    #[arg(long, default_value = ".")]
    root: PathBuf,
    /// Packing cache (default: <root>/data/cache).
    #[arg(long)]
    cache: Option<PathBuf>,
}

pub fn run(args: FigArgs) -> Result<ExitCode> {
    if args.name == "list" {
        for s in stage::all() {
            println!("{:6} {}", s.name, s.title);
        }
        return Ok(ExitCode::SUCCESS);
    }
    let stages: Vec<Stage> = if args.name == "all" {
        stage::all()
    } else {
        // an unknown stage name is a usage error (exit 2), like any other bad argument
        match stage::find(&args.name) {
            Ok(s) => vec![s],
            Err(e) => usage_bail!("{e}"),
        }
    };
    if args.shard.is_some() && args.replot {
        usage_bail!("--shard computes packings; it cannot be combined with --replot");
    }
    for s in &stages {
        run_stage(s, &args)?;
    }
    Ok(ExitCode::SUCCESS)
}

fn run_stage(s: &Stage, args: &FigArgs) -> Result<()> {
    let t0 = Instant::now();
    let mut ctx = Context::new(&args.root, args.scale.unwrap_or(Scale::Quick));
    if let Some(c) = &args.cache {
        ctx.cache = crate::io::Cache::new(c);
    }
    ctx.shard = args.shard;
    ctx.progress = true;
    let compute = if args.replot {
        false
    } else {
        args.scale.is_some() || args.shard.is_some() || !s.has_tables(&ctx)
    };
    if compute {
        let done = (s.compute)(&ctx)?;
        if let Some(b) = done.batch {
            eprintln!(
                "{}: {} packings at scale {}: {} cached, {} computed, {} failed, {} left to other shards ({:.1} s)",
                s.name, b.requested, ctx.scale, b.cached, b.computed, b.failed, b.skipped, b.wall_s
            );
        }
        if done.tables.is_empty() {
            eprintln!(
                "{}: shard done; merge the shards' caches (superjam cache-merge) and run again \
                 without --shard to write the table and draw the figure",
                s.name
            );
            return Ok(());
        }
        for t in &done.tables {
            eprintln!("{}: wrote {}", s.name, t.display());
        }
    } else if !s.has_tables(&ctx) {
        bail!(
            "{}: no table {} to redraw from; run without --replot to compute it",
            s.name,
            ctx.table(s.name).display()
        );
    }
    for f in (s.plot)(&ctx)? {
        eprintln!("{}: drew {}", s.name, f.display());
    }
    eprintln!("{}: done in {:.1} s", s.name, t0.elapsed().as_secs_f64());
    Ok(())
}

/// `superjam report`: writes paper/report.md from the tables in data/.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// Project folder holding data/, figures/ and paper/.
    #[arg(long, default_value = ".")]
    root: PathBuf,
}

pub fn report(args: ReportArgs) -> Result<ExitCode> {
    let ctx = Context::new(&args.root, Scale::Quick);
    let path = crate::pipeline::paper_report::write(&ctx, &args.root)?;
    eprintln!("wrote {}", path.display());
    Ok(ExitCode::SUCCESS)
}
