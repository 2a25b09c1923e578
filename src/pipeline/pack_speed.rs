//! The Protocol 1 benchmark set of issue 24: shapes that span the catalogue (spheres,
//! spheroids, self-dual and general ellipsoids, superballs near and far from p = 1, p < 1 and
//! p > 1 superellipsoids, and the two slowest shapes seen so far), each packed for a few seeds at
//! N = 400, every packing computed (never from the cache) in a one-thread pool so that its wall
//! time is one core's. The table (`data/pack_speed.csv`) is the durable record: a run resumes from
//! it, skipping every (shape, N, seed) it already holds for this engine version.

use super::catalogue::Entry;
use crate::geometry::order::global_order;
use crate::protocol::params::JamParams;
use crate::protocol::policy::CUSP_BALANCE_FACTOR;
use crate::protocol::relax::ProtocolError;
use crate::protocol::run::{pack, PackError, PackRequest};
use anyhow::{anyhow, Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Which set of shapes a run packs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Set {
    /// The speed benchmark ([`set`]).
    Benchmark,
    /// Cube-like superballs p = 2, 2.5, 3, 3.5 and 4 (issue 28's measurement of where Protocol 1
    /// fails as the faces flatten).
    CubeSuperballs,
}

impl Set {
    /// The set's shapes, in table order.
    pub fn entries(self) -> Vec<Entry> {
        match self {
            Set::Benchmark => set(),
            Set::CubeSuperballs => [2.0, 2.5, 3.0, 3.5, 4.0]
                .into_iter()
                .map(|p| Entry::new(p, 1.0, 1.0))
                .collect(),
        }
    }
}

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
    /// The protocol's error when it made no packing (then φ, z and the evaluations are 0).
    pub error: String,
    /// Cubatic order C4 of the packing (0 without one).
    #[serde(default)]
    pub c4: f64,
    /// Force balance of the packing, or of the state where an unresolved minimisation stopped.
    #[serde(default)]
    pub force_balance: f64,
    /// φ where an unresolved minimisation stopped (0 otherwise).
    #[serde(default)]
    pub phi_failed: f64,
    /// Fast-phase steps retreated from because neither minimiser resolved them.
    #[serde(default)]
    pub fast_retreats: usize,
}

