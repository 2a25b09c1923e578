//! General p (used for p < 1): the support-function form. With h the support function of each
//! particle, 1/η = min H(n), H(n) = h_i(−n) + h_j(n), over the plane r·n = 1 (the gauge of r in
//! the Minkowski difference). H is convex and its Hessian is bounded for q = 2p/(2p−1) ≥ 2, i.e.
//! p ≤ 1; Newton in the plane with a backtracking line search converges from any start. The
//! tangency point is the common support point X = r + η∇h_i(−n) = η∇h_j(n).

use super::pair::PairFrame;
use super::{extrapolate, finish, Attempt, Candidate, Method, SolverSettings, Start, StepMonitor};
use nalgebra::{Matrix2, Vector2, Vector3};

/// An orthonormal basis (e1, e2) of the plane perpendicular to unit vector a.
fn plane_basis(a: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let t = if a.x.abs() < 0.6 {
        Vector3::x()
    } else if a.y.abs() < 0.6 {
        Vector3::y()
    } else {
        Vector3::z()
    };
    let c = a.cross(&t);
    let e1 = c * (1.0 / c.norm());
    (e1, a.cross(&e1))
}

/// Solves the 2×2 positive semi-definite system with its eigenvalues floored at 1e-13 of the
/// largest plus `floor` (tip contacts make it singular, and rounding can make it slightly
/// indefinite).
fn solve2(a: &Matrix2<f64>, b: &Vector2<f64>, floor: f64) -> Option<Vector2<f64>> {
    let (p, q, r) = (a[(0, 0)], 0.5 * (a[(0, 1)] + a[(1, 0)]), a[(1, 1)]);
    if !(p.is_finite() && q.is_finite() && r.is_finite()) {
        return None;
    }
    // Well conditioned (κ ≲ 1e6, far above the floor): Cramer's rule, exact to κ ε.
    let (tr, det) = (p + r, p * r - q * q);
    if tr > 0.0 && det >= 1e-6 * tr * tr && det >= 1e3 * tr * (1e-13 * tr + floor) {
        let inv = 1.0 / det;
        return Some(Vector2::new(r * b.x - q * b.y, p * b.y - q * b.x) * inv);
    }
    let mean = 0.5 * (p + r);
    let rad = (0.25 * (p - r) * (p - r) + q * q).sqrt();
    let (l1, l2) = (mean + rad, mean - rad);
    let mu = 1e-13 * l1.abs() + floor;
    if q.abs() <= 1e-15 * (p.abs() + r.abs()) {
        // diagonal to working precision
        return Some(Vector2::new(b.x / p.max(mu), b.y / r.max(mu)));
    }
    let (l1, l2) = (l1.max(mu), l2.max(mu));
    // eigenvector of l1: (l1 − r, q) or (q, l1 − p), whichever is better conditioned (q ≠ 0)
    let v = if p >= r {
        Vector2::new(mean + rad - r, q).normalize()
    } else {
        Vector2::new(q, mean + rad - p).normalize()
    };
    let u = Vector2::new(-v.y, v.x);
    Some(v * (v.dot(b) / l1) + u * (u.dot(b) / l2))
}

