//! Fig. 9: the sorted eigenvalues λ_i of the dynamical matrix (a) and the translational fraction
//! T_i of each mode (eq. 8) (b) for superballs p = 1.02, 1.15, 1.5 and self-dual ellipsoids
//! w1 = 0.98, 0.9, 0.6, one packing each (seed 2019). The packings stop at the paper's
//! U/N ≈ U_tol = 1e-10: there the quartic regime (eigenvalues ∝ pressure) lies well above the
//! finite-difference noise, which it reaches at the onset target 1e-16 (issue 4's note). The mode
//! index is normalised by the d_f N′ − 3 non-trivial modes; the three translations are left out.

use crate::analysis::report::{analyze, AnalyzeOptions};
use crate::geometry::Shape;
use crate::pipeline::catalogue::Entry;
use crate::pipeline::scale::Scale;
use crate::pipeline::stage::{Computed, Context, Stage};
use crate::pipeline::survey;
use crate::plot::{self, err, Figure};
use crate::protocol::params::JamParams;
use anyhow::{anyhow, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

pub fn stage() -> Stage {
    Stage {
        name: "fig9",
        title: "eigenvalues and translational fractions of the dynamical matrix",
        seed: survey::SEED,
        compute,
        plot,
    }
}

/// The paper's six shapes; at smoke scale one superball and one self-dual ellipsoid.
pub fn shapes(scale: Scale) -> Vec<Entry> {
    let all = [
        (1.02, 1.0, 1.0),
        (1.15, 1.0, 1.0),
        (1.5, 1.0, 1.0),
        (1.0, 0.98, 1.02),
        (1.0, 0.9, 1.111),
        (1.0, 0.6, 1.667),
    ];
    let pick: &[usize] = match scale {
        Scale::Smoke => &[2, 5],
        _ => &[0, 1, 2, 3, 4, 5],
    };
    pick.iter()
        .map(|&k| Entry::new(all[k].0, all[k].1, all[k].2))
        .collect()
}

/// Protocol 1 for `shape` stopped at the paper's packing (no onset refinement).
pub fn params(shape: &Shape) -> JamParams {
    JamParams::for_shape(shape).at_u_tol()
}

/// One non-trivial mode of one packing, with the packing's counts repeated on each row.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModeRow {
    pub scale: String,
    pub family: String,
    pub p: f64,
    pub w1: f64,
    pub w2: f64,
    pub n: usize,
    pub seed: u64,
    pub phi: f64,
    pub u_per_particle: f64,
    pub n_contacts: usize,
    pub n_contacts_iso: usize,
    /// N_q by ΔU(δ) (a) and by rank J (b).
    pub n_quartic_perturbation: usize,
    pub n_quartic_rank: i64,
    /// Index among the non-trivial modes (ascending λ), and that index over their number.
    pub index: usize,
    pub x: f64,
    pub lambda: f64,
    pub translational: f64,
    /// Classified quartic by (a) (modes above the probed ones are quadratic).
    pub quartic: bool,
}

