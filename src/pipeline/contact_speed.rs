//! Error against cost of one pair solve, for each method and tolerance setting: the chart behind
//! the default `SolverSettings` (`figures/contact_speed_accuracy.png`).
//!
//! Settings form one family indexed by a tolerance t: `gap_tol = t`, `step_tol = √t` (a Newton
//! step of size s leaves an error ~s² in position and less in η), t from 1e-2 to 1e-14; the
//! default is t = 1e-12. For each family of shapes, 256 pairs near contact (η uniform in
//! [0.9, 1.0]) are solved cold and warm (after a move of 1e-4 of the size and a rotation of 1e-4
//! rad), on one thread; cost is the mean wall time per solve over repeated passes. Error is the
//! relative error of η and the error of the normal against a reference solved by a different
//! method at t = 1e-15 (the closed form for spheres).

use crate::contact::{contact_with, Method, SolverSettings, WarmStart};
use crate::geometry::{random_orientation, random_unit_vector, Pose, Shape};
use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::time::Instant;

/// One measured point of the chart.
#[derive(Clone, Debug, Serialize)]
pub struct Point {
    pub family: String,
    pub method: &'static str,
    pub start: &'static str,
    pub tolerance: f64,
    pub is_default: bool,
    /// Mean wall time per solve, nanoseconds.
    pub ns_per_solve: f64,
    pub mean_iterations: f64,
    /// Largest relative error of η over the pairs.
    pub eta_error_max: f64,
    /// Median relative error of η.
    pub eta_error_median: f64,
    /// Largest |n − n_ref|.
    pub normal_error_max: f64,
    /// Solves that returned an error (counted, not timed as successes).
    pub failures: usize,
}

struct Pair {
    pi: Pose,
    pj: Pose,
    warm: Option<WarmStart>,
    eta_ref: f64,
    n_ref: Vector3<f64>,
}

fn settings(t: f64) -> SolverSettings {
    SolverSettings {
        gap_tol: t,
        step_tol: t.sqrt(),
        ..SolverSettings::default()
    }
}

fn reference_method(shape: &Shape, m: Method) -> Method {
    if shape.is_sphere() {
        Method::Sphere
    } else if m == Method::Support {
        Method::Primal
    } else {
        Method::Support
    }
}

fn pairs(shape: &Shape, m: Method, n: usize, seed: u64) -> Vec<Pair> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let tight = settings(1e-15);
    let rm = reference_method(shape, m);
    let mut out = vec![];
    while out.len() < n {
        let pj = Pose::new(Vector3::zeros(), random_orientation(&mut rng));
        let dir = random_unit_vector(&mut rng);
        let qi = random_orientation(&mut rng);
        let Ok(c0) = contact_with(rm, shape, &Pose::new(dir, qi), shape, &pj, &tight, None) else {
            continue;
        };
        let pi0 = Pose::new(dir * (rng.random_range(0.9..1.0) / c0.eta), qi);
        let Ok(first) = contact_with(m, shape, &pi0, shape, &pj, &SolverSettings::default(), None)
        else {
            continue;
        };
        let size = shape.bounding_radius();
        let pi = pi0
            .translated(&(random_unit_vector(&mut rng) * (1e-4 * size)))
            .rotated(&(random_unit_vector(&mut rng) * 1e-4));
        let Ok(r) = contact_with(rm, shape, &pi, shape, &pj, &tight, None) else {
            continue;
        };
        out.push(Pair {
            pi,
            pj,
            warm: Some(first.warm_start(&pj.center)),
            eta_ref: r.eta,
            n_ref: r.normal,
        });
    }
    out
}