pub(crate) fn solve(frame: &PairFrame, settings: &SolverSettings, warm: Option<&Start>) -> Attempt {
    let r = frame.r;
    let d = frame.r_norm;
    let rhat = r * (1.0 / d);
    let (e1, e2) = plane_basis(&rhat);
    let mut n = match warm {
        Some(w) if r.dot(&frame.frame(&w.normal)) > 0.05 * d * w.normal.norm() => {
            let wn = frame.frame(&w.normal);
            let n = wn * (1.0 / r.dot(&wn));
            // the supports' roots at this n (not unit: r·n = 1), predicted by the last solution
            frame.anchor_roots(w.eta, &frame.frame(&w.point_rel_j), &n);
            n
        }
        _ => r / (d * d),
    };
    // The plane basis in i's body frame: H's Hessian is projected on it through each particle's
    // factored support Hessian (∇²_n h_i(−n) = R_i ∇²h_i R_iᵀ), without forming either matrix.
    let (e1i, e2i) = (frame.rot_i.tr_mul(&e1), frame.rot_i.tr_mul(&e2));
    let mut gap = f64::INFINITY;
    let mut monitor = StepMonitor::new();
    for it in 1..=settings.max_iter {
        let ji = frame.support_jet_i(&n);
        let jj = frame.support_jet_j(&n);
        let hval = ji.h + jj.h;
        // ∇H = ∇h_j(n) − R_i ∇h_i(−R_iᵀn), projected on the plane
        let g2 = Vector2::new(
            e1.dot(&jj.point) - e1i.dot(&ji.point),
            e2.dot(&jj.point) - e2i.dot(&ji.point),
        );
        let h12 = ji.hess_form(&e1i, &e2i) + jj.hess_form(&e1, &e2);
        let h2 = Matrix2::new(
            ji.hess_form(&e1i, &e1i) + jj.hess_form(&e1, &e1),
            h12,
            h12,
            ji.hess_form(&e2i, &e2i) + jj.hess_form(&e2, &e2),
        );
        // A vanishing Hessian (tip contacts) with a vanishing gradient means a solution.
        // A gradient at rounding level is a solution to working precision (degenerate tip
        // contacts have a vanishing Hessian, so a Newton step on rounding noise is noise).
        // (|s_i| + |s_j|)² ≤ 2(|s_i|² + |s_j|²): the floor without square roots.
        let noise2 = 2.0
            * (16.0 * f64::EPSILON).powi(2)
            * (ji.point.norm_squared() + jj.point.norm_squared());
        let dt = if g2.norm_squared() <= noise2 {
            Vector2::zeros()
        } else {
            let Some(dt) = solve2(&h2, &(-g2), 1e-14 * frame.scale * frame.scale) else {
                return Err((it, gap));
            };
            dt
        };
        let mut dn = e1 * dt.x + e2 * dt.y;
        // (e1, e2) orthonormal: |dn| = |dt|
        let mut rel_sq = dt.norm_squared() * (d * d);
        if !rel_sq.is_finite() {
            return Err((it, gap));
        }
        // trust region: the direction turns by at most ~0.5 rad per step
        let mut dt = dt;
        if rel_sq > 0.25 {
            let shrink = 0.5 / rel_sq.sqrt();
            dn *= shrink;
            dt *= shrink;
            rel_sq = 0.25;
        }
        // Converged in direction, or the Newton decrement is below rounding (tip contacts leave
        // the normal free at that level).
        let flat = g2.dot(&dt).abs() <= 64.0 * f64::EPSILON * hval;
        if monitor.converged(rel_sq, settings.step_tol) || flat {
            // Quadratic model of H at the Newton point; support points there to first order.
            let hm = hval + 0.5 * g2.dot(&dt);
            let eta = 1.0 / hm;
            let dni = e1i * dt.x + e2i * dt.y;
            let si = frame.rot_i * (ji.point - ji.hess_apply(&dni));
            let sj = jj.point + jj.hess_apply(&dn);
            let xi = r + si * eta;
            let xj = sj * eta;
            let x = (xi + xj) * 0.5;
            let n1 = n + dn;
            let lambda = n1.dot(&(r - x)) / n1.dot(&r);
            // The exact 1/H at this iterate bounds η from below, off by the decrement H − H(n1):
            // when that is below 1e-3 of the gap tolerance, the certificate need not evaluate
            // the supports again at n1.
            let decrement = hval - hm;
            let lower = (decrement <= 1e-3 * settings.gap_tol * hval).then(|| r.dot(&n) / hval);
            frame.anchor_implicit(&ji, &jj);
            let cand = Candidate {
                eta,
                point: x,
                direction: n1,
                lambda,
                lower,
            };
            match finish(frame, settings, Method::Support, it, cand) {
                Ok(c) => return Ok(c),
                Err((_, g)) => gap = g,
            }
        }
        // Backtracking line search on the convex H, extended by extrapolation in the linear
        // regime of degenerate (tip) contacts.
        let value = |a: f64| {
            let (x, y) = frame.supports(&(n + dn * a));
            x + y
        };
        // Near the solution in the quadratic regime, the full Newton step needs no check.
        if rel_sq <= 1e-6 && !monitor.linear() {
            n += dn;
            continue;
        }
        let slope = g2.dot(&dt);
        let mut alpha = 1.0;
        let mut accepted = false;
        for _ in 0..50 {
            let v = value(alpha);
            if v <= hval + 1e-4 * alpha * slope
                || rel_sq * alpha * alpha < 1e-6 * settings.step_tol * settings.step_tol
            {
                accepted = true;
                if alpha == 1.0 && monitor.linear() {
                    alpha = extrapolate(value, v);
                }
                break;
            }
            alpha *= 0.5;
        }
        if !accepted {
            return Err((it, gap));
        }
        n += dn * alpha;
    }
    Err((settings.max_iter, gap))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solve2_matches_inverse_and_handles_singular() {
        let a = Matrix2::new(3.0, 1.0, 1.0, 2.0);
        let b = Vector2::new(1.0, -2.0);
        let x = solve2(&a, &b, 0.0).unwrap();
        assert!((a * x - b).norm() < 1e-14);
        let a = Matrix2::new(2.0, 1.0, 1.0, 3.0);
        assert!((a * solve2(&a, &b, 0.0).unwrap() - b).norm() < 1e-14);
        let z = solve2(&Matrix2::zeros(), &Vector2::zeros(), 1e-20).unwrap();
        assert_eq!(z, Vector2::zeros());
        // diagonal with rounding-level asymmetric off-diagonals and nearly equal eigenvalues
        let a = Matrix2::new(
            3.8190611524330302,
            -1.1102230246251565e-16,
            1.1102230246251565e-16,
            3.8190611524330307,
        );
        let x = solve2(&a, &b, 1e-14).unwrap();
        assert!((a * x - b).norm() < 1e-12 * b.norm());
        // slightly indefinite from rounding: finite answer
        let a = Matrix2::new(1.0, 0.0, 0.0, -1e-30);
        assert!(solve2(&a, &b, 1e-20).unwrap().iter().all(|v| v.is_finite()));
    }
}
