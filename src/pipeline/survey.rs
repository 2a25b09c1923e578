//! The Protocol 1 survey behind Figs. 3, 5 and 6: for each catalogue shape and seed, one jammed
//! packing (through the cache, so stages that ask for the same shapes share packings) and one
//! table row of what was measured on it.

use super::batch::{self, Slot};
use super::catalogue::{Entry, Family};
use super::ledger::{Ledger, Outcome};
use super::packing_cache::cache_key;
use super::stage::{Computed, Context};
use crate::geometry::Shape;
use crate::io::Packing;
use crate::protocol::params::JamParams;
use crate::protocol::run::PackRequest;
use anyhow::{anyhow, Context as _, Result};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Seed of the first initial condition of every Protocol 1 survey; seed k of a shape is
/// `SEED + k`.
pub const SEED: u64 = 2019;

/// The version of [`PackingRow`]'s fields and of how they are measured, kept with each ledger
/// line: bump it when either changes, so that committed rows are measured again rather than
/// trusted (the cache key covers the engine, not the analysis).
pub const ROW_LAYOUT: u32 = 1;

/// One jammed packing, measured.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PackingRow {
    pub scale: String,
    pub family: String,
    pub p: f64,
    pub w1: f64,
    pub w2: f64,
    pub asphericity: f64,
    pub beta: f64,
    pub dof: usize,
    pub n: usize,
    pub seed: u64,
    /// φ_J of the reported packing (the sphere onset packing, the paper's packing at U_tol
    /// for other shapes: `protocol::compress`).
    pub phi: f64,
    pub z: f64,
    pub n_contacts: usize,
    pub n_rattlers: usize,
    pub n_contacts_iso: usize,
    pub u_per_particle: f64,
    pub pressure: f64,
    pub confirmed: bool,
    /// φ and z of the paper's packing at U/N ≈ U_tol = 1e-10.
    pub phi_u_tol: f64,
    pub z_u_tol: f64,
    pub wall_s: f64,
    pub energy_evaluations: usize,
    /// Orientational order of the reported packing (section 2.4): nematic S2, standard cubatic C4,
    /// the paper's literal C4, and the means of the local S2 and C4 (Appendix B).
    pub s2: f64,
    pub c4: f64,
    pub c4_literal: f64,
    pub s2_local: f64,
    pub c4_local: f64,
}

impl PackingRow {
    pub fn family(&self) -> Family {
        Family::from_key(&self.family).unwrap_or(Family::NearSphere)
    }
}

/// The requests of a survey: every entry × the scale's seeds, in that order.
pub fn requests(ctx: &Context, entries: &[Entry]) -> Result<Vec<PackRequest>> {
    requests_with(ctx, entries, ctx.scale.seeds(), JamParams::for_shape)
}

/// Every entry × seeds `SEED`, …, `SEED + seeds − 1` at the scale's N, with `params(shape)`.
pub fn requests_with(
    ctx: &Context,
    entries: &[Entry],
    seeds: u64,
    params: impl Fn(&Shape) -> JamParams,
) -> Result<Vec<PackRequest>> {
    let mut out = Vec::new();
    for e in entries {
        let shape = e.shape()?;
        let params = params(&shape);
        for k in 0..seeds {
            out.push(PackRequest {
                shape: shape.spec(),
                n: ctx.scale.n(),
                seed: SEED + k,
                params,
                thermal: None,
            });
        }
    }
    Ok(out)
}

/// A packing the protocol could not make: a row of `<name>_failures.csv`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Failure {
    pub p: f64,
    pub a: f64,
    pub b: f64,
    pub c: f64,
    pub n: usize,
    pub seed: u64,
    pub error: String,
}

/// The compute step of a stage that measures packings: answers `reqs` through the cache and,
/// once every packing is there (a shard may leave some to others, and then no table is written),
/// writes the rows `measure` makes of them (in request order; `None` for a packing the protocol
/// failed to make, which the rows leave out) as `<name>.csv`, and the failures, if any, as
/// `<name>_failures.csv` (removed when there are none).
pub fn measure_table<R: Serialize>(
    ctx: &Context,
    name: &str,
    reqs: &[PackRequest],
    measure: impl FnOnce(&[Option<Packing>]) -> Result<Vec<R>>,
) -> Result<Computed> {
    let (slots, report) = batch::run(name, reqs, &ctx.cache, ctx.shard, ctx.progress)?;
    let mut tables = Vec::new();
    if slots.iter().all(|s| !matches!(s, Slot::Elsewhere)) {
        let mut failures = Vec::new();
        let packings: Vec<Option<Packing>> = slots
            .into_iter()
            .zip(reqs)
            .map(|(s, r)| match s {
                Slot::Done(p) => Some(*p),
                Slot::Failed(error) => {
                    failures.push(Failure::of(r, error));
                    None
                }
                Slot::Elsewhere => unreachable!("checked above"),
            })
            .collect();
        tables = write_tables(ctx, name, &measure(&packings)?, &failures)?;
    }
    Ok(Computed {
        tables,
        batch: Some(report),
    })
}

