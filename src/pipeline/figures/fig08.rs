//! Fig. 8(a): orientational order against φ_J for single Protocol 2 packings (section 3.2) of
//! oblate ellipsoids w = 0.3 (nematic S2) and superballs p = 1.25 and 1.5 (cubatic C4), one
//! chain per shape thermalised at φ_i for a series of N_s (each longer run continues the same
//! chain from the cache), with the Protocol 1 means of the same shapes at the same N as crossed
//! symbols.
//!
//! Panel (b) is `figures/fig8_panels.png` (table `fig8_panels.csv`): Protocol 1 (seed
//! [`survey::SEED`]) against Protocol 2 (the longest chain, N_s the series' largest) for the
//! oblate ellipsoids, coloured by local nematic order, and the p = 1.5 superballs, coloured by
//! local cubatic order.
//!
//! The table `fig8.csv` holds both protocols (column `protocol`); Fig. 11 reads it too.

use super::gallery::{self, PanelRow};
use crate::geometry::order::global_order;
use crate::io::Packing;
use crate::pipeline::batch;
use crate::pipeline::catalogue::Entry;
use crate::pipeline::scale::Scale;
use crate::pipeline::stage::{Computed, Context, Stage};
use crate::pipeline::survey;
use crate::plot::{self, err, Figure, Glyph, Marker};
use crate::protocol::mc::McParams;
use crate::protocol::params::JamParams;
use crate::protocol::run::PackRequest;
use crate::protocol::thermal::ThermalParams;
use crate::render::ColorKey;
use anyhow::{anyhow, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

pub fn stage() -> Stage {
    Stage {
        name: "fig8",
        title: "orientational order of Protocol 2 packings against φ_J",
        seed: survey::SEED,
        compute,
        plot,
    }
}

/// The three shapes: oblate w = 0.3, superballs p = 1.25 and 1.5.
pub fn shapes() -> [Entry; 3] {
    [
        Entry::new(1.0, 0.3, 1.0),
        Entry::new(1.25, 1.0, 1.0),
        Entry::new(1.5, 1.0, 1.0),
    ]
}

/// Whether the shape's order is nematic (S2: the oblate ellipsoid) or cubatic (C4).
pub fn nematic(e: &Entry) -> bool {
    e.p == 1.0
}

/// φ_i of each shape's chain.
pub fn phi_i(e: &Entry) -> f64 {
    if nematic(e) {
        PHI_I_OBLATE
    } else {
        PHI_I_SUPERBALL
    }
}

/// φ_i of the oblate chain: the paper's "φ_i ∼ 0.55". What chains at other φ_i ordered is in
/// docs/decisions/0001-protocol2-monte-carlo.md; the series' order is in `data/fig8.csv`.
pub const PHI_I_OBLATE: f64 = 0.55;
/// φ_i of the superball chains: the paper's value.
pub const PHI_I_SUPERBALL: f64 = 0.55;

/// Particles per packing: the scale's N, but 64 at smoke scale (the Monte Carlo box must hold
/// twice the reach of a pair, which N = 24 oblate ellipsoids at φ_i do not; at N = 32, in a
/// box barely that wide, their compression to φ_i stalled).
pub fn n(scale: Scale) -> usize {
    match scale {
        Scale::Smoke => 64,
        s => s.n(),
    }
}

/// The series of N_s, ascending (the chain of each shape is continued from one to the next).
pub fn sweeps(scale: Scale) -> Vec<u64> {
    match scale {
        Scale::Smoke => vec![100, 400],
        Scale::Quick => vec![1_000, 10_000, 40_000],
        Scale::Paper => vec![1_000, 10_000, 30_000, 100_000, 300_000, 1_000_000],
    }
}

/// Protocol 2 requests, one list per N_s of [`sweeps`] (seed [`survey::SEED`]). The chains
/// tune their steps for half the shortest N_s, so that every packing of the series comes from a
/// chain with frozen steps.
pub fn protocol2_requests(scale: Scale) -> Result<Vec<Vec<PackRequest>>> {
    let mut levels = Vec::new();
    let series = sweeps(scale);
    let tune = series[0] / 2;
    for s in series {
        let mut level = Vec::new();
        for e in shapes() {
            let shape = e.shape()?;
            level.push(PackRequest {
                shape: shape.spec(),
                n: n(scale),
                seed: survey::SEED,
                params: JamParams::for_shape(&shape),
                thermal: Some(ThermalParams {
                    phi_i: phi_i(&e),
                    sweeps: s,
                    mc: McParams {
                        tune_sweeps: tune,
                        ..McParams::for_shape(&shape)
                    },
                }),
            });
        }
        levels.push(level);
    }
    Ok(levels)
}

/// Protocol 1 requests of the same shapes at the same N, the scale's seeds.
fn protocol1_requests(scale: Scale) -> Result<Vec<PackRequest>> {
    let mut out = Vec::new();
    for e in shapes() {
        let shape = e.shape()?;
        for k in 0..scale.seeds() {
            out.push(PackRequest {
                shape: shape.spec(),
                n: n(scale),
                seed: survey::SEED + k,
                params: JamParams::for_shape(&shape),
                thermal: None,
            });
        }
    }
    Ok(out)
}

/// One packing of either protocol.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChainRow {
    pub scale: String,
    pub protocol: u8,
    pub family: String,
    pub p: f64,
    pub w1: f64,
    pub w2: f64,
    pub n: usize,
    pub seed: u64,
    /// Protocol 2's φ_i and N_s (empty for Protocol 1).
    pub phi_i: Option<f64>,
    pub mc_sweeps: Option<u64>,
    pub phi: f64,
    pub z: f64,
    pub n_contacts: usize,
    pub n_contacts_iso: usize,
    pub n_rattlers: usize,
    pub s2: f64,
    pub c4: f64,
    /// Order of the thermalised state before compression (Protocol 2).
    pub s2_thermal: Option<f64>,
    pub c4_thermal: Option<f64>,
    pub confirmed: bool,
    pub wall_s: f64,
}