fn measure(
    family: &str,
    shape: &Shape,
    m: Method,
    ps: &[Pair],
    start: &'static str,
    t: f64,
) -> Point {
    let st = settings(t);
    let warm = |p: &Pair| if start == "warm" { p.warm } else { None };
    // accuracy pass
    let mut errs = vec![];
    let (mut nerr, mut its, mut failures) = (0.0f64, 0u64, 0usize);
    for p in ps {
        match contact_with(m, shape, &p.pi, shape, &p.pj, &st, warm(p).as_ref()) {
            Ok(c) => {
                errs.push((c.eta - p.eta_ref).abs() / p.eta_ref);
                nerr = nerr.max((c.normal - p.n_ref).norm());
                its += c.diagnostics.iterations as u64;
            }
            Err(_) => failures += 1,
        }
    }
    errs.sort_by(f64::total_cmp);
    // timing: repeat passes until ~50 ms
    let mut passes = 0u32;
    let t0 = Instant::now();
    let mut sink = 0.0;
    while passes < 3 || t0.elapsed().as_secs_f64() < 0.05 {
        for p in ps {
            if let Ok(c) = contact_with(m, shape, &p.pi, shape, &p.pj, &st, warm(p).as_ref()) {
                sink += c.eta;
            }
        }
        passes += 1;
    }
    std::hint::black_box(sink);
    let ns = t0.elapsed().as_secs_f64() * 1e9 / (passes as f64 * ps.len() as f64);
    Point {
        family: family.to_string(),
        method: m.name(),
        start,
        tolerance: t,
        is_default: t == SolverSettings::default().gap_tol,
        ns_per_solve: ns,
        mean_iterations: its as f64 / (ps.len() - failures).max(1) as f64,
        eta_error_max: errs.last().copied().unwrap_or(f64::NAN),
        eta_error_median: errs.get(errs.len() / 2).copied().unwrap_or(f64::NAN),
        normal_error_max: nerr,
        failures,
    }
}

/// The families and methods charted.
pub fn families() -> Vec<(&'static str, Shape, Vec<Method>)> {
    let s = |p, ax| Shape::new(p, ax).expect("valid benchmark shape");
    vec![
        (
            "sphere",
            s(1.0, [1.0; 3]),
            vec![
                Method::Sphere,
                Method::PerramWertheim,
                Method::Primal,
                Method::Support,
            ],
        ),
        (
            "ellipsoid (1, 0.8, 1.25)",
            s(1.0, [0.8, 1.0, 1.25]),
            vec![Method::PerramWertheim, Method::Primal, Method::Support],
        ),
        (
            "superball p = 1.5",
            s(1.5, [1.0; 3]),
            vec![Method::Primal, Method::Support],
        ),
        (
            "p = 0.75 (0.7, 1, 1.4)",
            s(0.75, [0.7, 1.0, 1.4]),
            vec![Method::Support, Method::Primal],
        ),
        (
            "elongated p = 1.5, w = 3",
            s(1.5, [1.0, 1.0, 3.0]),
            vec![Method::Primal, Method::Support],
        ),
    ]
}

/// Tolerances of the chart.
pub const TOLERANCES: [f64; 7] = [1e-2, 1e-4, 1e-6, 1e-8, 1e-10, 1e-12, 1e-14];

/// Measures every (family, method, start, tolerance) on the current thread.
pub fn run(pairs_per_family: usize) -> Vec<Point> {
    let mut out = vec![];
    for (k, (name, shape, methods)) in families().into_iter().enumerate() {
        for &m in &methods {
            let ps = pairs(&shape, m, pairs_per_family, 1000 + k as u64);
            for start in ["cold", "warm"] {
                let ts: &[f64] = if m == Method::Sphere {
                    &[1e-12]
                } else {
                    &TOLERANCES
                };
                for &t in ts {
                    out.push(measure(name, &shape, m, &ps, start, t));
                }
            }
        }
    }
    out
}

/// The figure: error of η (and of n) against cost, one line per method through its tolerances,
/// one panel per start (cold, warm); the default settings ringed.
pub struct SpeedFigure<'a> {
    pub points: &'a [Point],
}

