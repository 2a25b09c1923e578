//! Fig. 3, the validation: φ_J of Protocol 1 packings (a) of prolate (a = b) and oblate (b = c)
//! spheroids versus the aspect ratio w, and (b) of superballs versus p, beside published values
//! (`data/reference/literature.csv`): Donev et al. and Baranau & Tallarek for spheres, Jiao et
//! al. for superballs (φ_MRJ at p = 1 and its slopes on either side).

use super::style;
use crate::pipeline::catalogue::{self, Family};
use crate::pipeline::literature;
use crate::pipeline::stage::{Computed, Context, Stage};
use crate::pipeline::survey::{self, PackingRow};
use crate::plot::{self, err, Figure, Glyph, Marker};
use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

pub fn stage() -> Stage {
    Stage {
        name: "fig3",
        title: "validation: φ_J of spheroids vs w and of superballs vs p, with the literature",
        seed: survey::SEED,
        compute,
        plot,
    }
}

/// A published value drawn in the figure: a point (with half-width) or one end of a line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LitRow {
    /// `a` (spheroids vs w) or `b` (superballs vs p).
    pub panel: String,
    pub source: String,
    /// `point`, or `line` (consecutive rows of one `series` are its ends).
    pub kind: String,
    pub series: String,
    pub x: f64,
    pub phi: f64,
    pub phi_err: f64,
}

/// Half-length in p of the drawn slope lines of Jiao et al.
const SLOPE_SPAN: f64 = 0.3;

/// The published values of Fig. 3, from the compiled-in literature table.
pub fn literature_rows() -> Result<Vec<LitRow>> {
    let mut out = Vec::new();
    let mut jiao_sphere = None;
    for r in literature::rows()? {
        let Some((v, h)) = r.number() else { continue };
        let phi_quantity =
            r.quantity == "phi_J" || r.quantity.starts_with("phi (") || r.quantity == "phi_MRJ";
        if r.shape == "sphere" && phi_quantity && r.author() != "Yuan" {
            let panel = if r.author() == "Jiao" { "b" } else { "a" };
            if r.author() == "Jiao" {
                jiao_sphere = Some(v);
            }
            out.push(LitRow {
                panel: panel.into(),
                source: r.source.clone(),
                kind: "point".into(),
                series: format!("{} (spheres)", r.author()),
                x: 1.0,
                phi: v,
                phi_err: h,
            });
        }
    }
    if let Some(phi1) = jiao_sphere {
        for r in literature::rows()? {
            if r.shape != "superball" || r.quantity != "d phi_MRJ / dp" {
                continue;
            }
            let Some((slope, _)) = r.number() else {
                continue;
            };
            let side = if r.params.ends_with('+') { 1.0 } else { -1.0 };
            for dx in [0.0, side * SLOPE_SPAN] {
                out.push(LitRow {
                    panel: "b".into(),
                    source: r.source.clone(),
                    kind: "line".into(),
                    series: format!("Jiao slope {}", r.params),
                    x: 1.0 + dx,
                    phi: phi1 + slope * dx,
                    phi_err: 0.0,
                });
            }
        }
    }
    Ok(out)
}

fn entries(ctx: &Context) -> Vec<catalogue::Entry> {
    catalogue::at(ctx.scale)
        .into_iter()
        .filter(|e| {
            matches!(
                e.family,
                Family::Sphere | Family::Oblate | Family::Prolate | Family::Superball
            )
        })
        .collect()
}

fn compute(ctx: &Context) -> Result<Computed> {
    let mut done = survey::compute_table(ctx, "fig3", &entries(ctx))?;
    if !done.tables.is_empty() {
        let path = ctx.table("fig3_literature");
        crate::io::files::write_csv(&path, &literature_rows()?)?;
        done.tables.push(path);
    }
    Ok(done)
}

fn plot(ctx: &Context) -> Result<Vec<PathBuf>> {
    let rows = survey::read_table(ctx, "fig3")?;
    let lit: Vec<LitRow> = ctx.read("fig3_literature")?;
    ctx.draw("fig3", &Fig3 { rows, lit })
}

struct Fig3 {
    rows: Vec<PackingRow>,
    lit: Vec<LitRow>,
}

