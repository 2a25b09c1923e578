//! Fig. 12 (Appendix A): the reduced aspect ratio β versus the asphericity A for every shape of
//! the catalogue, bounded by oblate (eq. 9) and prolate (eq. 10) ellipsoids, with the p = 2
//! superellipsoids (a = b or b = c) as a third curve.
//!
//! The paper's eqs. (9) and (10) give the sphericity 1 − 𝒜, not 𝒜 (physics.md): the curves
//! drawn are 𝒜 = 1 − eq.(9) and 1 − eq.(10), which the tests check against the numerical 𝒜.
//! Geometry only, no packings: the table is the paper-scale catalogue at every scale, with the
//! scales that pack each shape.

use super::style;
use crate::geometry::Shape;
use crate::pipeline::catalogue::{self, Family};
use crate::pipeline::scale::Scale;
use crate::pipeline::stage::{Computed, Context, Stage};
use crate::plot::{self, err, Figure};
use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

pub fn stage() -> Stage {
    Stage {
        name: "fig12",
        title: "the catalogue in the β–A plane with the oblate, prolate and p = 2 curves",
        seed: 0,
        compute,
        plot,
    }
}

/// One catalogue shape (the catalogue CSV).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShapeRow {
    pub family: String,
    pub p: f64,
    pub w1: f64,
    pub w2: f64,
    pub asphericity: f64,
    pub beta: f64,
    pub dof: usize,
    /// The scales whose surveys pack this shape, e.g. `quick paper`.
    pub scales: String,
}

/// A point of a bounding curve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurveRow {
    pub curve: String,
    pub asphericity: f64,
    pub beta: f64,
}

/// 𝒜 of an oblate spheroid with β = a/c < 1: 1 − eq. (9), γ = arccos β.
pub fn oblate_asphericity(beta: f64) -> f64 {
    let g = beta.acos();
    1.0 - 2.0 * beta.powf(2.0 / 3.0)
        / (1.0 + beta * beta / g.sin() * ((1.0 + g.sin()) / g.cos()).ln())
}

/// 𝒜 of a prolate spheroid with β = c/a > 1: 1 − eq. (10), α = arccos(1/β).
pub fn prolate_asphericity(beta: f64) -> f64 {
    let a = (1.0 / beta).acos();
    1.0 - 2.0 * beta.powf(2.0 / 3.0) / (1.0 + beta * a / a.sin())
}

fn compute(ctx: &Context) -> Result<Computed> {
    let sets: Vec<(Scale, Vec<catalogue::Entry>)> = Scale::ALL
        .into_iter()
        .map(|s| (s, catalogue::at(s)))
        .collect();
    let member = |e: &catalogue::Entry| {
        sets.iter()
            .filter(|(_, set)| set.contains(e))
            .map(|(s, _)| s.name())
            .collect::<Vec<_>>()
            .join(" ")
    };
    let mut shapes = Vec::new();
    for e in catalogue::paper() {
        let s = e.shape()?;
        shapes.push(ShapeRow {
            family: e.family.key().into(),
            p: e.p,
            w1: e.w1,
            w2: e.w2,
            asphericity: s.asphericity(),
            beta: s.beta(),
            dof: s.dof(),
            scales: member(&e),
        });
    }
    let mut curves = Vec::new();
    for k in 1..=200 {
        // β from 0.15 to 1 (oblate) and from 1 to 8 (prolate), denser near the sphere
        let t = k as f64 / 200.0;
        let b_ob = 1.0 - 0.85 * t * t;
        let b_pr = 1.0 + 7.0 * t * t;
        curves.push(CurveRow {
            curve: "oblate, eq. (9)".into(),
            asphericity: oblate_asphericity(b_ob),
            beta: b_ob,
        });
        curves.push(CurveRow {
            curve: "prolate, eq. (10)".into(),
            asphericity: prolate_asphericity(b_pr),
            beta: b_pr,
        });
    }
    for k in 0..=60 {
        // p = 2: (w, 1, 1) for w < 1 and (1, 1, w) for w > 1
        let t = k as f64 / 60.0;
        for axes in [[1.0 - 0.75 * t, 1.0, 1.0], [1.0, 1.0, 1.0 + 4.0 * t]] {
            let s = Shape::new(2.0, axes)?;
            curves.push(CurveRow {
                curve: "p = 2".into(),
                asphericity: s.asphericity(),
                beta: s.beta(),
            });
        }
    }
    let (a, b) = (ctx.table("fig12"), ctx.table("fig12_curves"));
    crate::io::files::write_csv(&a, &shapes)?;
    crate::io::files::write_csv(&b, &curves)?;
    Ok(Computed {
        tables: vec![a, b],
        batch: None,
    })
}