fn compute(ctx: &Context) -> Result<Computed> {
    let entries = shapes(ctx.scale);
    let reqs = survey::requests_with(ctx, &entries, 1, params)?;
    survey::measure_table(ctx, "fig9", &reqs, |packings| {
        let opts = AnalyzeOptions {
            modes: true,
            ..AnalyzeOptions::default()
        };
        let mut rows = Vec::new();
        for ((e, req), p) in entries.iter().zip(&reqs).zip(packings) {
            let Some(p) = p else {
                continue; // failed: listed in the failures table
            };
            let a = analyze(p, &opts).map_err(|err| anyhow!("fig9 {}: {err}", e.label()))?;
            let r = &a.report;
            let (Some(nq_a), Some(nq_b)) = (r.n_quartic_perturbation, r.n_quartic_rank) else {
                return Err(anyhow!("fig9 {}: no quartic counts", e.label()));
            };
            let modes: Vec<_> = a.eigen.iter().filter(|m| !m.trivial).collect();
            let count = modes.len();
            for (k, m) in modes.iter().enumerate() {
                rows.push(ModeRow {
                    scale: ctx.scale.to_string(),
                    family: e.family.key().to_string(),
                    p: e.p,
                    w1: e.w1,
                    w2: e.w2,
                    n: req.n,
                    seed: req.seed,
                    phi: r.phi,
                    u_per_particle: r.u_per_particle,
                    n_contacts: r.n_contacts,
                    n_contacts_iso: r.n_contacts_iso,
                    n_quartic_perturbation: nq_a,
                    n_quartic_rank: nq_b,
                    index: k,
                    x: k as f64 / count.max(1) as f64,
                    lambda: m.lambda,
                    translational: m.translational,
                    quartic: m.quartic.unwrap_or(false),
                });
            }
        }
        Ok(rows)
    })
}

impl survey::OfShape for ModeRow {
    fn shape_key(&self) -> (f64, f64, f64) {
        (self.p, self.w1, self.w2)
    }
}

impl ModeRow {
    /// The catalogue entry of the row's shape (its legend label: `entry().label()`).
    pub fn entry(&self) -> Entry {
        Entry::new(self.p, self.w1, self.w2)
    }
}

/// λ below which a mode is drawn at the floor of panel (a): the finite-difference noise.
pub const LAMBDA_FLOOR: f64 = 1e-10;

fn plot(ctx: &Context) -> Result<Vec<PathBuf>> {
    let rows: Vec<ModeRow> = ctx.read("fig9")?;
    ctx.draw("fig9", &Fig9 { rows })
}

struct Fig9 {
    rows: Vec<ModeRow>,
}

impl Figure for Fig9 {
    fn size(&self) -> (u32, u32) {
        (1500, 650)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let first = self
            .rows
            .first()
            .ok_or_else(|| anyhow!("data/fig9.csv has no rows"))?;
        let title = format!(
            "Fig. 9: dynamical-matrix spectra (scale {}: N = {}, one packing per shape at U/N ≈ U_tol)",
            first.scale, first.n
        );
        let root = root.titled(&title, plot::text(20)).map_err(err)?;
        let panels = root.split_evenly((1, 2));
        let groups = survey::groups(&self.rows);
        let y_max = self
            .rows
            .iter()
            .map(|r| r.lambda.max(LAMBDA_FLOOR).log10())
            .fold(0.0, f64::max)
            + 0.5;
        let floor = LAMBDA_FLOOR.log10();
        let mut a = ChartBuilder::on(&panels[0])
            .caption("(a) sorted eigenvalues", plot::text(18))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..1.0, floor..y_max)
            .map_err(err)?;
        super::style::axes(&mut a, "i / (d_f N′ − 3)", "log10 λ_i")?;
        let mut b = ChartBuilder::on(&panels[1])
            .caption("(b) translational fraction", plot::text(18))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..1.0, 0.0..1.05)
            .map_err(err)?;
        super::style::axes(&mut b, "i / (d_f N′ − 3)", "T_i")?;
        for (k, g) in groups.iter().enumerate() {
            let col = plot::color(k);
            let name = g[0].entry().label();
            a.draw_series(LineSeries::new(
                g.iter().map(|r| (r.x, r.lambda.max(LAMBDA_FLOOR).log10())),
                col.stroke_width(2),
            ))
            .map_err(err)?
            .label(name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)));
            b.draw_series(
                g.iter()
                    .map(|r| Circle::new((r.x, r.translational), 2, col.filled())),
            )
            .map_err(err)?
            .label(name)
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, col.filled()));
        }
        plot::legend(&mut a, SeriesLabelPosition::LowerRight, 13)?;
        plot::legend(&mut b, SeriesLabelPosition::UpperLeft, 13)?;
        Ok(())
    }
}