impl Figure for Fig3 {
    fn size(&self) -> (u32, u32) {
        (1500, 650)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let means = survey::by_shape(&self.rows);
        let title = format!("Fig. 3: validation ({})", style::scale_note(&self.rows));
        let root = root.titled(&title, plot::text(20)).map_err(err)?;
        let panels = root.split_evenly((1, 2));
        let ours = Marker::new(Glyph::Square, false, false);
        let theirs = Marker::new(Glyph::Circle, false, false);
        for (panel, area) in ["a", "b"].into_iter().zip(panels.iter()) {
            // (x, φ mean, φ std) of our shapes in this panel
            let pts: Vec<(f64, f64, f64)> = means
                .iter()
                .filter_map(|m| {
                    let e = catalogue::Entry::new(m.p, m.w1, m.w2);
                    let x = match panel {
                        "a" => e.spheroid_w()?,
                        _ if e.family == Family::Superball || e.family == Family::Sphere => m.p,
                        _ => return None,
                    };
                    Some((x, m.phi.0, m.phi.1))
                })
                .collect();
            let lit: Vec<&LitRow> = self.lit.iter().filter(|l| l.panel == panel).collect();
            let xs = pts.iter().map(|p| p.0).chain(lit.iter().map(|l| l.x));
            let (x0, x1) = xs.fold((1.0f64, 1.0f64), |(a, b), x| (a.min(x), b.max(x)));
            let ys = pts
                .iter()
                .flat_map(|p| [p.1 - p.2, p.1 + p.2])
                .chain(lit.iter().map(|l| l.phi));
            let (y0, y1) = ys.fold((0.63f64, 0.66f64), |(a, b), y| (a.min(y), b.max(y)));
            let (xlabel, cap) = if panel == "a" {
                ("aspect ratio w (oblate < 1 < prolate)", "(a) spheroids")
            } else {
                ("superball exponent p", "(b) superballs")
            };
            let mut chart = ChartBuilder::on(area)
                .caption(cap, plot::text(18))
                .margin(15)
                .x_label_area_size(50)
                .y_label_area_size(70)
                .build_cartesian_2d(
                    (x0 - 0.1 * (x1 - x0))..(x1 + 0.1 * (x1 - x0)),
                    (y0 - 0.01)..(y1 + 0.01),
                )
                .map_err(err)?;
            style::axes(&mut chart, xlabel, "φ_J")?;
            let col = plot::color(0);
            chart
                .draw_series(
                    pts.iter()
                        .filter(|p| p.2 > 0.0)
                        .map(|&(x, y, s)| style::error_bar(x, y - s, y + s, col)),
                )
                .map_err(err)?;
            chart
                .draw_series(
                    pts.iter()
                        .map(|&(x, y, _)| ours.element((x, y), style::MARKER_SIZE, col)),
                )
                .map_err(err)?
                .label("superjam, Protocol 1")
                .legend(move |(px, py)| ours.element((px + 10, py), style::MARKER_SIZE, col));
            let mut series: Vec<&str> = lit.iter().map(|l| l.series.as_str()).collect();
            series.dedup();
            for (k, name) in series.into_iter().enumerate() {
                let c = plot::color(k + 1);
                let rows: Vec<&&LitRow> = lit.iter().filter(|l| l.series == name).collect();
                if rows[0].kind == "line" {
                    style::dashed(
                        &mut chart,
                        rows.iter().map(|l| (l.x, l.phi)).collect(),
                        c,
                        6,
                    )?;
                    chart
                        .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
                        .map_err(err)?
                        .label(name.to_string())
                        .legend(move |(px, py)| {
                            PathElement::new(vec![(px, py), (px + 20, py)], c.stroke_width(2))
                        });
                } else {
                    chart
                        .draw_series(rows.iter().filter(|l| l.phi_err > 0.0).map(|l| {
                            style::error_bar(l.x, l.phi - l.phi_err, l.phi + l.phi_err, c)
                        }))
                        .map_err(err)?;
                    chart
                        .draw_series(
                            rows.iter()
                                .map(|l| theirs.element((l.x, l.phi), style::MARKER_SIZE, c)),
                        )
                        .map_err(err)?
                        .label(name.to_string())
                        .legend(move |(px, py)| {
                            theirs.element((px + 10, py), style::MARKER_SIZE, c)
                        });
                }
            }
            let pos = if panel == "a" {
                SeriesLabelPosition::UpperRight
            } else {
                SeriesLabelPosition::LowerRight
            };
            plot::legend(&mut chart, pos, 14)?;
        }
        Ok(())
    }
}
