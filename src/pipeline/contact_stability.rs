//! Stability sweep of the contact solver: where does it converge, how fast, how accurately?
//!
//! Cases cover every p of the paper and beyond (0.6 … 4), aspect ratios 1/20 … 20 (prolate,
//! oblate, triaxial), random orientations and separations from deep overlap (η = 0.5) to far
//! apart (η = 2), and the hard cases: flat faces meeting face to face (aligned and slightly
//! tilted), tip to face, edge to edge, nearly touching (|1 − η| down to 1e-12), one centre inside
//! the other (η ≤ 0.35), and a tiny particle against a large one. Each case is solved cold, then
//! perturbed slightly and solved warm from the cold solution.
//!
//! Error measures: the certified gap (a rigorous bound on the relative error of η), the
//! disagreement with the other general formulation solved independently, and for warm starts the
//! disagreement with a cold solve of the same perturbed pair. A *silent failure* is a returned
//! contact that the cross-checks contradict; it must never happen (`silent_failures`).

use crate::contact::{contact, contact_with, Contact, Method, SolverSettings};
use crate::geometry::{random_orientation, random_unit_vector, Pose, Shape};
use nalgebra::{UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;
use std::f64::consts::FRAC_PI_4;

/// Which part of the sweep to run.
#[derive(Clone, Debug)]
pub struct SweepConfig {
    pub ps: Vec<f64>,
    /// Aspect ratios w ≥ 1; each gives a prolate (1, 1, w), an oblate (1, 1, 1/w) and a triaxial
    /// (w^{-1/2}, 1, w^{1/2}) shape (w = 1: the superball).
    pub aspects: Vec<f64>,
    /// Random orientations per shape and target η.
    pub orientations: usize,
    pub seed: u64,
}

impl SweepConfig {
    /// The full sweep behind `figures/contact_stability.png`.
    pub fn full() -> Self {
        SweepConfig {
            ps: vec![0.6, 0.75, 0.85, 1.0, 1.25, 1.5, 2.0, 3.0, 4.0],
            aspects: vec![1.0, 2.0, 4.0, 8.0, 20.0],
            orientations: 24,
            seed: 20191111,
        }
    }
    /// A reduced sweep for the test suite (same case kinds, fewer shapes and orientations).
    pub fn reduced() -> Self {
        SweepConfig {
            ps: vec![0.6, 0.85, 1.0, 1.5, 4.0],
            aspects: vec![1.0, 8.0],
            orientations: 3,
            seed: 7,
        }
    }
}

/// One posed pair to solve.
#[derive(Clone, Debug)]
struct Case {
    kind: &'static str,
    shape_i: Shape,
    shape_j: Shape,
    pose_i: Pose,
    pose_j: Pose,
    target_eta: f64,
    seed: u64,
}

/// Outcome of one solve.
#[derive(Clone, Debug, Serialize)]
pub struct StabilityRow {
    pub p: f64,
    pub kind: &'static str,
    pub aspect: f64,
    pub size_ratio: f64,
    pub target_eta: f64,
    pub start: &'static str,
    pub ok: bool,
    pub method: String,
    pub fallbacks: u32,
    pub iterations: u32,
    pub eta: f64,
    /// Certified relative error bound of η.
    pub gap: f64,
    /// The tolerance the gap was tested against (gap_tol or the rounding floor).
    pub tolerance: f64,
    /// |η − η_other| / η against the other formulation (NaN if it did not converge).
    pub cross_error: f64,
    /// For warm starts: |η_warm − η_cold| / η on the same perturbed pair (NaN for cold).
    pub warm_error: f64,
    pub error: String,
    /// For failures and fallbacks: the pair as a `superjam contact` input line, to reproduce it.
    pub input: String,
}

/// A pair as one JSON line of `superjam contact` input.
pub fn input_line(si: &Shape, pi: &Pose, sj: &Shape, pj: &Pose) -> String {
    serde_json::json!({
        "shape": si.spec(),
        "shape_j": sj.spec(),
        "i": {"center": <[f64; 3]>::from(pi.center), "quat_wxyz": pi.wxyz()},
        "j": {"center": <[f64; 3]>::from(pj.center), "quat_wxyz": pj.wxyz()},
    })
    .to_string()
}

fn aspect(s: &Shape) -> f64 {
    let a = s.sorted_axes();
    a[2] / a[0]
}

fn shapes_for(p: f64, w: f64) -> Vec<Shape> {
    let mut out = vec![];
    let mut push = |ax: [f64; 3]| {
        if let Ok(s) = Shape::new(p, ax) {
            if !out.contains(&s) {
                out.push(s);
            }
        }
    };
    push([1.0, 1.0, w]);
    push([1.0, 1.0, 1.0 / w]);
    push([1.0 / w.sqrt(), 1.0, w.sqrt()]);
    out
}

/// Places i along `dir` from j at the distance that gives η = target (η is 1-homogeneous in the
/// separation at fixed orientations, so one solve at unit separation fixes the scale).
fn place(
    shape_i: &Shape,
    qi: UnitQuaternion<f64>,
    shape_j: &Shape,
    qj: UnitQuaternion<f64>,
    dir: Vector3<f64>,
    target: f64,
) -> (Pose, Pose) {
    let pj = Pose::new(Vector3::new(0.3, -0.2, 0.1), qj);
    let probe = Pose::new(pj.center + dir, qi);
    let scale = contact(
        shape_i,
        &probe,
        shape_j,
        &pj,
        &SolverSettings::default(),
        None,
    )
    .map(|c| target / c.eta)
    .unwrap_or(1.0);
    (Pose::new(pj.center + dir * scale, qi), pj)
}

fn cases(cfg: &SweepConfig) -> Vec<Case> {
    let mut out = vec![];
    let mut seed = cfg.seed;
    let mut next = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        seed
    };
    let random_etas = [0.5, 0.7, 0.9, 0.99, 1.2, 1.5, 2.0];
    for &p in &cfg.ps {
        for &w in &cfg.aspects {
            for shape in shapes_for(p, w) {
                let axes = shape.axes();
                let long = axes.imax();
                let short = axes.imin();
                for k in 0..cfg.orientations {
                    let s = next();
                    let mut rng = ChaCha8Rng::seed_from_u64(s);
                    let add = |kind,
                               si: Shape,
                               sj: Shape,
                               qi,
                               qj,
                               dir: Vector3<f64>,
                               eta: f64,
                               out: &mut Vec<Case>| {
                        let (pose_i, pose_j) = place(&si, qi, &sj, qj, dir, eta);
                        out.push(Case {
                            kind,
                            shape_i: si,
                            shape_j: sj,
                            pose_i,
                            pose_j,
                            target_eta: eta,
                            seed: s,
                        });
                    };
                    for &eta in &random_etas {
                        let (qi, qj, d) = (
                            random_orientation(&mut rng),
                            random_orientation(&mut rng),
                            random_unit_vector(&mut rng),
                        );
                        add("random", shape, shape, qi, qj, d, eta, &mut out);
                    }
                    // nearly touching, from both sides
                    let delta = [1e-4, 1e-8, 1e-12][k % 3];
                    for eta in [1.0 - delta, 1.0 + delta] {
                        let (qi, qj, d) = (
                            random_orientation(&mut rng),
                            random_orientation(&mut rng),
                            random_unit_vector(&mut rng),
                        );
                        add("nearly_touching", shape, shape, qi, qj, d, eta, &mut out);
                    }
                    // one centre inside the other
                    for eta in [0.05, 0.2, 0.35] {
                        let (qi, qj, d) = (
                            random_orientation(&mut rng),
                            random_orientation(&mut rng),
                            random_unit_vector(&mut rng),
                        );
                        add("centre_inside", shape, shape, qi, qj, d, eta, &mut out);
                    }
                    // face to face: identical orientation, separation along a body axis, j tilted
                    let q = random_orientation(&mut rng);
                    let axis = k % 3;
                    let tilt = [0.0, 1e-8, 1e-4, 1e-2][k % 4];
                    let d = q * Vector3::ith(axis, 1.0);
                    let tilt_axis = q * Vector3::ith((axis + 1) % 3, 1.0);
                    let qj = UnitQuaternion::from_scaled_axis(tilt_axis * tilt) * q;
                    for eta in [0.7, 0.99, 1.2] {
                        add("face_to_face", shape, shape, q, qj, d, eta, &mut out);
                    }
                    // tip to face: i's longest axis and j's shortest axis along the separation
                    let d = random_unit_vector(&mut rng);
                    let roll_i = UnitQuaternion::from_scaled_axis(
                        d * rng.random_range(0.0..std::f64::consts::TAU),
                    );
                    let roll_j = UnitQuaternion::from_scaled_axis(
                        d * rng.random_range(0.0..std::f64::consts::TAU),
                    );
                    let qi = roll_i
                        * UnitQuaternion::rotation_between(&Vector3::ith(long, 1.0), &-d)
                            .unwrap_or_default();
                    let qj = roll_j
                        * UnitQuaternion::rotation_between(&Vector3::ith(short, 1.0), &d)
                            .unwrap_or_default();
                    for eta in [0.7, 0.99, 1.2] {
                        add("tip_to_face", shape, shape, qi, qj, d, eta, &mut out);
                    }
                    // edge to edge: both turned 45° so that edges face each other, crossed
                    let q = random_orientation(&mut rng);
                    let (ax0, ax1) = (q * Vector3::x(), q * Vector3::y());
                    let qi = UnitQuaternion::from_scaled_axis(ax1 * FRAC_PI_4) * q;
                    let qj = UnitQuaternion::from_scaled_axis(ax0 * (2.0 * FRAC_PI_4))
                        * UnitQuaternion::from_scaled_axis(ax1 * FRAC_PI_4)
                        * q;
                    for eta in [0.7, 0.99, 1.2] {
                        add("edge_to_edge", shape, shape, qi, qj, ax0, eta, &mut out);
                    }
                    // a tiny particle against a large one
                    let ratio = [1e-2, 1e-1][k % 2];
                    let ax = shape.axes() * ratio;
                    if let Ok(small) = Shape::new(p, ax.into()) {
                        for eta in [0.5, 0.99, 1.5] {
                            let (qi, qj, d) = (
                                random_orientation(&mut rng),
                                random_orientation(&mut rng),
                                random_unit_vector(&mut rng),
                            );
                            add("tiny_vs_large", small, shape, qi, qj, d, eta, &mut out);
                        }
                    }
                }
            }
        }
    }
    out
}

