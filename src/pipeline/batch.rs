//! The packings a stage needs: Protocol 1 requests answered from the content-addressed cache, the
//! missing ones computed in parallel (both cores; each packing is bit-identical whatever the
//! thread count) and stored as each finishes, so an interrupted run resumes and loses no finished
//! packing.
//!
//! A run can be split into shards (`--shard K/N`): shard K computes the requests whose cache key
//! falls in residue class K − 1 modulo N, so the split does not depend on which stage asks, and
//! the shards' caches merge into one ([`crate::io::Cache::merge_from`]).

use super::packing_cache::{cache_key, lookup, pack_and_store, Cached, CachedError};
use crate::io::{Cache, CacheKey, Packing};
use crate::protocol::run::PackRequest;
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use std::str::FromStr;
use std::time::Instant;

/// One part of a run split N ways: `index` in 0..count.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: u64,
    pub count: u64,
}

impl Shard {
    /// Whether this shard computes the packing with this key.
    pub fn owns(&self, key: &CacheKey) -> bool {
        let hex = key.hex();
        let h = u64::from_str_radix(&hex[..15], 16).expect("hex digits");
        h % self.count == self.index
    }
}

impl FromStr for Shard {
    type Err = String;
    /// Parses `K/N` with 1 ≤ K ≤ N.
    fn from_str(s: &str) -> Result<Shard, String> {
        let bad = || format!("--shard must be K/N with 1 ≤ K ≤ N, got {s:?}");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let k: u64 = k.trim().parse().map_err(|_| bad())?;
        let n: u64 = n.trim().parse().map_err(|_| bad())?;
        if n == 0 || k == 0 || k > n {
            return Err(bad());
        }
        Ok(Shard {
            index: k - 1,
            count: n,
        })
    }
}

/// What a batch did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BatchReport {
    pub requested: usize,
    /// Answered from the cache (packings and recorded failures).
    pub cached: usize,
    /// Computed now.
    pub computed: usize,
    /// Failed, now or in an earlier run (the protocol reported an error; recorded in the cache,
    /// see [`super::packing_cache::pack_and_store`]).
    pub failed: usize,
    /// Left to other shards.
    pub skipped: usize,
    pub wall_s: f64,
}

/// The answer to one request.
#[derive(Debug)]
pub enum Slot {
    Done(Box<Packing>),
    /// The protocol's error, in full: such a packing does not exist, it is not a number.
    Failed(String),
    /// Another shard owns it.
    Elsewhere,
}

/// Answers `requests` in order. Packings that fail (now, or recorded by an earlier run) are
/// logged and returned as [`Slot::Failed`] after the others have finished and been cached (a
/// stage then tabulates the rest and lists the failures); an error of the batch itself (cache
/// key, cache read or write) is an `Err`, after the others have finished. `show_progress` draws
/// a progress bar (count, rate, ETA) on stderr.
pub fn run(
    label: &str,
    requests: &[PackRequest],
    cache: &Cache,
    shard: Option<Shard>,
    show_progress: bool,
) -> Result<(Vec<Slot>, BatchReport)> {
    run_each(label, requests, cache, shard, show_progress, &|_, _| Ok(()))
}