impl Failure {
    fn of(r: &PackRequest, error: String) -> Failure {
        let [a, b, c] = r.shape.axes;
        Failure {
            p: r.shape.p,
            a,
            b,
            c,
            n: r.n,
            seed: r.seed,
            error,
        }
    }
}

/// Writes `<name>.csv` and `<name>_failures.csv` (removed when there are none); their paths.
fn write_tables<R: Serialize>(
    ctx: &Context,
    name: &str,
    rows: &[R],
    failures: &[Failure],
) -> Result<Vec<PathBuf>> {
    let path = ctx.table(name);
    crate::io::files::write_csv(&path, rows)?;
    let mut tables = vec![path];
    let fpath = failures_path(ctx, name);
    if failures.is_empty() {
        match std::fs::remove_file(&fpath) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(e).with_context(|| format!("removing {}", fpath.display()))
            }
            _ => {}
        }
    } else {
        crate::io::files::write_csv(&fpath, failures)?;
        tables.push(fpath);
    }
    Ok(tables)
}

/// Where a stage lists the packings the protocol failed to make.
pub fn failures_path(ctx: &Context, name: &str) -> std::path::PathBuf {
    ctx.table(&format!("{name}_failures"))
}

/// The failures a stage listed (none if it wrote no list).
pub fn read_failures(ctx: &Context, name: &str) -> Result<Vec<Failure>> {
    let path = failures_path(ctx, name);
    if !path.exists() {
        return Ok(Vec::new());
    }
    crate::io::files::read_csv(&path)
}

/// A table row of one catalogue shape (p, w1, w2).
pub trait OfShape {
    fn shape_key(&self) -> (f64, f64, f64);
}

impl OfShape for PackingRow {
    fn shape_key(&self) -> (f64, f64, f64) {
        (self.p, self.w1, self.w2)
    }
}

/// The runs of consecutive rows of one shape, in table order.
pub fn groups<T: OfShape>(rows: &[T]) -> Vec<&[T]> {
    let mut out = Vec::new();
    let mut start = 0;
    for k in 1..=rows.len() {
        if k == rows.len() || rows[k].shape_key() != rows[start].shape_key() {
            out.push(&rows[start..k]);
            start = k;
        }
    }
    out
}

/// The survey row of `packing`, the answer to `req` of catalogue entry `e`.
fn row(ctx: &Context, e: &Entry, req: &PackRequest, packing: &Packing) -> Result<PackingRow> {
    let shape = e.shape()?;
    let s = packing
        .summary
        .as_ref()
        .ok_or_else(|| anyhow!("cached packing without summary"))?;
    let at = s.extra.get("at_u_tol");
    let at_f = |key: &str| at.and_then(|a| a[key].as_f64()).unwrap_or(f64::NAN);
    let num = |key: &str| s.extra.get(key).and_then(|v| v.as_u64()).unwrap_or(0) as usize;
    let order = crate::analysis::order::packing_order(packing).map_err(|err| {
        anyhow!(
            "order parameters of ({}, {}, {}) seed {}: {err}",
            e.p,
            e.w1,
            e.w2,
            req.seed
        )
    })?;
    Ok(PackingRow {
        scale: ctx.scale.to_string(),
        family: e.family.key().to_string(),
        p: e.p,
        w1: e.w1,
        w2: e.w2,
        asphericity: shape.asphericity(),
        beta: shape.beta(),
        dof: shape.dof(),
        n: req.n,
        seed: req.seed,
        phi: s.phi,
        z: s.z,
        n_contacts: s.n_contacts,
        n_rattlers: s.n_rattlers,
        n_contacts_iso: num("n_contacts_iso"),
        u_per_particle: s.u_per_particle,
        pressure: s.pressure,
        confirmed: s.confirmed,
        phi_u_tol: at_f("phi"),
        z_u_tol: at_f("z"),
        wall_s: s.wall_s,
        energy_evaluations: s.energy_evaluations,
        s2: order.s2,
        c4: order.c4,
        c4_literal: order.c4_literal,
        s2_local: order.s2_local_mean,
        c4_local: order.c4_local_mean,
    })
}

