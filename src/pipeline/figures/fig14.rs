//! Fig. 14 (Appendix C): the distribution P(K_G) of the scaled Gaussian curvature
//! K_G = K̄_G (abc)^{2/3} at the contacts of Protocol 1 packings (two values per contact, one on
//! each particle), for the paper's ten shapes. The claim: cube-like shapes with small z_J (p = 2)
//! have a wide tail towards small K_G (flat faces), spheroids a narrow distribution away from 0.

use crate::analysis::curvature::contact_curvatures;
use crate::analysis::state::State;
use crate::pipeline::catalogue::Entry;
use crate::pipeline::scale::Scale;
use crate::pipeline::stage::{Computed, Context, Stage};
use crate::pipeline::survey;
use crate::plot::{self, err, Figure};
use anyhow::{anyhow, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Histogram range of K_G and its number of bins (a sphere has K_G = 1; values above the range
/// are counted in `above`, infinite ones on edges and tips of p < 1 in `infinite`).
pub const K_MAX: f64 = 4.0;
pub const BINS: usize = 40;

pub fn stage() -> Stage {
    Stage {
        name: "fig14",
        title: "distribution of the scaled Gaussian curvature at contacts (Appendix C)",
        seed: survey::SEED,
        compute,
        plot,
    }
}

/// The paper's shapes (caption of Fig. 14): oblate w = 0.65, prolate w = 1.5, superballs
/// p = 0.75, 1.25, 1.5, 2, the self-dual ellipsoid w1 = 0.6, and p = 2 with w = 0.3, w = 2 and
/// (w1, w2) = (0.7, 2.11). At smoke scale the four of them in the smoke catalogue.
pub fn shapes(scale: Scale) -> Vec<Entry> {
    let all = [
        (1.0, 0.65, 1.0),
        (1.0, 1.0, 1.5),
        (0.75, 1.0, 1.0),
        (1.25, 1.0, 1.0),
        (1.5, 1.0, 1.0),
        (2.0, 1.0, 1.0),
        (1.0, 0.6, 1.667),
        (2.0, 0.3, 1.0),
        (2.0, 1.0, 2.0),
        (2.0, 0.7, 2.11),
    ];
    let pick: &[usize] = match scale {
        Scale::Smoke => &[0, 1, 2, 4],
        _ => &[0, 1, 2, 3, 4, 5, 6, 7, 8, 9],
    };
    pick.iter()
        .map(|&k| Entry::new(all[k].0, all[k].1, all[k].2))
        .collect()
}

/// One histogram bin of one shape (with the shape's totals repeated on each row).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BinRow {
    pub scale: String,
    pub family: String,
    pub p: f64,
    pub w1: f64,
    pub w2: f64,
    pub n: usize,
    pub packings: usize,
    /// Mean z_J of the packings.
    pub z: f64,
    /// Finite K_G values in all bins, values above `K_MAX`, infinite values.
    pub finite: usize,
    pub above: usize,
    pub infinite: usize,
    pub median: f64,
    pub bin_lo: f64,
    pub bin_hi: f64,
    /// Probability density: count / (finite · bin width).
    pub density: f64,
}

fn compute(ctx: &Context) -> Result<Computed> {
    let entries = shapes(ctx.scale);
    let reqs = survey::requests(ctx, &entries)?;
    survey::measure_table(ctx, "fig14", &reqs, |packings| {
        let seeds = ctx.scale.seeds() as usize;
        let mut rows = Vec::new();
        for (e, group) in entries.iter().zip(packings.chunks(seeds)) {
            let shape = e.shape()?;
            let (mut k, mut infinite, mut z) = (Vec::new(), 0, 0.0);
            let group: Vec<&crate::io::Packing> = group.iter().flatten().collect();
            if group.is_empty() {
                continue; // every seed failed: listed in the failures table
            }
            for p in &group {
                let state = State::new(p).map_err(|err| anyhow!("fig14 {}: {err}", e.label()))?;
                z += state.network.z / group.len() as f64;
                for c in contact_curvatures(&shape, &state.sub.orientations, &state.sub_contacts) {
                    for v in [c.k_i, c.k_j] {
                        match v {
                            Some(x) if x.is_finite() => k.push(x),
                            _ => infinite += 1,
                        }
                    }
                }
            }
            k.sort_by(f64::total_cmp);
            let median = k.get(k.len() / 2).copied().unwrap_or(f64::NAN);
            let width = K_MAX / BINS as f64;
            let mut counts = [0usize; BINS];
            let mut above = 0;
            for &x in &k {
                let b = (x / width) as usize;
                if b < BINS {
                    counts[b] += 1;
                } else {
                    above += 1;
                }
            }
            for (b, &c) in counts.iter().enumerate() {
                rows.push(BinRow {
                    scale: ctx.scale.to_string(),
                    family: e.family.key().to_string(),
                    p: e.p,
                    w1: e.w1,
                    w2: e.w2,
                    n: ctx.scale.n(),
                    packings: group.len(),
                    z,
                    finite: k.len(),
                    above,
                    infinite,
                    median,
                    bin_lo: b as f64 * width,
                    bin_hi: (b + 1) as f64 * width,
                    density: c as f64 / (k.len().max(1) as f64 * width),
                });
            }
        }
        Ok(rows)
    })
}

impl survey::OfShape for BinRow {
    fn shape_key(&self) -> (f64, f64, f64) {
        (self.p, self.w1, self.w2)
    }
}

/// "superballs (1.5, 1, 1), z_J = 7.76" for the legend.
pub fn label(r: &BinRow) -> String {
    format!("{}, z_J = {:.2}", Entry::new(r.p, r.w1, r.w2).label(), r.z)
}

fn plot(ctx: &Context) -> Result<Vec<PathBuf>> {
    let rows: Vec<BinRow> = ctx.read("fig14")?;
    ctx.draw("fig14", &Fig14 { rows })
}

struct Fig14 {
    rows: Vec<BinRow>,
}

impl Figure for Fig14 {
    fn size(&self) -> (u32, u32) {
        (1100, 700)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let first = self
            .rows
            .first()
            .ok_or_else(|| anyhow!("data/fig14.csv has no rows"))?;
        let y_max = self.rows.iter().map(|r| r.density).fold(0.5, f64::max) * 1.05;
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "Fig. 14: P(K_G) at contacts (scale {}: N = {}, {} packing(s) per shape, Protocol 1)",
                    first.scale, first.n, first.packings
                ),
                plot::text(20),
            )
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..K_MAX, 0.0..y_max)
            .map_err(err)?;
        super::style::axes(&mut chart, "scaled Gaussian curvature K_G", "P(K_G)")?;
        for (k, shape) in survey::groups(&self.rows).iter().enumerate() {
            let col = plot::color(k);
            let pts: Vec<(f64, f64)> = shape
                .iter()
                .map(|r| (0.5 * (r.bin_lo + r.bin_hi), r.density))
                .collect();
            // the palette has 8 colours: shapes past it are dashed
            let series = if k < 8 {
                chart.draw_series(LineSeries::new(pts, col.stroke_width(2)))
            } else {
                chart.draw_series(DashedLineSeries::new(pts, 8, 5, col.stroke_width(2)))
            };
            series
                .map_err(err)?
                .label(label(&shape[0]))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2))
                });
        }
        plot::legend(&mut chart, SeriesLabelPosition::UpperRight, 13)?;
        Ok(())
    }
}
