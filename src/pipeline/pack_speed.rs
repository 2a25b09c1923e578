//! The Protocol 1 benchmark set of issue 24: shapes that span the catalogue (spheres,
//! spheroids, self-dual and general ellipsoids, superballs near and far from p = 1, p < 1 and
//! p > 1 superellipsoids, and the two slowest shapes seen so far), each packed for a few seeds at
//! N = 400, every packing computed (never from the cache) in a one-thread pool so that its wall
//! time is one core's. The table (`data/pack_speed.csv`) is the durable record: a run resumes from
//! it, skipping every (shape, N, seed) it already holds for this engine version.

use super::catalogue::Entry;
use crate::protocol::params::JamParams;
use crate::protocol::run::{pack, PackRequest};
use anyhow::{anyhow, Context, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// The benchmark set, in table order.
pub fn set() -> Vec<Entry> {
    [
        (1.0, 1.0, 1.0),
        (1.0, 0.5, 1.0),
        (1.0, 1.0, 3.0),
        (1.0, 1.0, 5.93),
        (1.0, 0.8, 1.25),
        (1.0, 0.6, 2.36),
        (1.02, 1.0, 1.0),
        (1.05, 1.0, 1.0),
        (1.5, 1.0, 1.0),
        (2.5, 1.0, 1.0),
        (0.75, 1.0, 1.0),
        (0.85, 0.7, 2.0),
        (1.5, 0.5, 1.5),
        (2.0, 1.0, 1.5),
    ]
    .into_iter()
    .map(|(p, w1, w2)| Entry::new(p, w1, w2))
    .collect()
}

/// One timed packing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpeedRow {
    pub engine_version: String,
    pub family: String,
    pub p: f64,
    pub w1: f64,
    pub w2: f64,
    pub n: usize,
    pub seed: u64,
    /// Wall time on one core, seconds.
    pub wall_s: f64,
    pub energy_evaluations: usize,
    pub phi: f64,
    pub z: f64,
    pub confirmed: bool,
    /// The protocol's error when it made no packing (then the numbers above are 0).
    pub error: String,
}

/// Packs every shape of [`set`] × seeds 1..=`seeds` at `n` not yet in the table at `path` (for
/// this engine version), `jobs` at a time, appending each finished row to the table at once (so
/// an interrupted run loses only the packings in flight). Returns the whole table.
pub fn run(
    path: &Path,
    n: usize,
    seeds: u64,
    jobs: usize,
    mut report: impl FnMut(&SpeedRow, usize, usize) + Send,
) -> Result<Vec<SpeedRow>> {
    let mut rows: Vec<SpeedRow> = if path.exists() {
        crate::io::files::read_csv(path)?
    } else {
        Vec::new()
    };
    let done = |rows: &[SpeedRow], e: &Entry, seed: u64| {
        rows.iter().any(|r| {
            r.engine_version == crate::ENGINE_VERSION
                && (r.p, r.w1, r.w2, r.n, r.seed) == (e.p, e.w1, e.w2, n, seed)
        })
    };
    let todo: Vec<(Entry, u64)> = set()
        .into_iter()
        .flat_map(|e| (1..=seeds).map(move |s| (e, s)))
        .filter(|(e, s)| !done(&rows, e, *s))
        .collect();
    let total = todo.len();
    let shared = Mutex::new((std::mem::take(&mut rows), 0usize, &mut report));
    let next = AtomicUsize::new(0);
    // Plain threads, not a rayon pool: a rayon worker waiting in another pool's `install` steals
    // more jobs meanwhile, which would run every packing at once.
    let job = || -> Result<()> {
        loop {
            let k = next.fetch_add(1, Ordering::Relaxed);
            let Some((e, seed)) = todo.get(k) else {
                return Ok(());
            };
            let row = time_one(e, n, *seed)?;
            let mut g = shared.lock().map_err(|_| anyhow!("a job panicked"))?;
            g.0.push(row.clone());
            g.0.sort_by_key(order);
            g.1 += 1;
            crate::io::files::write_csv(path, &g.0)?;
            let done = g.1;
            (g.2)(&row, done, total);
        }
    };
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..jobs.max(1)).map(|_| scope.spawn(job)).collect();
        handles
            .into_iter()
            .map(|h| h.join().map_err(|_| anyhow!("a job panicked"))?)
            .collect::<Result<Vec<()>>>()
    })?;
    let (rows, _, _) = shared.into_inner().map_err(|_| anyhow!("a job panicked"))?;
    Ok(rows)
}