impl ChainRow {
    pub fn entry(&self) -> Entry {
        Entry::new(self.p, self.w1, self.w2)
    }

    /// The order parameter Fig. 8 draws for the shape: S2 for the oblate, C4 for superballs.
    pub fn order(&self) -> f64 {
        if nematic(&self.entry()) {
            self.s2
        } else {
            self.c4
        }
    }
}

impl survey::OfShape for ChainRow {
    fn shape_key(&self) -> (f64, f64, f64) {
        (self.p, self.w1, self.w2)
    }
}

fn row(scale: Scale, e: &Entry, req: &PackRequest, p: &Packing) -> Result<ChainRow> {
    let s = p
        .summary
        .as_ref()
        .ok_or_else(|| anyhow!("a packing without summary"))?;
    let shape = e.shape()?;
    let orient: Vec<_> = p.try_poses()?.iter().map(|q| q.orientation).collect();
    let (s2, c4) = global_order(&shape, &orient);
    let extra = |k: &str| s.extra.get(k).and_then(|v| v.as_f64());
    let count = |k: &str| {
        s.extra
            .get(k)
            .and_then(|v| v.as_u64())
            .map(|v| v as usize)
            .ok_or_else(|| anyhow!("summary without {k}"))
    };
    Ok(ChainRow {
        scale: scale.to_string(),
        protocol: if req.thermal.is_some() { 2 } else { 1 },
        family: e.family.key().to_string(),
        p: e.p,
        w1: e.w1,
        w2: e.w2,
        n: req.n,
        seed: req.seed,
        phi_i: req.thermal.map(|t| t.phi_i),
        mc_sweeps: req.thermal.map(|t| t.sweeps),
        phi: s.phi,
        z: s.z,
        n_contacts: s.n_contacts,
        n_contacts_iso: count("n_contacts_iso")?,
        n_rattlers: s.n_rattlers,
        s2,
        c4,
        s2_thermal: extra("s2_thermal"),
        c4_thermal: extra("c4_thermal"),
        confirmed: s.confirmed,
        wall_s: s.wall_s,
    })
}

/// The shape entry of a request (one of [`shapes`]).
fn entry_of(req: &PackRequest) -> Entry {
    shapes()
        .into_iter()
        .find(|e| e.shape().is_ok_and(|s| s.spec() == req.shape))
        .expect("the stage's requests are of its shapes")
}

/// Makes the Protocol 2 packings of the series in order of N_s (each level's shapes in
/// parallel), so that each chain continues from its shorter run's checkpoint in the cache
/// instead of being computed several times at once; returns all the requests.
pub fn run_series(ctx: &Context) -> Result<Vec<PackRequest>> {
    let levels = protocol2_requests(ctx.scale)?;
    for (k, level) in levels.iter().enumerate() {
        let label = format!("Protocol 2, N_s {} of {}", k + 1, levels.len());
        batch::run(&label, level, &ctx.cache, ctx.shard, ctx.progress)?;
    }
    Ok(levels.into_iter().flatten().collect())
}

