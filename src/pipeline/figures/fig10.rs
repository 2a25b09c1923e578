//! Fig. 10: quartic modes. (a) ΔU/N against the amplitude δ of a perturbation along several
//! eigenmodes of two superball p = 1.5 packings: Fig. 9's Protocol 1 packing (left) and the
//! Protocol 2 packing of Fig. 8's chain whose z_J is closest to the paper's 9.08 (right).
//! ΔU is the even part [U(+δ) + U(−δ)]/2 − U₀ of the total energy, the whole system re-solved;
//! quartic modes (count (a) of `analyze`) are drawn solid, the others dashed. (b) N_c against
//! N_c^iso − N_q, N_q by the rank of the contact Jacobian, for every Protocol 1 packing of
//! Figs. 5 and 6 (the survey of the scale).
//!
//! The rank count is taken here, once per survey packing, rather than in the survey table that
//! five stages write: those stages share their packings, and each would repeat it.

use super::{fig08, fig09};
use crate::analysis::dynamical::contact_jacobian;
use crate::analysis::modes::{quartic_by_rank, PerturbationSettings};
use crate::analysis::report::{analyze, AnalyzeOptions, DeltaURow};
use crate::analysis::state::State;
use crate::io::Packing;
use crate::pipeline::catalogue::{self, Entry};
use crate::pipeline::stage::{Computed, Context, Stage};
use crate::pipeline::survey;
use crate::plot::{self, err, Figure};
use crate::protocol::run::PackRequest;
use anyhow::{anyhow, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

pub fn stage() -> Stage {
    Stage {
        name: "fig10",
        title: "quartic modes: ΔU(δ) along eigenmodes, and N_c against N_c^iso − N_q",
        seed: survey::SEED,
        compute,
        plot,
    }
}

/// The paper's z_J of the right panel's packing.
pub const PAPER_Z_RIGHT: f64 = 9.08;

/// Quartic and quadratic modes drawn per packing.
const QUARTIC_SHOWN: usize = 4;
const QUADRATIC_SHOWN: usize = 3;

/// One point of a ΔU(δ) curve of panel (a).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurveRow {
    pub scale: String,
    /// "protocol1" (left) or "protocol2" (right).
    pub packing: String,
    pub n: usize,
    pub mc_sweeps: Option<u64>,
    pub z: f64,
    pub pressure: f64,
    pub mode: usize,
    pub lambda: f64,
    pub quartic: bool,
    pub delta: f64,
    pub delta_u_per_n: f64,
}

/// One survey packing of panel (b).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RankRow {
    pub scale: String,
    pub family: String,
    pub p: f64,
    pub w1: f64,
    pub w2: f64,
    pub dof: usize,
    pub n: usize,
    pub seed: u64,
    pub n_rattlers: usize,
    pub n_contacts: usize,
    pub n_contacts_iso: usize,
    pub n_quartic_rank: i64,
}

impl RankRow {
    /// N_c^iso − N_q, the contacts the relation predicts.
    pub fn predicted_contacts(&self) -> i64 {
        self.n_contacts_iso as i64 - self.n_quartic_rank
    }

    /// N_c = N_c^iso − N_q.
    pub fn holds(&self) -> bool {
        self.n_contacts as i64 == self.predicted_contacts()
    }
}

/// The p = 1.5 superball.
fn superball() -> Entry {
    Entry::new(1.5, 1.0, 1.0)
}

/// Fig. 9's p = 1.5 request and Fig. 8's Protocol 2 requests of p = 1.5 (every N_s).
fn mode_requests(ctx: &Context) -> Result<(PackRequest, Vec<PackRequest>)> {
    let left = survey::requests_with(ctx, &[superball()], 1, fig09::params)?
        .pop()
        .ok_or_else(|| anyhow!("no Fig. 9 request"))?;
    let target = superball().shape()?.spec();
    let right: Vec<PackRequest> = fig08::protocol2_requests(ctx.scale)?
        .into_iter()
        .flatten()
        .filter(|r| r.shape == target)
        .collect();
    Ok((left, right))
}

