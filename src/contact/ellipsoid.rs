//! p = 1: the Perram–Wertheim contact function. With P = R D² Rᵀ for each ellipsoid,
//! S(λ) = λ(1 − λ) rᵀ C(λ)⁻¹ r, C(λ) = (1 − λ) P_i + λ P_j, is concave on [0, 1] and η² = max S.
//! Newton in λ, safeguarded by the bracket that the sign of S′ maintains; the tangency point is
//! X = r − (1 − λ) P_i u and the normal n ∝ u = C⁻¹ r.

use super::pair::{PairFrame, Spd3};
use super::{finish, Attempt, Candidate, Method, SolverSettings, Start, StepMonitor};
use nalgebra::{Matrix3, Vector3};

fn shape_matrix(axes: Vector3<f64>, rot: &Matrix3<f64>) -> Matrix3<f64> {
    let d2 = Matrix3::from_diagonal(&axes.component_mul(&axes));
    rot * d2 * rot.transpose()
}

pub(crate) fn solve(frame: &PairFrame, settings: &SolverSettings, warm: Option<&Start>) -> Attempt {
    let pi = shape_matrix(frame.shape_i.axes(), &frame.rot_i);
    let aj = frame.shape_j.axes();
    let pj = Matrix3::from_diagonal(&aj.component_mul(&aj));
    let delta = pj - pi;
    let r = frame.r;
    let mut lam = match warm {
        Some(w) if w.lambda > 0.0 && w.lambda < 1.0 => w.lambda,
        _ => {
            // spheres with the particles' extents along the centre line: λ = ρ_i/(ρ_i + ρ_j)
            let rhat = r.normalize();
            let ri = (rhat.dot(&(pi * rhat))).sqrt();
            let rj = (rhat.dot(&(pj * rhat))).sqrt();
            ri / (ri + rj)
        }
    };
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    let mut gap = f64::INFINITY;
    let mut monitor = StepMonitor::new();
    for it in 1..=settings.max_iter {
        let c = pi * (1.0 - lam) + pj * lam;
        let Some(cf) = Spd3::new(&c) else {
            return Err((it, gap));
        };
        let inv_s = 1.0 / cf.scale();
        let u = cf.solve_scaled(&r) * inv_s;
        let ru = r.dot(&u);
        let w = delta * u;
        let uw = u.dot(&w);
        let d1 = (1.0 - 2.0 * lam) * ru - lam * (1.0 - lam) * uw;
        let d2 = -2.0 * ru - 2.0 * (1.0 - 2.0 * lam) * uw
            + 2.0 * lam * (1.0 - lam) * w.dot(&cf.solve_scaled(&w)) * inv_s;
        // S′ at rounding level: λ is determined to working precision (and its sign would be
        // noise, so it must not move the bracket).
        let noise = 64.0 * f64::EPSILON * (ru.abs() + (lam * (1.0 - lam) * uw).abs());
        let dl = if d1.abs() <= noise {
            0.0
        } else {
            if d1 > 0.0 {
                lo = lo.max(lam);
            } else {
                hi = hi.min(lam);
            }
            let dl = if d2 < 0.0 { -d1 / d2 } else { f64::NAN };
            if lam + dl > lo && lam + dl < hi {
                dl
            } else {
                0.5 * (lo + hi) - lam
            }
        };
        if monitor.converged(dl * dl, settings.step_tol) || dl == 0.0 {
            // finish at the Newton point, with exact u there
            let lam1 = lam + dl;
            let c1 = pi * (1.0 - lam1) + pj * lam1;
            let Some(cf1) = Spd3::new(&c1) else {
                return Err((it, gap));
            };
            let u1 = cf1.solve_scaled(&r) * (1.0 / cf1.scale());
            let s = lam1 * (1.0 - lam1) * r.dot(&u1);
            let x = r - pi * u1 * (1.0 - lam1);
            let cand = Candidate {
                eta: s.sqrt(),
                point: x,
                direction: u1,
                lambda: lam1,
                lower: None,
            };
            match finish(frame, settings, Method::PerramWertheim, it, cand) {
                Ok(c) => return Ok(c),
                Err((_, g)) => gap = g,
            }
        }
        lam += dl;
    }
    Err((settings.max_iter, gap))
}