fn compute(ctx: &Context) -> Result<Computed> {
    let mut reqs = run_series(ctx)?;
    reqs.extend(protocol1_requests(ctx.scale)?);
    let scale = ctx.scale;
    let mut done = survey::measure_table(ctx, "fig8", &reqs, |packings| {
        let mut rows = Vec::new();
        for (req, p) in reqs.iter().zip(packings) {
            if let Some(p) = p {
                rows.push(row(scale, &entry_of(req), req, p)?);
            }
        }
        Ok(rows)
    })?;
    let panels = panel_requests(ctx.scale)?;
    let reqs: Vec<PackRequest> = panels.iter().map(|p| p.1.clone()).collect();
    let more = survey::measure_table(ctx, "fig8_panels", &reqs, |packings| {
        let mut kept = Vec::new();
        for ((panel, req), p) in panels.iter().zip(packings) {
            if let Some(p) = p {
                let e = entry_of(req);
                let protocol = if req.thermal.is_some() { 2 } else { 1 };
                let (color, what) = if nematic(&e) {
                    (ColorKey::LocalS2, "local S2")
                } else {
                    (ColorKey::LocalC4, "local C4")
                };
                let caption = format!("{}, Protocol {protocol}: {what}", label(&e));
                kept.push((
                    PanelRow::new(ctx, "fig8_panels", panel, &e, p, color, caption)?,
                    p,
                ));
            }
        }
        gallery::keep(ctx, kept)
    })?;
    done.tables.extend(more.tables);
    Ok(done)
}

/// Panel (b)'s packings: Protocol 1 and the longest Protocol 2 chain of the oblate ellipsoids
/// (top) and the p = 1.5 superballs (bottom).
fn panel_requests(scale: Scale) -> Result<Vec<(&'static str, PackRequest)>> {
    let longest = protocol2_requests(scale)?
        .pop()
        .ok_or_else(|| anyhow!("no Protocol 2 series"))?;
    let p1 = protocol1_requests(scale)?;
    let shown = [shapes()[0], shapes()[2]];
    let mut out = Vec::new();
    for (k, e) in shown.iter().enumerate() {
        let spec = e.shape()?.spec();
        let first = p1
            .iter()
            .find(|r| r.shape == spec && r.seed == survey::SEED)
            .ok_or_else(|| anyhow!("no Protocol 1 request of {}", e.name()))?;
        let chain = longest
            .iter()
            .find(|r| r.shape == spec)
            .ok_or_else(|| anyhow!("no Protocol 2 request of {}", e.name()))?;
        out.push((["1", "3"][k], first.clone()));
        out.push((["2", "4"][k], chain.clone()));
    }
    Ok(out)
}

/// The rows of `fig8.csv`.
pub fn read_table(ctx: &Context) -> Result<Vec<ChainRow>> {
    ctx.read("fig8")
}

/// Symbol of each shape (Protocol 2 filled; Protocol 1's mean open with a cross) and colour.
pub fn symbol(e: &Entry, protocol: u8) -> (Marker, RGBColor) {
    let (glyph, k) = if nematic(e) {
        (Glyph::Square, 0)
    } else if e.p < 1.4 {
        (Glyph::Diamond, 1)
    } else {
        (Glyph::Circle, 2)
    };
    (
        Marker::new(glyph, protocol == 2, protocol == 1),
        plot::color(k),
    )
}

/// "oblate w = 0.3" or "superball p = 1.5".
pub fn label(e: &Entry) -> String {
    if nematic(e) {
        format!("oblate w = {}", e.w1)
    } else {
        format!("superball p = {}", e.p)
    }
}

/// Each shape's Protocol 1 mean of (x, y) over its seeds.
pub fn protocol1_means(
    rows: &[ChainRow],
    xy: impl Fn(&ChainRow) -> (f64, f64),
) -> Vec<(Entry, f64, f64)> {
    shapes()
        .into_iter()
        .filter_map(|e| {
            let pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.protocol == 1 && r.entry() == e)
                .map(&xy)
                .collect();
            (!pts.is_empty()).then(|| {
                let k = pts.len() as f64;
                let x = pts.iter().map(|p| p.0).sum::<f64>() / k;
                let y = pts.iter().map(|p| p.1).sum::<f64>() / k;
                (e, x, y)
            })
        })
        .collect()
}