/// Sort key of a row: rows of older engines first, then set order, N and seed.
fn order(r: &SpeedRow) -> (bool, usize, usize, u64) {
    let k = set()
        .iter()
        .position(|e| (e.p, e.w1, e.w2) == (r.p, r.w1, r.w2))
        .unwrap_or(usize::MAX);
    (r.engine_version == crate::ENGINE_VERSION, k, r.n, r.seed)
}

/// One packing on one core, timed.
fn time_one(e: &Entry, n: usize, seed: u64) -> Result<SpeedRow> {
    let shape = e.shape()?;
    let req = PackRequest {
        shape: shape.spec(),
        n,
        seed,
        params: JamParams::for_shape(&shape),
        thermal: None,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .context("building a one-thread pool")?;
    let t0 = std::time::Instant::now();
    let made = pool.install(|| pack(&req, |_| {}));
    let wall_s = t0.elapsed().as_secs_f64();
    let mut row = SpeedRow {
        engine_version: crate::ENGINE_VERSION.to_string(),
        family: e.family.key().to_string(),
        p: e.p,
        w1: e.w1,
        w2: e.w2,
        n,
        seed,
        wall_s,
        energy_evaluations: 0,
        phi: 0.0,
        z: 0.0,
        confirmed: false,
        error: String::new(),
    };
    match made {
        Ok(p) => {
            let s = p
                .summary
                .ok_or_else(|| anyhow!("a packing without summary"))?;
            row.energy_evaluations = s.energy_evaluations;
            row.phi = s.phi;
            row.z = s.z;
            row.confirmed = s.confirmed;
        }
        Err(err) => row.error = err.to_string(),
    }
    Ok(row)
}

/// Median and maximum wall time of the rows of this engine version with a packing.
pub fn summary(rows: &[SpeedRow]) -> Option<(f64, f64, usize)> {
    let mut t: Vec<f64> = rows
        .iter()
        .filter(|r| r.engine_version == crate::ENGINE_VERSION && r.error.is_empty())
        .map(|r| r.wall_s)
        .collect();
    if t.is_empty() {
        return None;
    }
    t.sort_by(f64::total_cmp);
    let k = t.len();
    let median = if k % 2 == 1 {
        t[k / 2]
    } else {
        0.5 * (t[k / 2 - 1] + t[k / 2])
    };
    Some((median, t[k - 1], k))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run resumes from its table: only the missing (shape, seed) is computed, appended in
    /// set order, and the rows of another engine version are kept but do not count as done.
    #[test]
    fn resumes_from_its_table() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        let n = 12;
        let row = |e: &Entry, engine: &str| SpeedRow {
            engine_version: engine.into(),
            family: e.family.key().into(),
            p: e.p,
            w1: e.w1,
            w2: e.w2,
            n,
            seed: 1,
            wall_s: 1.0,
            energy_evaluations: 1,
            phi: 0.6,
            z: 6.0,
            confirmed: true,
            error: String::new(),
        };
        // Everything but the sphere is done for this engine; the sphere only for an old one.
        let set = set();
        let mut rows: Vec<SpeedRow> = set[1..]
            .iter()
            .map(|e| row(e, crate::ENGINE_VERSION))
            .collect();
        rows.push(row(&set[0], "0.0.0+old"));
        crate::io::files::write_csv(&path, &rows).unwrap();
        let mut computed = Vec::new();
        let all = run(&path, n, 1, 1, |r, k, total| {
            computed.push((r.p, r.w1, r.w2, k, total))
        })
        .unwrap();
        assert_eq!(computed, vec![(1.0, 1.0, 1.0, 1, 1)]);
        assert_eq!(all.len(), set.len() + 1);
        let back: Vec<SpeedRow> = crate::io::files::read_csv(&path).unwrap();
        assert_eq!(back, all);
        // old engine first, then the set in order, the new sphere row leading it
        assert_eq!(back[0].engine_version, "0.0.0+old");
        assert_eq!((back[1].p, back[1].w1, back[1].w2), (1.0, 1.0, 1.0));
        assert!(back[1].confirmed && back[1].energy_evaluations > 1);
        // nothing left: a second run computes nothing
        let again = run(&path, n, 1, 1, |_, _, _| panic!("recomputed")).unwrap();
        assert_eq!(again, all);
    }
}