fn plot(ctx: &Context) -> Result<Vec<PathBuf>> {
    let shapes: Vec<ShapeRow> = ctx.read("fig12")?;
    let curves: Vec<CurveRow> = ctx.read("fig12_curves")?;
    ctx.draw("fig12", &Fig12 { shapes, curves })
}

struct Fig12 {
    shapes: Vec<ShapeRow>,
    curves: Vec<CurveRow>,
}

impl Figure for Fig12 {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let a_max = 0.37;
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "Fig. 12: the {} catalogue shapes in the β–A plane",
                    self.shapes.len()
                ),
                plot::text(20),
            )
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..a_max, (0.15f64..8.0).log_scale())
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("asphericity A")
            .y_desc("reduced aspect ratio β = ac/b²")
            .label_style(plot::text(16))
            .axis_desc_style(plot::text(18))
            .light_line_style(WHITE)
            .draw()
            .map_err(err)?;
        for (k, (name, dash)) in [
            ("oblate, eq. (9)", 0u32),
            ("prolate, eq. (10)", 8),
            ("p = 2", 4),
        ]
        .into_iter()
        .enumerate()
        {
            let mut pts: Vec<(f64, f64)> = self
                .curves
                .iter()
                .filter(|c| c.curve == name && c.asphericity <= a_max)
                .map(|c| (c.asphericity, c.beta))
                .collect();
            pts.sort_by(|a, b| a.1.total_cmp(&b.1));
            // black solid, grey dashed, black dotted: told apart in the legend as well
            let col = if k == 1 {
                RGBColor(110, 110, 110)
            } else {
                plot::color(6)
            };
            let style = col.stroke_width(2);
            if dash == 0 {
                chart
                    .draw_series(LineSeries::new(pts, style))
                    .map_err(err)?
            } else {
                chart
                    .draw_series(DashedLineSeries::new(
                        pts,
                        dash,
                        if k == 2 { 3 } else { dash },
                        style,
                    ))
                    .map_err(err)?
            }
            .label(format!(
                "{name}{}",
                if k < 2 { "  (A = 1 − eq.)" } else { "" }
            ))
            .legend(move |(x, y)| {
                let seg: Vec<(i32, i32)> = match k {
                    0 => vec![(x, y), (x + 24, y)],
                    1 => vec![(x, y), (x + 9, y)],
                    _ => vec![(x, y), (x + 3, y)],
                };
                PathElement::new(seg, style)
            });
        }
        style::draw_families(
            &mut chart,
            &self.shapes,
            |s| Family::from_key(&s.family),
            |s| (s.asphericity, s.beta),
            5.0,
        )?;
        plot::legend(&mut chart, SeriesLabelPosition::LowerRight, 13)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 1 − eq. (9) and 1 − eq. (10) are the asphericity of spheroids: they agree with 𝒜 from
    /// the quadrature surface area (1e-10 accurate), so the paper's formulas give 1 − 𝒜.
    #[test]
    fn bounds_are_one_minus_the_papers_equations() {
        for w in [0.2, 0.3, 0.5, 0.8, 0.95] {
            let s = Shape::new(1.0, [w, 1.0, 1.0]).unwrap();
            let a = oblate_asphericity(s.beta());
            assert!(
                (a - s.asphericity()).abs() < 1e-9,
                "oblate {w}: {a} vs {}",
                s.asphericity()
            );
        }
        for w in [1.05, 1.5, 3.0, 7.3] {
            let s = Shape::new(1.0, [1.0, 1.0, w]).unwrap();
            let a = prolate_asphericity(s.beta());
            assert!(
                (a - s.asphericity()).abs() < 1e-9,
                "prolate {w}: {a} vs {}",
                s.asphericity()
            );
        }
    }
}