fn other_method(c: &Contact) -> Method {
    match c.diagnostics.method {
        Method::Primal => Method::Support,
        _ => Method::Primal,
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn solve_case(case: &Case) -> [StabilityRow; 2] {
    let settings = SolverSettings::default();
    let mk =
        |start, res: &Result<Contact, _>, cross: f64, warm_error: f64, pi: &Pose, pj: &Pose| {
            let (ok, method, fallbacks, iterations, eta, gap, tolerance, error) = match res {
                Ok(c) => {
                    let d = c.diagnostics;
                    (
                        true,
                        d.method.name().to_string(),
                        d.fallbacks,
                        d.iterations,
                        c.eta,
                        d.gap,
                        d.tolerance,
                        String::new(),
                    )
                }
                Err(e) => (
                    false,
                    String::new(),
                    0,
                    0,
                    f64::NAN,
                    f64::NAN,
                    f64::NAN,
                    format!("{e}"),
                ),
            };
            StabilityRow {
                p: case.shape_i.p(),
                kind: case.kind,
                aspect: aspect(&case.shape_j),
                size_ratio: case.shape_i.bounding_radius() / case.shape_j.bounding_radius(),
                target_eta: case.target_eta,
                start,
                ok,
                method,
                fallbacks,
                iterations,
                eta,
                gap,
                tolerance,
                cross_error: cross,
                warm_error,
                input: if fallbacks == 0 && ok {
                    String::new()
                } else {
                    input_line(&case.shape_i, pi, &case.shape_j, pj)
                },
                error,
            }
        };
    let cross_check = |res: &Result<Contact, _>, pi: &Pose, pj: &Pose| match res {
        Ok(c) => contact_with(
            other_method(c),
            &case.shape_i,
            pi,
            &case.shape_j,
            pj,
            &settings,
            None,
        )
        .map(|o| rel(c.eta, o.eta))
        .unwrap_or(f64::NAN),
        Err(_) => f64::NAN,
    };
    let cold = contact(
        &case.shape_i,
        &case.pose_i,
        &case.shape_j,
        &case.pose_j,
        &settings,
        None,
    );
    let cold_cross = cross_check(&cold, &case.pose_i, &case.pose_j);
    // perturb: translate i by 1e-3 of the pair's size, rotate both by 1e-3 rad
    let mut rng = ChaCha8Rng::seed_from_u64(case.seed ^ 0x5eed);
    let size = case
        .shape_i
        .bounding_radius()
        .min(case.shape_j.bounding_radius());
    let pi = case
        .pose_i
        .translated(&(random_unit_vector(&mut rng) * (1e-3 * size)))
        .rotated(&(random_unit_vector(&mut rng) * 1e-3));
    let pj = case.pose_j.rotated(&(random_unit_vector(&mut rng) * 1e-3));
    let warm_start = cold
        .as_ref()
        .ok()
        .map(|c| c.warm_start(&case.pose_j.center));
    let warm = contact(
        &case.shape_i,
        &pi,
        &case.shape_j,
        &pj,
        &settings,
        warm_start.as_ref(),
    );
    let recold = contact(&case.shape_i, &pi, &case.shape_j, &pj, &settings, None);
    let warm_err = match (&warm, &recold) {
        (Ok(a), Ok(b)) => rel(a.eta, b.eta),
        _ => f64::NAN,
    };
    let warm_cross = cross_check(&warm, &pi, &pj);
    [
        mk(
            "cold",
            &cold,
            cold_cross,
            f64::NAN,
            &case.pose_i,
            &case.pose_j,
        ),
        mk("warm", &warm, warm_cross, warm_err, &pi, &pj),
    ]
}

/// Runs the sweep (in parallel; rows in a fixed order whatever the thread count).
pub fn run(cfg: &SweepConfig) -> Vec<StabilityRow> {
    let cs = cases(cfg);
    cs.par_iter().flat_map_iter(solve_case).collect()
}

/// Disagreement above which a returned contact counts as a silent failure: both formulations
/// certify η to `gap_tol` = 1e-12, so they must agree to a few times that; 1e-10 leaves room for
/// rounding in ill-conditioned cases while catching any wrong answer.
pub const SILENT_FAILURE_TOL: f64 = 1e-10;

/// Rows that returned a number the cross-checks contradict.
pub fn silent_failures(rows: &[StabilityRow]) -> Vec<&StabilityRow> {
    rows.iter()
        .filter(|r| {
            r.ok && (!r.eta.is_finite()
                || r.gap.is_nan()
                || r.gap > r.tolerance
                || r.cross_error > SILENT_FAILURE_TOL
                || r.warm_error > SILENT_FAILURE_TOL)
        })
        .collect()
}

/// Per (p, kind, start): counts, success rate, iterations and worst errors.
#[derive(Clone, Debug, Serialize)]
pub struct StabilityCell {
    pub p: f64,
    pub kind: &'static str,
    pub start: &'static str,
    pub cases: usize,
    pub failures: usize,
    pub success_rate: f64,
    pub fallbacks: usize,
    pub silent_failures: usize,
    pub iterations_median: f64,
    pub iterations_max: u32,
    pub gap_max: f64,
    pub cross_error_max: f64,
    pub cross_checked: usize,
    pub warm_error_max: f64,
}

fn max_finite(it: impl Iterator<Item = f64>) -> f64 {
    it.filter(|x| x.is_finite()).fold(0.0, f64::max)
}

pub fn summarize(rows: &[StabilityRow]) -> Vec<StabilityCell> {
    let mut keys: Vec<(f64, &'static str, &'static str)> = vec![];
    for r in rows {
        let k = (r.p, r.kind, r.start);
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    let silent = silent_failures(rows);
    keys.into_iter()
        .map(|(p, kind, start)| {
            let g: Vec<&StabilityRow> = rows
                .iter()
                .filter(|r| r.p == p && r.kind == kind && r.start == start)
                .collect();
            let mut its: Vec<u32> = g.iter().filter(|r| r.ok).map(|r| r.iterations).collect();
            its.sort_unstable();
            let failures = g.iter().filter(|r| !r.ok).count();
            StabilityCell {
                p,
                kind,
                start,
                cases: g.len(),
                failures,
                success_rate: 1.0 - failures as f64 / g.len() as f64,
                fallbacks: g.iter().filter(|r| r.fallbacks > 0).count(),
                silent_failures: silent
                    .iter()
                    .filter(|r| r.p == p && r.kind == kind && r.start == start)
                    .count(),
                iterations_median: if its.is_empty() {
                    f64::NAN
                } else {
                    its[its.len() / 2] as f64
                },
                iterations_max: its.last().copied().unwrap_or(0),
                gap_max: max_finite(g.iter().map(|r| r.gap)),
                cross_error_max: max_finite(g.iter().map(|r| r.cross_error)),
                cross_checked: g.iter().filter(|r| r.cross_error.is_finite()).count(),
                warm_error_max: max_finite(g.iter().map(|r| r.warm_error)),
            }
        })
        .collect()
}

/// Runs the sweep with a progress bar (cases per second, ETA).
pub fn run_with_progress(cfg: &SweepConfig) -> Vec<StabilityRow> {
    use indicatif::{ParallelProgressIterator, ProgressBar, ProgressStyle};
    let cs = cases(cfg);
    let bar = ProgressBar::new(cs.len() as u64).with_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} pairs, {per_sec}, ETA {eta}")
            .expect("static template")
            .progress_chars("=> "),
    );
    bar.set_message("contact stability");
    let rows = cs
        .par_iter()
        .progress_with(bar.clone())
        .flat_map_iter(solve_case)
        .collect();
    bar.finish();
    rows
}

/// Writes the summary table and the failures (with reproducible inputs) as CSV.
pub fn write_tables(
    rows: &[StabilityRow],
    summary: &[StabilityCell],
    dir: &std::path::Path,
) -> anyhow::Result<()> {
    crate::io::files::write_csv(&dir.join("contact_stability.csv"), summary)?;
    let silent = silent_failures(rows);
    let failed: Vec<&StabilityRow> = rows
        .iter()
        .filter(|r| !r.ok || silent.iter().any(|s| std::ptr::eq(*s, *r)))
        .collect();
    crate::io::files::write_csv(&dir.join("contact_stability_failures.csv"), &failed)?;
    Ok(())
}

/// The figure: iterations (cold, warm) and worst errors per p and case kind.
pub struct StabilityFigure<'a> {
    pub summary: &'a [StabilityCell],
    pub total: usize,
    pub failures: usize,
    pub silent: usize,
}

