//! Fig. 11 (section 3.2): (a) z_J against φ_J for Fig. 8's Protocol 2 packings, Protocol 1 as
//! crosses; (b) the sorted eigenvalues of the dynamical matrix of three superball p = 1.5
//! Protocol 2 packings spanning their z_J range (the lowest, middle and highest); (c) the
//! paper's inset, N_c against N_c^iso − N_q for every Protocol 2 packing, N_q by both of
//! `analyze`'s counts (ΔU(δ) and rank J), with the line of unit slope.
//!
//! Tables: `fig11.csv` (one row per Protocol 2 packing: its counts), `fig11_spectra.csv` (the
//! non-trivial modes of the three packings of panel (b)).

use super::fig08::{self, ChainRow};
use super::fig09::LAMBDA_FLOOR;
use crate::analysis::report::{analyze, AnalyzeOptions};
use crate::io::files::write_csv;
use crate::pipeline::stage::{Computed, Context, Stage};
use crate::pipeline::survey;
use crate::plot::{self, err, Figure};
use anyhow::{anyhow, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

pub fn stage() -> Stage {
    Stage {
        name: "fig11",
        title: "coordination and quartic modes of Protocol 2 packings",
        seed: survey::SEED,
        compute,
        plot,
    }
}

/// The counts of one Protocol 2 packing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CountRow {
    pub scale: String,
    pub family: String,
    pub p: f64,
    pub w1: f64,
    pub w2: f64,
    pub n: usize,
    pub mc_sweeps: u64,
    pub phi: f64,
    pub z: f64,
    pub n_contacts: usize,
    pub n_contacts_iso: usize,
    /// N_q by ΔU(δ) (a) and by rank J (b).
    pub n_quartic_perturbation: usize,
    pub n_quartic_rank: i64,
}

/// One non-trivial mode of one of panel (b)'s packings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpectrumRow {
    pub mc_sweeps: u64,
    pub z: f64,
    pub index: usize,
    /// index over the number of non-trivial modes
    pub x: f64,
    pub lambda: f64,
}

fn compute(ctx: &Context) -> Result<Computed> {
    let reqs = fig08::run_series(ctx)?;
    let scale = ctx.scale;
    let mut spectra = Vec::new();
    let mut done = survey::measure_table(ctx, "fig11", &reqs, |packings| {
        let opts = AnalyzeOptions {
            modes: true,
            ..AnalyzeOptions::default()
        };
        let mut rows = Vec::new();
        let mut superballs = Vec::new();
        for (req, p) in reqs.iter().zip(packings) {
            let Some(p) = p else { continue };
            let sweeps = req.thermal.map_or(0, |t| t.sweeps);
            let a = analyze(p, &opts).map_err(|e| anyhow!("fig11 N_s = {sweeps}: {e}"))?;
            let r = &a.report;
            let (Some(nq_a), Some(nq_b)) = (r.n_quartic_perturbation, r.n_quartic_rank) else {
                return Err(anyhow!("fig11 N_s = {sweeps}: no quartic counts"));
            };
            let e = crate::pipeline::catalogue::Entry::new(
                req.shape.p,
                req.shape.axes[0] / req.shape.axes[1],
                req.shape.axes[2] / req.shape.axes[1],
            );
            rows.push(CountRow {
                scale: scale.to_string(),
                family: e.family.key().to_string(),
                p: e.p,
                w1: e.w1,
                w2: e.w2,
                n: req.n,
                mc_sweeps: sweeps,
                phi: r.phi,
                z: r.z,
                n_contacts: r.n_contacts,
                n_contacts_iso: r.n_contacts_iso,
                n_quartic_perturbation: nq_a,
                n_quartic_rank: nq_b,
            });
            if req.shape.p == 1.5 {
                let modes: Vec<f64> = a
                    .eigen
                    .iter()
                    .filter(|m| !m.trivial)
                    .map(|m| m.lambda)
                    .collect();
                superballs.push((r.z, sweeps, modes));
            }
        }
        // the lowest, middle and highest z of the p = 1.5 packings
        superballs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let k = superballs.len();
        let mut picks = vec![0, k / 2, k.saturating_sub(1)];
        picks.dedup();
        for &i in picks.iter().filter(|&&i| i < k) {
            let (z, sweeps, modes) = &superballs[i];
            let count = modes.len().max(1);
            for (index, &lambda) in modes.iter().enumerate() {
                spectra.push(SpectrumRow {
                    mc_sweeps: *sweeps,
                    z: *z,
                    index,
                    x: index as f64 / count as f64,
                    lambda,
                });
            }
        }
        Ok(rows)
    })?;
    if !done.tables.is_empty() {
        let path = ctx.table("fig11_spectra");
        write_csv(&path, &spectra)?;
        done.tables.push(path);
    }
    Ok(done)
}