/// As [`run`], calling `on_done(k, packing)` as soon as request k's packing is computed (from
/// the worker that made it; for the ledger). Its error is the batch's, after the others finish.
pub fn run_each(
    label: &str,
    requests: &[PackRequest],
    cache: &Cache,
    shard: Option<Shard>,
    show_progress: bool,
    on_done: &(dyn Fn(usize, &Packing) -> Result<()> + Sync),
) -> Result<(Vec<Slot>, BatchReport)> {
    let t0 = Instant::now();
    let mut report = BatchReport {
        requested: requests.len(),
        ..BatchReport::default()
    };
    let mut out: Vec<Slot> = Vec::with_capacity(requests.len());
    let mut todo = Vec::new();
    let mut failures = Vec::new();
    let describe = |k: usize, e: &str| {
        let r = &requests[k];
        format!(
            "p = {} axes {:?} seed {}: {e}",
            r.shape.p, r.shape.axes, r.seed
        )
    };
    for (k, req) in requests.iter().enumerate() {
        out.push(match lookup(cache, req).context("cache lookup")? {
            Cached::Packing(p) => {
                report.cached += 1;
                Slot::Done(p)
            }
            Cached::Failure(e) => {
                report.cached += 1;
                report.failed += 1;
                failures.push(describe(k, &format!("{e} (recorded)")));
                Slot::Failed(e)
            }
            Cached::Miss => {
                let elsewhere = match shard {
                    Some(s) => !s.owns(&cache_key(req).context("cache key")?),
                    None => false,
                };
                if elsewhere {
                    report.skipped += 1;
                } else {
                    todo.push(k);
                }
                Slot::Elsewhere
            }
        });
    }
    let bar = if show_progress && !todo.is_empty() {
        ProgressBar::with_draw_target(Some(todo.len() as u64), ProgressDrawTarget::stderr())
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix} [{bar:30}] {pos}/{len} packings, {per_sec}, ETA {eta} {msg}",
        )
        .expect("static template")
        .progress_chars("=> "),
    );
    bar.set_prefix(label.to_string());
    let results: Vec<(usize, Result<Packing, CachedError>, Result<()>)> = todo
        .par_iter()
        .map(|&k| {
            let r = pack_and_store(cache, &requests[k], |_| {});
            let recorded = match &r {
                Ok(p) => on_done(k, p),
                Err(_) => Ok(()),
            };
            if let Ok(p) = &r {
                if let (true, Some(s)) = (show_progress, &p.summary) {
                    log(
                        &bar,
                        format!(
                            "{label}: p = {} axes {:?} seed {}: φ_J {:.4}, z {:.3}, {} s",
                            requests[k].shape.p,
                            requests[k].shape.axes,
                            requests[k].seed,
                            s.phi,
                            s.z,
                            s.wall_s.round()
                        ),
                    );
                }
            }
            bar.inc(1);
            (k, r, recorded)
        })
        .collect();
    bar.finish_and_clear();
    // the cache failing is the batch's error, not a packing that cannot be made
    let mut cache_error = None;
    let mut record_error = None;
    for (k, r, recorded) in results {
        if let Err(e) = recorded {
            record_error.get_or_insert(e);
        }
        out[k] = match r {
            Ok(p) => {
                report.computed += 1;
                Slot::Done(Box::new(p))
            }
            Err(CachedError::Cache(e)) => {
                cache_error.get_or_insert(e);
                Slot::Elsewhere
            }
            Err(e) => {
                report.failed += 1;
                failures.push(describe(k, &e.to_string()));
                Slot::Failed(e.to_string())
            }
        };
    }
    report.wall_s = t0.elapsed().as_secs_f64();
    if !failures.is_empty() {
        eprintln!(
            "warning: {label}: {} of {} packings failed (recorded in the cache with the others; \
             the table leaves them out and lists them in {label}_failures.csv):\n  {}",
            failures.len(),
            requests.len(),
            failures.join("\n  ")
        );
    }
    if let Some(e) = cache_error {
        return Err(e).context(format!("{label}: storing a packing in the cache"));
    }
    if let Some(e) = record_error {
        return Err(e.context(format!("{label}: recording a finished packing")));
    }
    Ok((out, report))
}

/// A log line above the progress bar, or on stderr when the bar is not drawn (not a terminal).
fn log(bar: &ProgressBar, line: String) {
    if bar.is_hidden() {
        eprintln!("{line}");
    } else {
        bar.println(line);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_parsing() {
        assert_eq!("2/3".parse::<Shard>(), Ok(Shard { index: 1, count: 3 }));
        for bad in ["0/2", "3/2", "1/0", "x", "1/", "/2"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }
}