fn compute(ctx: &Context) -> Result<Computed> {
    let (left, right) = mode_requests(ctx)?;
    let survey_reqs = survey::requests(ctx, &catalogue::at(ctx.scale))?;
    let mut reqs = vec![left];
    reqs.extend(right.iter().cloned());
    let k_survey = reqs.len();
    reqs.extend(survey_reqs.iter().cloned());
    let scale = ctx.scale.to_string();
    let mut curves = Vec::new();
    let mut computed = survey::measure_table(ctx, "fig10", &reqs, |packings| {
        let (modes, survey) = packings.split_at(k_survey);
        let p1 = modes[0]
            .as_ref()
            .ok_or_else(|| anyhow!("fig10: the Protocol 1 superball failed"))?;
        curves.extend(curve_rows(&scale, "protocol1", None, p1)?);
        // the Protocol 2 packing with z_J closest to the paper's
        let best = modes[1..]
            .iter()
            .zip(&right)
            .filter_map(|(p, r)| p.as_ref().map(|p| (p, r)))
            .filter_map(|(p, r)| p.summary.as_ref().map(|s| (p, r, s.z)))
            .min_by(|a, b| {
                (a.2 - PAPER_Z_RIGHT)
                    .abs()
                    .total_cmp(&(b.2 - PAPER_Z_RIGHT).abs())
            });
        if let Some((p, r, _)) = best {
            let sweeps = r.thermal.map(|t| t.sweeps);
            curves.extend(curve_rows(&scale, "protocol2", sweeps, p)?);
        }
        let entries = catalogue::at(ctx.scale);
        let per = ctx.scale.seeds() as usize;
        let mut rows = Vec::new();
        for (k, (p, r)) in survey.iter().zip(&survey_reqs).enumerate() {
            if let Some(p) = p {
                rows.push(count_row(&scale, &entries[k / per], r, p)?);
            }
        }
        Ok(rows)
    })?;
    if !computed.tables.is_empty() {
        let path = ctx.table("fig10_curves");
        crate::io::files::write_csv(&path, &curves)?;
        computed.tables.push(path);
    }
    Ok(computed)
}

/// The curves of panel (a) for one packing: every probed mode gets a total-energy curve
/// (`total_every` = 1), and the lowest, middle and highest quartic modes and the first
/// quadratic ones are kept.
fn curve_rows(
    scale: &str,
    which: &str,
    mc_sweeps: Option<u64>,
    p: &Packing,
) -> Result<Vec<CurveRow>> {
    let opts = AnalyzeOptions {
        modes: true,
        perturbation: PerturbationSettings {
            total_every: 1,
            ..PerturbationSettings::default()
        },
        ..AnalyzeOptions::default()
    };
    let a = analyze(p, &opts).map_err(|e| anyhow!("fig10 {which}: {e}"))?;
    let r = &a.report;
    let mut modes: Vec<(usize, bool)> = a.delta_u.iter().map(|d| (d.mode, d.quartic)).collect();
    modes.dedup();
    let quartic: Vec<usize> = modes.iter().filter(|m| m.1).map(|m| m.0).collect();
    let quadratic: Vec<usize> = modes.iter().filter(|m| !m.1).map(|m| m.0).collect();
    let mut shown: Vec<usize> = spread(&quartic, QUARTIC_SHOWN);
    shown.extend(quadratic.iter().take(QUADRATIC_SHOWN));
    let n = r.n as f64;
    Ok(a.delta_u
        .iter()
        .filter(|d: &&DeltaURow| shown.contains(&d.mode))
        .map(|d| CurveRow {
            scale: scale.to_string(),
            packing: which.to_string(),
            n: r.n,
            mc_sweeps,
            z: r.z,
            pressure: r.pressure,
            mode: d.mode,
            lambda: d.lambda,
            quartic: d.quartic,
            delta: d.delta,
            delta_u_per_n: d.delta_u / n,
        })
        .collect())
}

/// `k` items of `v` spread evenly from its first to its last.
fn spread(v: &[usize], k: usize) -> Vec<usize> {
    if v.len() <= k {
        return v.to_vec();
    }
    let mut out: Vec<usize> = (0..k).map(|i| v[i * (v.len() - 1) / (k - 1)]).collect();
    out.dedup();
    out
}

fn count_row(scale: &str, e: &Entry, req: &PackRequest, p: &Packing) -> Result<RankRow> {
    let state = State::new(p).map_err(|err| anyhow!("fig10 {}: {err}", e.label()))?;
    let j = contact_jacobian(&state);
    let rank = quartic_by_rank(&j, &state).map_err(|err| anyhow!("fig10 {}: {err}", e.label()))?;
    let net = &state.network;
    Ok(RankRow {
        scale: scale.to_string(),
        family: e.family.key().to_string(),
        p: e.p,
        w1: e.w1,
        w2: e.w2,
        dof: state.full.shape.dof(),
        n: req.n,
        seed: req.seed,
        n_rattlers: net.n_rattlers,
        n_contacts: net.n_contacts,
        n_contacts_iso: net.n_contacts_iso,
        n_quartic_rank: rank.n_quartic,
    })
}

fn plot(ctx: &Context) -> Result<Vec<PathBuf>> {
    let counts: Vec<RankRow> = ctx.read("fig10")?;
    let curves: Vec<CurveRow> = ctx.read("fig10_curves")?;
    if counts.is_empty() || curves.is_empty() {
        return Err(anyhow!(
            "data/fig10.csv or data/fig10_curves.csv has no rows"
        ));
    }
    ctx.draw("fig10", &Fig10 { counts, curves })
}

struct Fig10 {
    counts: Vec<RankRow>,
    curves: Vec<CurveRow>,
}

impl Figure for Fig10 {
    fn size(&self) -> (u32, u32) {
        (1800, 620)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let panels = root.split_evenly((1, 3));
        for (k, which) in ["protocol1", "protocol2"].iter().enumerate() {
            let rows: Vec<&CurveRow> = self.curves.iter().filter(|r| r.packing == *which).collect();
            draw_curves(&panels[k], &rows, which)?;
        }
        draw_counts(&panels[2], &self.counts)
    }
}