/// Mean and sample standard deviation (0 for one value).
pub fn mean_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let m = xs.iter().sum::<f64>() / n;
    let v = if xs.len() > 1 {
        xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (m, v.sqrt())
}

/// Per-shape averages over seeds, in table order.
#[derive(Clone, Debug)]
pub struct ShapeMean {
    pub family: Family,
    pub p: f64,
    pub w1: f64,
    pub w2: f64,
    pub asphericity: f64,
    pub beta: f64,
    pub dof: usize,
    pub seeds: usize,
    pub phi: (f64, f64),
    pub z: (f64, f64),
}

/// The most seeds any shape of the table has.
pub fn seeds_per_shape(rows: &[PackingRow]) -> usize {
    by_shape(rows).iter().map(|m| m.seeds).max().unwrap_or(0)
}

/// Groups rows by shape (consecutive rows of one shape) and averages.
pub fn by_shape(rows: &[PackingRow]) -> Vec<ShapeMean> {
    groups(rows)
        .into_iter()
        .map(|group| {
            let r = &group[0];
            let phis: Vec<f64> = group.iter().map(|x| x.phi).collect();
            let zs: Vec<f64> = group.iter().map(|x| x.z).collect();
            ShapeMean {
                family: r.family(),
                p: r.p,
                w1: r.w1,
                w2: r.w2,
                asphericity: r.asphericity,
                beta: r.beta,
                dof: r.dof,
                seeds: group.len(),
                phi: mean_std(&phis),
                z: mean_std(&zs),
            }
        })
        .collect()
}

/// The compute step of a survey stage: the survey of `entries` as `<name>.csv` (unless a shard
/// left packings to others). Rows come from the scale's ledger ([`super::ledger`]) where it has
/// them; every other packing is made through the cache and its row recorded there as it finishes.
pub fn compute_table(ctx: &Context, name: &str, entries: &[Entry]) -> Result<Computed> {
    let reqs = requests(ctx, entries)?;
    let seeds = ctx.scale.seeds() as usize;
    let ledger = Ledger::<PackingRow>::open(
        &ctx.ledger_dir(),
        &format!("survey-{}", ctx.scale),
        ctx.shard,
        ROW_LAYOUT,
    )?;
    let keys = reqs
        .iter()
        .map(|r| Ok(cache_key(r)?.hex()))
        .collect::<Result<Vec<String>>>()?;
    let todo: Vec<usize> = (0..reqs.len())
        .filter(|&k| ledger.get(&keys[k]).is_none())
        .collect();
    let todo_reqs: Vec<PackRequest> = todo.iter().map(|&k| reqs[k].clone()).collect();
    let record = |t: usize, p: &Packing| {
        let k = todo[t];
        if ledger.get(&keys[k]).is_some() {
            return Ok(()); // recorded as it finished
        }
        let r = row(ctx, &entries[k / seeds], &reqs[k], p)?;
        ledger.record(&keys[k], Outcome::Row(r))
    };
    let (slots, report) = batch::run_each(
        name,
        &todo_reqs,
        &ctx.cache,
        ctx.shard,
        ctx.progress,
        &record,
    )?;
    // packings the cache already held, and failures, are recorded too
    let mut complete = true;
    for (t, slot) in slots.iter().enumerate() {
        match slot {
            Slot::Done(p) => record(t, p)?,
            Slot::Failed(e) => ledger.record(&keys[todo[t]], Outcome::Failure(e.clone()))?,
            Slot::Elsewhere => complete = false,
        }
    }
    let mut tables = Vec::new();
    if complete {
        let (mut rows, mut failures) = (Vec::new(), Vec::new());
        for (k, r) in reqs.iter().enumerate() {
            match ledger.get(&keys[k]) {
                Some(Outcome::Row(row)) => rows.push(row),
                Some(Outcome::Failure(e)) => failures.push(Failure::of(r, e)),
                None => unreachable!("every request is recorded above"),
            }
        }
        tables = write_tables(ctx, name, &rows, &failures)?;
    }
    Ok(Computed {
        tables,
        batch: Some(report),
    })
}

/// Reads a survey table and checks it is not empty.
pub fn read_table(ctx: &Context, name: &str) -> Result<Vec<PackingRow>> {
    let path = ctx.table(name);
    let rows: Vec<PackingRow> = crate::io::files::read_csv(&path)?;
    if rows.is_empty() {
        anyhow::bail!("{} has no rows", path.display());
    }
    Ok(rows)
}