impl crate::plot::Figure for SpeedFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (1500, 680)
    }
    fn draw<DB: plotters::prelude::DrawingBackend>(
        &self,
        root: &plotters::prelude::DrawingArea<DB, plotters::coord::Shift>,
    ) -> anyhow::Result<()>
    where
        DB::ErrorType: 'static,
    {
        use crate::plot::{color, err, text};
        use plotters::prelude::*;
        let (top, body) = root.split_vertically(50);
        top.titled("Contact solver: error against cost per pair (one thread; tolerance t = gap_tol, step_tol = √t)", text(22))
            .map_err(err)?;
        let panels = body.split_evenly((1, 2));
        let fams: Vec<String> = {
            let mut f: Vec<String> = vec![];
            for p in self.points {
                if !f.contains(&p.family) {
                    f.push(p.family.clone());
                }
            }
            f
        };
        let methods = ["sphere", "perram_wertheim", "primal", "support"];
        let xmax = self
            .points
            .iter()
            .map(|p| p.ns_per_solve)
            .fold(10.0, f64::max)
            * 1.5;
        for (k, start) in ["cold", "warm"].iter().enumerate() {
            let mut chart = ChartBuilder::on(&panels[k])
                .caption(
                    format!("({}) {start} start  (● primal/closed form, ✕ Perram–Wertheim, ▲ support; ◯ default)", ["a", "b"][k]),
                    text(17),
                )
                .margin(14)
                .x_label_area_size(45)
                .y_label_area_size(70)
                .build_cartesian_2d((10.0f64..xmax).log_scale(), (1e-17f64..1.0).log_scale())
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("wall time per pair solve (ns)")
                .y_desc("max relative error of η")
                .y_label_formatter(&|y| format!("{y:.0e}"))
                .label_style(text(15))
                .axis_desc_style(text(17))
                .draw()
                .map_err(err)?;
            for (fi, fam) in fams.iter().enumerate() {
                for (mi, m) in methods.iter().enumerate() {
                    let mut pts: Vec<&Point> = self
                        .points
                        .iter()
                        .filter(|p| &p.family == fam && p.method == *m && p.start == *start)
                        .collect();
                    if pts.is_empty() {
                        continue;
                    }
                    pts.sort_by(|a, b| b.tolerance.total_cmp(&a.tolerance));
                    let c = color(fi);
                    let xy: Vec<(f64, f64)> = pts
                        .iter()
                        .map(|p| (p.ns_per_solve, p.eta_error_max.max(1.1e-17)))
                        .collect();
                    let style = ShapeStyle {
                        color: c.to_rgba(),
                        filled: false,
                        stroke_width: if mi == 2 || mi == 1 { 2 } else { 1 },
                    };
                    let series = chart
                        .draw_series(LineSeries::new(xy.clone(), style))
                        .map_err(err)?;
                    if k == 0 {
                        let glyph = ["●", "✕", "●", "▲"][mi];
                        series
                            .label(format!("{fam}: {m} {glyph}"))
                            .legend(move |(x, y)| {
                                PathElement::new([(x, y), (x + 20, y)], c.stroke_width(2))
                            });
                    }
                    chart
                        .draw_series(xy.iter().map(|&(x, y)| -> DynElement<DB, (f64, f64)> {
                            match mi {
                                0 => Circle::new((x, y), 4, c.filled()).into_dyn(),
                                1 => Cross::new((x, y), 5, c).into_dyn(),
                                2 => Circle::new((x, y), 4, c.filled()).into_dyn(),
                                _ => TriangleMarker::new((x, y), 5, c).into_dyn(),
                            }
                        }))
                        .map_err(err)?;
                    if let Some(d) = pts.iter().find(|p| p.is_default) {
                        chart
                            .draw_series([Circle::new(
                                (d.ns_per_solve, d.eta_error_max.max(1.1e-17)),
                                9,
                                ShapeStyle::from(&BLACK).stroke_width(2),
                            )])
                            .map_err(err)?;
                    }
                }
            }
            if k == 0 {
                crate::plot::legend(&mut chart, SeriesLabelPosition::UpperLeft, 12)?;
            }
        }
        Ok(())
    }
}

/// Measures the chart (on the current thread), writes `contact_speed_accuracy.csv` to `data_dir`
/// and the figure to `fig_dir`.
pub fn run_and_save(
    pairs_per_family: usize,
    data_dir: &std::path::Path,
    fig_dir: &std::path::Path,
) -> anyhow::Result<Vec<Point>> {
    let points = run(pairs_per_family);
    crate::io::files::write_csv(&data_dir.join("contact_speed_accuracy.csv"), &points)?;
    crate::plot::save(
        &SpeedFigure { points: &points },
        fig_dir,
        "contact_speed_accuracy",
    )?;
    Ok(points)
}