/// Packs every shape of [`set`] × seeds 1..=`seeds` at `n` not yet in the table at `path` (for
/// this engine version), `jobs` at a time, appending each finished row to the table at once (so
/// an interrupted run loses only the packings in flight). Returns the whole table.
pub fn run(
    path: &Path,
    shapes: &[Entry],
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
    let todo: Vec<(Entry, u64)> = shapes
        .iter()
        .flat_map(|&e| (1..=seeds).map(move |s| (e, s)))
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
            g.0.sort_by_key(|r| order(r, shapes));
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
fn order(r: &SpeedRow, shapes: &[Entry]) -> (bool, usize, usize, u64) {
    let k = shapes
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
        c4: 0.0,
        force_balance: 0.0,
        phi_failed: 0.0,
        fast_retreats: 0,
    };
    match made {
        Ok(p) => {
            let s = p
                .summary
                .as_ref()
                .ok_or_else(|| anyhow!("a packing without summary"))?;
            row.energy_evaluations = s.energy_evaluations;
            row.phi = s.phi;
            row.z = s.z;
            row.confirmed = s.confirmed;
            let orient: Vec<_> = p.poses().iter().map(|q| q.orientation).collect();
            row.c4 = global_order(&shape, &orient).1;
            let extra = |k: &str| s.extra.get(k).and_then(serde_json::Value::as_f64);
            row.force_balance = extra("force_balance").unwrap_or(f64::NAN);
            row.fast_retreats = extra("fast_retreats").unwrap_or(0.0) as usize;
        }
        Err(err) => {
            if let PackError::Protocol(ProtocolError::Unresolved { phi, balance, .. }) = &err {
                row.phi_failed = *phi;
                row.force_balance = *balance;
            }
            row.error = err.to_string();
        }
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

/// Draws the failure chart of a set (issue 28's): (a) the fraction of packings that finished
/// against p, one line per N; (b) the force balance of each packing, finished below Δ (dots) or
/// by the cusp-limited verdict between Δ and its bound (open circles), or where an unresolved
/// minimisation stopped (crosses), against p. Rows of this
/// engine version only. Writes `<dir>/<stem>.png` and `.svg`.
pub fn chart_failures(rows: &[SpeedRow], dir: &Path, stem: &str) -> Result<(PathBuf, PathBuf)> {
    let rows: Vec<&SpeedRow> = rows
        .iter()
        .filter(|r| r.engine_version == crate::ENGINE_VERSION)
        .collect();
    if rows.is_empty() {
        return Err(anyhow!(
            "no rows of engine {} to chart",
            crate::ENGINE_VERSION
        ));
    }
    crate::plot::save(&FailureChart { rows }, dir, stem)
}

struct FailureChart<'a> {
    rows: Vec<&'a SpeedRow>,
}

impl crate::plot::Figure for FailureChart<'_> {
    fn size(&self) -> (u32, u32) {
        (1400, 600)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        use crate::plot::{color, err, legend, text};
        let (left, right) = root.split_horizontally(700);
        let (p_lo, p_hi) = self
            .rows
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), r| {
                (lo.min(r.p), hi.max(r.p))
            });
        let x = (p_lo - 0.25)..(p_hi + 0.25);
        let mut ns: Vec<usize> = self.rows.iter().map(|r| r.n).collect();
        ns.sort_unstable();
        ns.dedup();
        let mut a = ChartBuilder::on(&left)
            .caption("(a) packings that finished", text(20))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(x.clone(), 0.0..1.05)
            .map_err(err)?;
        a.configure_mesh()
            .x_desc("superball p")
            .y_desc("fraction jammed")
            .label_style(text(15))
            .axis_desc_style(text(17))
            .draw()
            .map_err(err)?;
        for (k, &n) in ns.iter().enumerate() {
            let mut ps: Vec<f64> = self.rows.iter().filter(|r| r.n == n).map(|r| r.p).collect();
            ps.sort_by(f64::total_cmp);
            ps.dedup();
            let pts: Vec<(f64, f64)> = ps
                .iter()
                .map(|&p| {
                    let of: Vec<_> = self.rows.iter().filter(|r| r.n == n && r.p == p).collect();
                    let ok = of.iter().filter(|r| r.error.is_empty()).count();
                    (p, ok as f64 / of.len() as f64)
                })
                .collect();
            let col = color(k);
            a.draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))
                .map_err(err)?
                .label(format!("N = {n}"))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2))
                });
            a.draw_series(pts.iter().map(|&p| Circle::new(p, 5, col.filled())))
                .map_err(err)?;
        }
        legend(&mut a, SeriesLabelPosition::LowerLeft, 15)?;
        let balances: Vec<f64> = self
            .rows
            .iter()
            .map(|r| r.force_balance)
            .filter(|b| *b > 0.0 && b.is_finite())
            .collect();
        // the threshold the packings were made with (the protocol's default Δ); the axis spans a
        // decade on either side of it at least
        let delta = crate::protocol::params::Criterion::default().force_balance_tol;
        let lo = balances.iter().copied().fold(0.1 * delta, f64::min) / 2.0;
        let hi = balances.iter().copied().fold(10.0 * delta, f64::max) * 2.0;
        let mut b = ChartBuilder::on(&right)
            .caption(
                "(b) force balance: by Δ ● / cusp-limited ○ / stopped ✕",
                text(20),
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(x.clone(), (lo..hi).log_scale())
            .map_err(err)?;
        b.configure_mesh()
            .x_desc("superball p")
            .y_desc("⟨|Σ f|⟩ / ⟨|f|⟩")
            .label_style(text(15))
            .axis_desc_style(text(17))
            .draw()
            .map_err(err)?;
        b.draw_series(LineSeries::new(
            vec![(x.start, delta), (x.end, delta)],
            BLACK.stroke_width(1),
        ))
        .map_err(err)?
        .label(format!("Δ = {delta:e}"))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(1)));
        let bound = CUSP_BALANCE_FACTOR * delta;
        b.draw_series(DashedLineSeries::new(
            vec![(x.start, bound), (x.end, bound)],
            6,
            4,
            BLACK.stroke_width(1),
        ))
        .map_err(err)?
        .label(format!("cusp-limited bound {CUSP_BALANCE_FACTOR}Δ"))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(1)));
        for (k, &n) in ns.iter().enumerate() {
            let col = color(k);
            // the seeds of one p side by side, so that their points do not hide each other
            let at = |r: &SpeedRow| r.p + 0.04 * (r.seed as f64 - 3.0) + 0.015 * k as f64;
            let of_n = || {
                self.rows
                    .iter()
                    .filter(move |r| r.n == n && r.force_balance > 0.0)
            };
            b.draw_series(of_n().filter(|r| r.error.is_empty()).map(|r| {
                let style = if r.force_balance < delta {
                    col.filled()
                } else {
                    col.stroke_width(2)
                };
                Circle::new((at(r), r.force_balance), 5, style)
            }))
            .map_err(err)?;
            b.draw_series(
                of_n()
                    .filter(|r| !r.error.is_empty())
                    .map(|r| Cross::new((at(r), r.force_balance), 6, col.stroke_width(2))),
            )
            .map_err(err)?;
        }
        legend(&mut b, SeriesLabelPosition::UpperLeft, 15)?;
        Ok(())
    }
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
            c4: 0.1,
            force_balance: 1e-5,
            phi_failed: 0.0,
            fast_retreats: 0,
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
        let all = run(&path, &set, n, 1, 1, |r, k, total| {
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
        let again = run(&path, &set, n, 1, 1, |_, _, _| panic!("recomputed")).unwrap();
        assert_eq!(again, all);
    }

    /// Tables written before the failure columns existed still read, with those columns 0.
    #[test]
    fn older_tables_read() {
        let text = "engine_version,family,p,w1,w2,n,seed,wall_s,energy_evaluations,phi,z,confirmed,error\n\
                    0.1.0+x,superball,1.5,1.0,1.0,400,1,9.5,1000,0.71,8.0,true,\n";
        let rows: Vec<SpeedRow> = csv::Reader::from_reader(text.as_bytes())
            .deserialize()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(rows.len(), 1);
        assert_eq!((rows[0].c4, rows[0].fast_retreats), (0.0, 0));
    }
}
