//! Fig. 7: φ_J depends on β as well as on 𝒜 (Protocol 1). (a) φ_J against β along curves of
//! fixed asphericity: ellipsoids at 𝒜 = 0.10, 0.15, 0.20, 0.25 and the p = 0.75 and 0.85
//! superellipsoids (se0.75, se0.85) at 𝒜 = 0.15 (`catalogue::fig7_curves`); (b) φ_J over the
//! (𝒜, β) plane from every packing of a shape without cube-like p > 1, interpolated linearly on
//! the Delaunay triangulation of the shapes' (𝒜, ln β) and drawn as filled levels, with β = 1
//! dashed.

use super::style;
use crate::pipeline::catalogue::{self, Entry, FIG7_POINTS_PAPER, FIG7_POINTS_QUICK};
use crate::pipeline::scale::Scale;
use crate::pipeline::stage::{Computed, Context, Stage};
use crate::pipeline::survey::{self, PackingRow, ShapeMean};
use crate::plot::{self, err, Figure};
use anyhow::{bail, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::PathBuf;

pub fn stage() -> Stage {
    Stage {
        name: "fig7",
        title: "phi_J versus beta at fixed asphericity, and over the (A, beta) plane (Protocol 1)",
        seed: survey::SEED,
        compute,
        plot,
    }
}

/// Values of β per curve at a scale.
fn points(scale: Scale) -> usize {
    match scale {
        Scale::Smoke => 3,
        Scale::Quick => FIG7_POINTS_QUICK,
        Scale::Paper => FIG7_POINTS_PAPER,
    }
}

/// The curves' shapes, then the scale's catalogue shapes with p ≤ 1 (panel b), without repeats.
fn entries(scale: Scale) -> Vec<Entry> {
    let mut out: Vec<Entry> = Vec::new();
    let curves = catalogue::fig7_curves(points(scale));
    let survey = catalogue::at(scale).into_iter().filter(|e| e.p <= 1.0);
    for e in curves.into_iter().flat_map(|c| c.entries).chain(survey) {
        if !out.iter().any(|o| (o.p, o.w1, o.w2) == (e.p, e.w1, e.w2)) {
            out.push(e);
        }
    }
    out
}

fn compute(ctx: &Context) -> Result<Computed> {
    survey::compute_table(ctx, "fig7", &entries(ctx.scale))
}

fn plot(ctx: &Context) -> Result<Vec<PathBuf>> {
    let rows = survey::read_table(ctx, "fig7")?;
    ctx.draw("fig7", &Fig7 { rows })
}

/// One curve of panel (a), found in the table by its exponent and asphericity.
pub struct Curve {
    pub label: String,
    pub p: f64,
    pub asphericity: f64,
    /// Shapes along the curve, by increasing β.
    pub means: Vec<ShapeMean>,
}

/// The curves of panel (a) among `rows` (shapes of exponent p within 1e-8 of the curve's 𝒜;
/// the solver puts them within 1e-9).
pub fn curves(rows: &[PackingRow]) -> Vec<Curve> {
    let means = survey::by_shape(rows);
    catalogue::fig7_targets()
        .into_iter()
        .map(|(p, a)| {
            let mut on: Vec<ShapeMean> = means
                .iter()
                .filter(|m| m.p == p && (m.asphericity - a).abs() < 1e-8)
                .cloned()
                .collect();
            on.sort_by(|x, y| x.beta.total_cmp(&y.beta));
            let label = if p == 1.0 {
                format!("ellipsoids, A = {a:.2}")
            } else {
                format!("se{p}, A = {a:.2}")
            };
            Curve {
                label,
                p,
                asphericity: a,
                means: on,
            }
        })
        .collect()
}

/// The least-squares parabola φ = c₀ + c₁ x + c₂ x² in x = ln β through a curve's means, and
/// the β of its vertex, exp(−c₁ / 2c₂); `None` with fewer than three shapes.
pub fn parabola(curve: &Curve) -> Option<([f64; 3], f64)> {
    let pts: Vec<(f64, f64)> = curve.means.iter().map(|m| (m.beta.ln(), m.phi.0)).collect();
    if pts.len() < 3 {
        return None;
    }
    let mut a = nalgebra::Matrix3::zeros();
    let mut b = nalgebra::Vector3::zeros();
    for &(x, y) in &pts {
        let v = nalgebra::Vector3::new(1.0, x, x * x);
        a += v * v.transpose();
        b += v * y;
    }
    let c = a.lu().solve(&b)?;
    Some(([c[0], c[1], c[2]], (-c[1] / (2.0 * c[2])).exp()))
}

/// φ_J linearly interpolated over the triangulated (𝒜, ln β) points.
struct Surface {
    /// (𝒜, ln β, φ̄_J) per shape.
    pts: Vec<[f64; 3]>,
    triangles: Vec<[usize; 3]>,
    /// Scales that make the two coordinates comparable for the triangulation.
    scale: [f64; 2],
}

impl Surface {
    fn new(means: &[ShapeMean]) -> Result<Surface> {
        let pts: Vec<[f64; 3]> = means
            .iter()
            .map(|m| [m.asphericity, m.beta.ln(), m.phi.0])
            .collect();
        let span = |k: usize| {
            let (lo, hi) = pts
                .iter()
                .fold((f64::MAX, f64::MIN), |(l, h), p| (l.min(p[k]), h.max(p[k])));
            (hi - lo).max(1e-12)
        };
        let scale = [1.0 / span(0), 1.0 / span(1)];
        let input: Vec<delaunator::Point> = pts
            .iter()
            .map(|p| delaunator::Point {
                x: p[0] * scale[0],
                y: p[1] * scale[1],
            })
            .collect();
        let t = delaunator::triangulate(&input);
        if t.triangles.is_empty() {
            bail!(
                "fig7: {} shapes, all on one line in (A, ln beta): no surface to draw",
                pts.len()
            );
        }
        let triangles = t
            .triangles
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        Ok(Surface {
            pts,
            triangles,
            scale,
        })
    }

    /// φ_J at (𝒜, ln β), or `None` outside the points' convex hull.
    fn at(&self, a: f64, lnb: f64) -> Option<f64> {
        let q = [a * self.scale[0], lnb * self.scale[1]];
        let xy = |k: usize| {
            [
                self.pts[k][0] * self.scale[0],
                self.pts[k][1] * self.scale[1],
            ]
        };
        for t in &self.triangles {
            let [p0, p1, p2] = [xy(t[0]), xy(t[1]), xy(t[2])];
            let det = (p1[1] - p2[1]) * (p0[0] - p2[0]) + (p2[0] - p1[0]) * (p0[1] - p2[1]);
            let l0 = ((p1[1] - p2[1]) * (q[0] - p2[0]) + (p2[0] - p1[0]) * (q[1] - p2[1])) / det;
            let l1 = ((p2[1] - p0[1]) * (q[0] - p2[0]) + (p0[0] - p2[0]) * (q[1] - p2[1])) / det;
            let l2 = 1.0 - l0 - l1;
            let tol = -1e-12;
            if l0 >= tol && l1 >= tol && l2 >= tol {
                return Some(
                    l0 * self.pts[t[0]][2] + l1 * self.pts[t[1]][2] + l2 * self.pts[t[2]][2],
                );
            }
        }
        None
    }
}

/// Width in φ_J of one filled level of panel (b).
const LEVEL: f64 = 0.01;

struct Fig7 {
    rows: Vec<PackingRow>,
}

impl Figure for Fig7 {
    fn size(&self) -> (u32, u32) {
        (1600, 700)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let title = format!(
            "Fig. 7: phi_J vs beta and A ({})",
            style::scale_note(&self.rows)
        );
        let root = root.titled(&title, plot::text(20)).map_err(err)?;
        let panels = root.split_evenly((1, 2));
        let means = survey::by_shape(&self.rows);
        let (b_lo, b_hi) = means
            .iter()
            .fold((1.0f64, 1.0f64), |(l, h), m| (l.min(m.beta), h.max(m.beta)));
        // β on a log axis, drawn as log10 β with labels 10^v (plotters labels log axes only at
        // powers of ten)
        let lb = |b: f64| b.log10();
        let beta_range = lb(b_lo / 1.1)..lb(b_hi * 1.1);
        let beta_label = |v: &f64| format!("{:.2}", 10f64.powf(*v));

        // (a) φ_J(β) at fixed 𝒜
        let curves = curves(&self.rows);
        let on_curves: Vec<&ShapeMean> = curves.iter().flat_map(|c| &c.means).collect();
        let (y_lo, y_hi) = on_curves.iter().fold((1.0f64, 0.0f64), |(l, h), m| {
            (l.min(m.phi.0 - m.phi.1), h.max(m.phi.0 + m.phi.1))
        });
        let pad = 0.1 * (y_hi - y_lo).max(0.01);
        let mut chart = ChartBuilder::on(&panels[0])
            .caption("(a) phi_J along curves of fixed A", plot::text(18))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(beta_range.clone(), (y_lo - pad)..(y_hi + pad))
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("reduced aspect ratio beta")
            .y_desc("phi_J")
            .x_labels(8)
            .x_label_formatter(&beta_label)
            .label_style(plot::text(16))
            .axis_desc_style(plot::text(18))
            .light_line_style(WHITE)
            .draw()
            .map_err(err)?;
        for (k, c) in curves.iter().enumerate() {
            let col = plot::color(k);
            let pts: Vec<(f64, f64)> = c.means.iter().map(|m| (lb(m.beta), m.phi.0)).collect();
            chart
                .draw_series(c.means.iter().filter(|m| m.seeds > 1).map(|m| {
                    style::error_bar(lb(m.beta), m.phi.0 - m.phi.1, m.phi.0 + m.phi.1, col)
                }))
                .map_err(err)?;
            chart
                .draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))
                .map_err(err)?
                .label(c.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2))
                });
            let filled = c.p == 1.0;
            chart
                .draw_series(pts.iter().map(|&p| {
                    let style = if filled {
                        col.filled()
                    } else {
                        col.stroke_width(2)
                    };
                    Circle::new(p, style::MARKER_SIZE as i32, style)
                }))
                .map_err(err)?;
        }
        style::dashed(
            &mut chart,
            vec![(0.0, y_lo - pad), (0.0, y_hi + pad)],
            BLACK,
            6,
        )?;
        plot::legend(&mut chart, SeriesLabelPosition::LowerMiddle, 14)?;

        // (b) φ_J over (𝒜, β)
        let surface = Surface::new(&means)?;
        let a_max = means.iter().map(|m| m.asphericity).fold(0.0, f64::max) * 1.05;
        let (phi_lo, phi_hi) = means.iter().fold((1.0f64, 0.0f64), |(l, h), m| {
            (l.min(m.phi.0), h.max(m.phi.0))
        });
        let (lev_lo, lev_hi) = ((phi_lo / LEVEL).floor(), (phi_hi / LEVEL).ceil());
        let levels = (lev_hi - lev_lo).max(1.0);
        let color = |phi: f64| {
            let k = ((phi / LEVEL).floor() - lev_lo).clamp(0.0, levels - 1.0);
            let c = ViridisRGB::get_color((k + 0.5) / levels);
            RGBColor(c.0, c.1, c.2)
        };
        let (bar, map) = panels[1].split_horizontally(panels[1].dim_in_pixel().0 - 130);
        let mut chart = ChartBuilder::on(&bar)
            .caption("(b) phi_J over (A, beta)", plot::text(18))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..a_max, beta_range.clone())
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("asphericity A")
            .y_desc("reduced aspect ratio beta")
            .y_labels(8)
            .y_label_formatter(&beta_label)
            .label_style(plot::text(16))
            .axis_desc_style(plot::text(18))
            .light_line_style(WHITE)
            .draw()
            .map_err(err)?;
        let (nx, ny) = (160, 160);
        let ln10 = std::f64::consts::LN_10;
        let (ln_lo, ln_hi) = (beta_range.start * ln10, beta_range.end * ln10);
        let mut cells = Vec::new();
        for i in 0..nx {
            for j in 0..ny {
                let (a0, a1) = (
                    a_max * i as f64 / nx as f64,
                    a_max * (i + 1) as f64 / nx as f64,
                );
                let l0 = ln_lo + (ln_hi - ln_lo) * j as f64 / ny as f64;
                let l1 = ln_lo + (ln_hi - ln_lo) * (j + 1) as f64 / ny as f64;
                if let Some(phi) = surface.at(0.5 * (a0 + a1), 0.5 * (l0 + l1)) {
                    cells.push(Rectangle::new(
                        [(a0, l0 / ln10), (a1, l1 / ln10)],
                        color(phi).filled(),
                    ));
                }
            }
        }
        chart.draw_series(cells).map_err(err)?;
        chart
            .draw_series(
                means
                    .iter()
                    .map(|m| Circle::new((m.asphericity, lb(m.beta)), 2, BLACK.filled())),
            )
            .map_err(err)?;
        style::dashed(&mut chart, vec![(0.0, 0.0), (a_max, 0.0)], BLACK, 8)?;
        // colour bar: one box per level
        let mut key = ChartBuilder::on(&map)
            .margin_top(60)
            .margin_bottom(65)
            .margin_right(10)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..1.0, (lev_lo * LEVEL)..(lev_hi * LEVEL))
            .map_err(err)?;
        key.configure_mesh()
            .disable_x_axis()
            .disable_x_mesh()
            .disable_y_mesh()
            .y_desc("phi_J")
            .y_label_formatter(&|v| format!("{v:.2}"))
            .label_style(plot::text(14))
            .axis_desc_style(plot::text(16))
            .draw()
            .map_err(err)?;
        key.draw_series((0..levels as usize).map(|k| {
            let lo = (lev_lo + k as f64) * LEVEL;
            Rectangle::new(
                [(0.0, lo), (1.0, lo + LEVEL)],
                color(lo + 0.5 * LEVEL).filled(),
            )
        }))
        .map_err(err)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The parabola's vertex of points on φ = 0.7 − 0.02 (ln β − ln 1.3)² is β = 1.3.
    #[test]
    fn parabola_finds_the_vertex() {
        let means = [0.5f64, 0.8, 1.0, 1.6, 2.5]
            .iter()
            .map(|&b| ShapeMean {
                family: catalogue::Family::GeneralEllipsoid,
                p: 1.0,
                w1: 1.0,
                w2: 1.0,
                asphericity: 0.1,
                beta: b,
                dof: 6,
                seeds: 1,
                phi: (0.7 - 0.02 * (b.ln() - 1.3f64.ln()).powi(2), 0.0),
                z: (10.0, 0.0),
            })
            .collect();
        let c = Curve {
            label: String::new(),
            p: 1.0,
            asphericity: 0.1,
            means,
        };
        let (coef, vertex) = parabola(&c).unwrap();
        assert!((coef[2] + 0.02).abs() < 1e-12, "{coef:?}");
        assert!((vertex - 1.3).abs() < 1e-10, "{vertex}");
    }

    /// Linear interpolation on the triangulation reproduces a plane exactly and is `None`
    /// outside the hull.
    #[test]
    fn surface_interpolates_planes() {
        let means: Vec<ShapeMean> = [(0.0, 0.5), (0.3, 0.5), (0.0, 2.0), (0.3, 2.0), (0.1, 1.0)]
            .iter()
            .map(|&(a, b): &(f64, f64)| ShapeMean {
                family: catalogue::Family::GeneralEllipsoid,
                p: 1.0,
                w1: 1.0,
                w2: 1.0,
                asphericity: a,
                beta: b,
                dof: 6,
                seeds: 1,
                phi: (0.6 + 0.2 * a - 0.05 * b.ln(), 0.0),
                z: (10.0, 0.0),
            })
            .collect();
        let s = Surface::new(&means).unwrap();
        let v = s.at(0.2, 1.2f64.ln()).unwrap();
        assert!((v - (0.6 + 0.04 - 0.05 * 1.2f64.ln())).abs() < 1e-12, "{v}");
        assert!(s.at(0.5, 0.0).is_none());
    }
}