/// Draws the Protocol 2 points (filled) and Protocol 1 means (crossed) of `rows` at `xy`, one
/// legend entry per shape and protocol.
pub fn draw_protocols<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    rows: &[ChainRow],
    xy: impl Fn(&ChainRow) -> (f64, f64) + Copy,
) -> Result<()>
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
    CT: plotters::coord::CoordTranslate<From = (f64, f64)>,
{
    for e in shapes() {
        let (mk, col) = symbol(&e, 2);
        let pts: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.protocol == 2 && r.entry() == e)
            .map(xy)
            .collect();
        if !pts.is_empty() {
            chart
                .draw_series(
                    pts.iter()
                        .map(|&p| mk.element(p, super::style::MARKER_SIZE, col)),
                )
                .map_err(err)?
                .label(format!("{}, Protocol 2", label(&e)))
                .legend(move |(x, y)| mk.element((x + 10, y), super::style::MARKER_SIZE, col));
        }
    }
    for (e, x, y) in protocol1_means(rows, xy) {
        let (mk, col) = symbol(&e, 1);
        chart
            .draw_series(std::iter::once(mk.element(
                (x, y),
                super::style::MARKER_SIZE + 2.0,
                col,
            )))
            .map_err(err)?
            .label(format!("{}, Protocol 1 (mean)", label(&e)))
            .legend(move |(px, py)| mk.element((px + 10, py), super::style::MARKER_SIZE, col));
    }
    Ok(())
}

/// (lo, hi) of `values` with a 5% margin on each side.
pub fn padded(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    let pad = 0.05 * (hi - lo).max(1e-3);
    (lo - pad, hi + pad)
}

/// "scale paper: N = 400, Protocol 2 chains (seed 2019), N_s up to 100000".
pub fn scale_note(rows: &[ChainRow]) -> String {
    let max = rows.iter().filter_map(|r| r.mc_sweeps).max().unwrap_or(0);
    format!(
        "scale {}: N = {}, Protocol 2 chains (seed {}), N_s up to {max}",
        rows[0].scale, rows[0].n, rows[0].seed
    )
}

fn plot(ctx: &Context) -> Result<Vec<PathBuf>> {
    let rows = read_table(ctx)?;
    if rows.is_empty() {
        return Err(anyhow!("data/fig8.csv has no rows"));
    }
    let mut out = ctx.draw("fig8", &Fig8 { rows })?;
    let panels: Vec<PanelRow> = ctx.read("fig8_panels")?;
    let title = match panels.first() {
        Some(r) => format!(
            "Fig. 8(b): Protocol 1 (left) and Protocol 2 (right) packings, scale {}, N = {}",
            r.scale, r.n
        ),
        None => "Fig. 8(b)".into(),
    };
    let pictures = gallery::draw(ctx, "fig8_panels", &title, 2, 700, |r| match r.mc_sweeps {
        Some(s) => format!(
            "N_s = {s}: S2 = {:.2}, C4 = {:.2}, φ_J = {:.3}",
            r.s2, r.c4, r.phi
        ),
        None => format!(
            "seed {}: S2 = {:.2}, C4 = {:.2}, φ_J = {:.3}",
            r.seed, r.s2, r.c4, r.phi
        ),
    })?;
    out.push(pictures);
    Ok(out)
}

struct Fig8 {
    rows: Vec<ChainRow>,
}

impl Figure for Fig8 {
    fn size(&self) -> (u32, u32) {
        (900, 650)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let title = format!("Fig. 8 ({})", scale_note(&self.rows));
        let root = root.titled(&title, plot::text(18)).map_err(err)?;
        let (x0, x1) = padded(self.rows.iter().map(|r| r.phi));
        let mut a = ChartBuilder::on(&root)
            .caption(
                "(a) order against φ_J; (b): fig8_panels.png",
                plot::text(18),
            )
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, 0.0..1.0)
            .map_err(err)?;
        super::style::axes(&mut a, "φ_J", "S2 (oblate) / C4 (superballs)")?;
        draw_protocols(&mut a, &self.rows, |r| (r.phi, r.order()))?;
        plot::legend(&mut a, SeriesLabelPosition::UpperLeft, 13)?;
        Ok(())
    }
}