impl crate::plot::Figure for StabilityFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (1650, 620)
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
        let mut ps: Vec<f64> = self.summary.iter().map(|s| s.p).collect();
        ps.dedup();
        let kinds: Vec<&str> = {
            let mut k: Vec<&str> = vec![];
            for s in self.summary {
                if !k.contains(&s.kind) {
                    k.push(s.kind);
                }
            }
            k
        };
        let title = format!(
            "Contact solver stability: {} solves, {} failures (errors returned), {} silent failures",
            self.total, self.failures, self.silent
        );
        let (top, body) = root.split_vertically(50);
        top.titled(&title, text(24)).map_err(err)?;
        let panels = body.split_evenly((1, 3));
        let xlabel = |x: &f64| {
            let i = x.round() as usize;
            if (x - x.round()).abs() < 1e-9 && i < ps.len() {
                format!("{}", ps[i])
            } else {
                String::new()
            }
        };
        let offset = |k: usize| (k as f64 - (kinds.len() as f64 - 1.0) / 2.0) * 0.07;
        for (pi, start) in ["cold", "warm"].iter().enumerate() {
            let ymax = self
                .summary
                .iter()
                .filter(|s| s.start == *start)
                .map(|s| s.iterations_max)
                .max()
                .unwrap_or(1) as f64;
            let mut chart = ChartBuilder::on(&panels[pi])
                .caption(
                    format!(
                        "({}) {start} start: iterations (median ●, max ▲)",
                        ["a", "b"][pi]
                    ),
                    text(20),
                )
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(55)
                .build_cartesian_2d(
                    -0.5f64..(ps.len() as f64 - 0.5),
                    (0.8f64..ymax * 1.5).log_scale(),
                )
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_labels(ps.len() * 2 + 1)
                .x_label_formatter(&xlabel)
                .x_desc("p")
                .y_desc("Newton iterations")
                .label_style(text(15))
                .axis_desc_style(text(17))
                .disable_x_mesh()
                .draw()
                .map_err(err)?;
            for (k, kind) in kinds.iter().enumerate() {
                let c = color(k);
                let pts: Vec<(f64, &StabilityCell)> = self
                    .summary
                    .iter()
                    .filter(|s| s.start == *start && s.kind == *kind)
                    .map(|s| {
                        (
                            ps.iter().position(|&p| p == s.p).unwrap_or(0) as f64 + offset(k),
                            s,
                        )
                    })
                    .collect();
                chart
                    .draw_series(pts.iter().map(|(x, s)| {
                        Circle::new((*x, s.iterations_median.max(1.0)), 4, c.filled())
                    }))
                    .map_err(err)?
                    .label(*kind)
                    .legend(move |(x, y)| Circle::new((x, y), 5, c.filled()));
                chart
                    .draw_series(pts.iter().map(|(x, s)| {
                        TriangleMarker::new((*x, (s.iterations_max as f64).max(1.0)), 5, c)
                    }))
                    .map_err(err)?;
            }
            if pi == 0 {
                crate::plot::legend(&mut chart, SeriesLabelPosition::UpperLeft, 14)?;
            }
        }
        // (c) worst errors
        let mut chart = ChartBuilder::on(&panels[2])
            .caption(
                "(c) worst relative error of η: gap ●, cross-check ▲",
                text(20),
            )
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(65)
            .build_cartesian_2d(
                -0.5f64..(ps.len() as f64 - 0.5),
                (1e-17f64..1e-8).log_scale(),
            )
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_labels(ps.len() * 2 + 1)
            .x_label_formatter(&xlabel)
            .y_label_formatter(&|y| format!("{y:.0e}"))
            .x_desc("p")
            .y_desc("relative error (cold and warm)")
            .label_style(text(15))
            .axis_desc_style(text(17))
            .disable_x_mesh()
            .draw()
            .map_err(err)?;
        for (y, label, style) in [
            (
                SolverSettings::default().gap_tol,
                "gap tolerance 1e-12 (tiny particles: floor 64ε|r|/a_min)",
                ShapeStyle::from(&BLACK),
            ),
            (
                SILENT_FAILURE_TOL,
                "silent-failure threshold 1e-10",
                ShapeStyle::from(&RED),
            ),
        ] {
            chart
                .draw_series(LineSeries::new(
                    [(-0.5, y), (ps.len() as f64 - 0.5, y)],
                    style,
                ))
                .map_err(err)?
                .label(label)
                .legend(move |(x, yy)| PathElement::new([(x, yy), (x + 20, yy)], style));
        }
        for (k, kind) in kinds.iter().enumerate() {
            let c = color(k);
            let pts: Vec<(f64, f64, f64)> = ps
                .iter()
                .enumerate()
                .map(|(i, &p)| {
                    let g = self.summary.iter().filter(|s| s.p == p && s.kind == *kind);
                    let gap = g.clone().map(|s| s.gap_max).fold(0.0, f64::max);
                    let cross = g
                        .map(|s| s.cross_error_max.max(s.warm_error_max))
                        .fold(0.0, f64::max);
                    (i as f64 + offset(k), gap.max(1.1e-17), cross.max(1.1e-17))
                })
                .collect();
            chart
                .draw_series(
                    pts.iter()
                        .map(|&(x, g, _)| Circle::new((x, g), 4, c.filled())),
                )
                .map_err(err)?;
            chart
                .draw_series(
                    pts.iter()
                        .map(|&(x, _, cr)| TriangleMarker::new((x, cr), 5, c)),
                )
                .map_err(err)?;
        }
        crate::plot::legend(&mut chart, SeriesLabelPosition::UpperRight, 14)?;
        Ok(())
    }
}