fn draw_curves<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    rows: &[&CurveRow],
    which: &str,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let Some(first) = rows.first() else {
        area.titled(&format!("(a) {which}: no packing"), plot::text(18))
            .map_err(err)?;
        return Ok(());
    };
    let pos: Vec<&&CurveRow> = rows.iter().filter(|r| r.delta_u_per_n > 0.0).collect();
    let (x0, x1) = pos.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), r| {
        (lo.min(r.delta), hi.max(r.delta))
    });
    let (y0, y1) = pos.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), r| {
        (lo.min(r.delta_u_per_n), hi.max(r.delta_u_per_n))
    });
    let title = format!(
        "(a) {} p = 1.5: z_J = {:.3}, p = {:.2e}{}",
        if which == "protocol1" {
            "Protocol 1"
        } else {
            "Protocol 2"
        },
        first.z,
        first.pressure,
        first
            .mc_sweeps
            .map_or(String::new(), |s| format!(", N_s = {s}"))
    );
    let mut chart = ChartBuilder::on(area)
        .caption(title, plot::text(17))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(
            (x0 * 0.8..x1 * 1.25).log_scale(),
            (y0 * 0.5..y1 * 2.0).log_scale(),
        )
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("perturbation amplitude δ")
        .y_desc("ΔU / N")
        .x_label_formatter(&|v| format!("{v:.0e}"))
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .label_style(plot::text(14))
        .axis_desc_style(plot::text(16))
        .light_line_style(WHITE)
        .draw()
        .map_err(err)?;
    let mut modes: Vec<usize> = rows.iter().map(|r| r.mode).collect();
    modes.sort_unstable();
    modes.dedup();
    for (k, m) in modes.iter().enumerate() {
        let pts: Vec<(f64, f64)> = pos
            .iter()
            .filter(|r| r.mode == *m)
            .map(|r| (r.delta, r.delta_u_per_n))
            .collect();
        let quartic = rows.iter().any(|r| r.mode == *m && r.quartic);
        let col = plot::color(k);
        let label = format!("mode {m}{}", if quartic { " (quartic)" } else { "" });
        let s = if quartic {
            chart.draw_series(LineSeries::new(pts, col.stroke_width(2)))
        } else {
            chart.draw_series(DashedLineSeries::new(pts, 7, 5, col.stroke_width(2)))
        };
        s.map_err(err)?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)));
    }
    // guides of slope 2 and 4 through the lower left
    for (slope, name) in [(2.0, "∝ δ²"), (4.0, "∝ δ⁴")] {
        let xa = x0 * 3.0;
        let xb = (xa * 30.0).min(x1);
        let ya = y0 * 3.0;
        let yb = ya * (xb / xa).powf(slope);
        chart
            .draw_series(LineSeries::new(
                vec![(xa, ya), (xb, yb)],
                BLACK.stroke_width(1),
            ))
            .map_err(err)?;
        chart
            .draw_series(std::iter::once(Text::new(name, (xb, yb), plot::text(14))))
            .map_err(err)?;
    }
    plot::legend(&mut chart, SeriesLabelPosition::UpperLeft, 12)?;
    Ok(())
}

fn draw_counts<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, rows: &[RankRow]) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let x = |r: &RankRow| r.predicted_contacts() as f64;
    let hi = rows
        .iter()
        .map(|r| x(r).max(r.n_contacts as f64))
        .fold(0.0, f64::max)
        * 1.05;
    let lo = rows
        .iter()
        .map(|r| x(r).min(r.n_contacts as f64))
        .fold(f64::INFINITY, f64::min)
        * 0.95;
    let held = rows.iter().filter(|r| r.holds()).count();
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!(
                "(b) Protocol 1, N = {}: {held} of {} on the line",
                rows[0].n,
                rows.len()
            ),
            plot::text(17),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(lo..hi, lo..hi)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("N_c^iso − N_q (rank of J)")
        .y_desc("N_c")
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style(plot::text(14))
        .axis_desc_style(plot::text(16))
        .light_line_style(WHITE)
        .draw()
        .map_err(err)?;
    chart
        .draw_series(DashedLineSeries::new(
            vec![(lo, lo), (hi, hi)],
            6,
            4,
            BLACK.stroke_width(1),
        ))
        .map_err(err)?;
    for (k, dof) in [3usize, 5, 6].iter().enumerate() {
        let col = plot::color(k);
        chart
            .draw_series(
                rows.iter()
                    .filter(|r| r.dof == *dof)
                    .map(|r| Circle::new((x(r), r.n_contacts as f64), 4, col.filled())),
            )
            .map_err(err)?
            .label(format!("d_f = {dof}"))
            .legend(move |(px, py)| Circle::new((px + 10, py), 4, col.filled()));
    }
    plot::legend(&mut chart, SeriesLabelPosition::UpperLeft, 14)?;
    Ok(())
}