fn plot(ctx: &Context) -> Result<Vec<PathBuf>> {
    let packings = fig08::read_table(ctx)?;
    let counts: Vec<CountRow> = ctx.read("fig11")?;
    let spectra: Vec<SpectrumRow> = ctx.read("fig11_spectra")?;
    if packings.is_empty() || counts.is_empty() {
        return Err(anyhow!("data/fig8.csv or data/fig11.csv has no rows"));
    }
    ctx.draw(
        "fig11",
        &Fig11 {
            packings,
            counts,
            spectra,
        },
    )
}

struct Fig11 {
    packings: Vec<ChainRow>,
    counts: Vec<CountRow>,
    spectra: Vec<SpectrumRow>,
}

impl Figure for Fig11 {
    fn size(&self) -> (u32, u32) {
        (1950, 650)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let title = format!("Fig. 11 ({})", fig08::scale_note(&self.packings));
        let root = root.titled(&title, plot::text(20)).map_err(err)?;
        let panels = root.split_evenly((1, 3));
        // (a) z_J against φ_J
        let (x0, x1) = fig08::padded(self.packings.iter().map(|r| r.phi));
        let (y0, y1) = fig08::padded(self.packings.iter().map(|r| r.z));
        let mut a = ChartBuilder::on(&panels[0])
            .caption("(a) z_J against φ_J", plot::text(18))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        super::style::axes(&mut a, "φ_J", "z_J")?;
        fig08::draw_protocols(&mut a, &self.packings, |r| (r.phi, r.z))?;
        plot::legend(&mut a, SeriesLabelPosition::LowerRight, 12)?;
        // (b) sorted eigenvalues of three p = 1.5 packings
        let y_max = self
            .spectra
            .iter()
            .map(|r| r.lambda.max(LAMBDA_FLOOR).log10())
            .fold(0.0, f64::max)
            + 0.5;
        let floor = LAMBDA_FLOOR.log10();
        let mut b = ChartBuilder::on(&panels[1])
            .caption("(b) eigenvalues, superballs p = 1.5", plot::text(18))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..1.0, floor..y_max)
            .map_err(err)?;
        super::style::axes(&mut b, "i / (d_f N′ − 3)", "log10 λ_i")?;
        let mut zs: Vec<(f64, u64)> = self.spectra.iter().map(|r| (r.z, r.mc_sweeps)).collect();
        zs.dedup();
        for (k, (z, sweeps)) in zs.iter().enumerate() {
            let col = plot::color(k + 3);
            b.draw_series(LineSeries::new(
                self.spectra
                    .iter()
                    .filter(|r| r.z == *z && r.mc_sweeps == *sweeps)
                    .map(|r| (r.x, r.lambda.max(LAMBDA_FLOOR).log10())),
                col.stroke_width(2),
            ))
            .map_err(err)?
            .label(format!("z_J = {z:.3} (N_s = {sweeps})"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)));
        }
        plot::legend(&mut b, SeriesLabelPosition::LowerRight, 13)?;
        // (c) N_c against N_c^iso − N_q, both counts
        let pts = |rank: bool| -> Vec<(f64, f64)> {
            self.counts
                .iter()
                .map(|r| {
                    let nq = if rank {
                        r.n_quartic_rank
                    } else {
                        r.n_quartic_perturbation as i64
                    };
                    ((r.n_contacts_iso as i64 - nq) as f64, r.n_contacts as f64)
                })
                .collect()
        };
        let all: Vec<(f64, f64)> = pts(true).into_iter().chain(pts(false)).collect();
        let (lo, hi) = fig08::padded(all.iter().flat_map(|p| [p.0, p.1]));
        let mut c = ChartBuilder::on(&panels[2])
            .caption("(b, inset) N_c against N_c^iso − N_q", plot::text(18))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(lo..hi, lo..hi)
            .map_err(err)?;
        c.configure_mesh()
            .x_desc("N_c^iso − N_q")
            .y_desc("N_c")
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .x_labels(6)
            .label_style(plot::text(16))
            .axis_desc_style(plot::text(18))
            .light_line_style(WHITE)
            .draw()
            .map_err(err)?;
        super::style::dashed(&mut c, vec![(lo, lo), (hi, hi)], BLACK, 6)?;
        for (rank, name, k) in [(true, "N_q by rank J", 0), (false, "N_q by ΔU(δ)", 1)] {
            let col = plot::color(k);
            let open = !rank;
            c.draw_series(pts(rank).into_iter().map(|p| {
                let style = if open {
                    col.stroke_width(2)
                } else {
                    col.filled()
                };
                Circle::new(p, if open { 8 } else { 5 }, style)
            }))
            .map_err(err)?
            .label(name)
            .legend(move |(x, y)| {
                let style = if open {
                    col.stroke_width(2)
                } else {
                    col.filled()
                };
                Circle::new((x + 10, y), 5, style)
            });
        }
        plot::legend(&mut c, SeriesLabelPosition::UpperLeft, 13)?;
        Ok(())
    }
}