/// What `superjam contact-stability` reports.
#[derive(Clone, Debug, Serialize)]
pub struct StabilityReport {
    pub solves: usize,
    pub failures: usize,
    pub silent_failures: usize,
    pub fallbacks: usize,
    pub seconds: f64,
}

/// Runs the full sweep, writes `contact_stability.csv` (+ failures) to `data_dir` and the figure
/// to `fig_dir`.
pub fn run_and_save(
    cfg: &SweepConfig,
    data_dir: &std::path::Path,
    fig_dir: &std::path::Path,
) -> anyhow::Result<StabilityReport> {
    let t = std::time::Instant::now();
    let rows = run_with_progress(cfg);
    let seconds = t.elapsed().as_secs_f64();
    let summary = summarize(&rows);
    write_tables(&rows, &summary, data_dir)?;
    let failures = rows.iter().filter(|r| !r.ok).count();
    let silent = silent_failures(&rows).len();
    let fig = StabilityFigure {
        summary: &summary,
        total: rows.len(),
        failures,
        silent,
    };
    crate::plot::save(&fig, fig_dir, "contact_stability")?;
    Ok(StabilityReport {
        solves: rows.len(),
        failures,
        silent_failures: silent,
        fallbacks: rows.iter().filter(|r| r.fallbacks > 0).count(),
        seconds,
    })
}
