//! General p ≥ 1: the primal (Perram–Wertheim) tangency system in the squared gauges ψ = f^{1/p}:
//!
//!   λ ∇ψ_i(X) + (1 − λ) ∇ψ_j(X) = 0,   ψ_i(X) = ψ_j(X) = η²,
//!
//! the saddle point of L(X, λ) = λψ_i + (1 − λ)ψ_j (min over X, max over λ ∈ [0, 1]). ψ is
//! degree-2 homogeneous with a bounded Hessian for p ≥ 1, so Newton on (X, λ) converges
//! quadratically from a warm start. Globalisation for cold starts: while X is far from the inner
//! minimum for the current λ, damped Newton steps on the convex L(·, λ) with a backtracking line
//! search; λ is kept inside the bracket [lo, hi] that the sign of ψ_i − ψ_j at inner minima
//! maintains (∂ max_λ / ∂λ = ψ_i − ψ_j), bisecting when Newton leaves it.
//!
//! From a warm start the iteration runs on the implicit functions f themselves (the same saddle
//! point: f_i = f_j there, and ∇ψ = (ψ/(pf))∇f scales both gradients alike, so λ is the same),
//! which saves the fractional powers ψ = f^{1/p} in every evaluation; a warm start that does not
//! converge within a few steps hands over to the cold ψ iteration.

use super::pair::{solve_spd3_scaled, PairFrame, PsiEval};
use super::{extrapolate, finish, Attempt, Candidate, Method, SolverSettings, Start, StepMonitor};
use nalgebra::Vector3;

/// Start on the centre line (`PairFrame::centre_line`) with λ₀ balancing the gradients along r̂.
pub(crate) fn centre_line_start(frame: &PairFrame) -> (Vector3<f64>, f64) {
    let (_, x) = frame.centre_line();
    let rhat = frame.r.normalize();
    let ai = frame.psi_i(&x).grad.dot(&rhat);
    let aj = frame.psi_j(&x).grad.dot(&rhat);
    let lam = if aj - ai > 0.0 {
        (aj / (aj - ai)).clamp(1e-6, 1.0 - 1e-6)
    } else {
        0.5
    };
    (x, lam)
}

/// The function the Newton iteration works on.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Form {
    /// ψ = f^{1/p}: degree 2, robust from any start.
    SquaredGauge,
    /// f itself: no fractional power per evaluation; for warm starts.
    Implicit,
}

impl Form {
    #[inline]
    fn eval(self, frame: &PairFrame, x: &Vector3<f64>) -> (PsiEval, PsiEval) {
        match self {
            Form::SquaredGauge => (frame.psi_i(x), frame.psi_j(x)),
            Form::Implicit => (frame.f_i(x), frame.f_j(x)),
        }
    }
    #[inline]
    fn values(self, frame: &PairFrame, x: &Vector3<f64>) -> (f64, f64) {
        match self {
            Form::SquaredGauge => (frame.psi_i_value(x), frame.psi_j_value(x)),
            Form::Implicit => (frame.f_i_value(x), frame.f_j_value(x)),
        }
    }
    /// η from the value s of the function at the tangency point.
    #[inline]
    fn eta(self, frame: &PairFrame, s: f64) -> f64 {
        match self {
            Form::SquaredGauge => s.sqrt(),
            Form::Implicit => frame.gauge_from_f(s),
        }
    }
}

/// Iterations allowed to a warm start before the cold iteration takes over.
const WARM_ITERATIONS: u32 = 8;

pub(crate) fn solve(frame: &PairFrame, settings: &SolverSettings, warm: Option<&Start>) -> Attempt {
    let mut used = 0;
    if let Some(w) = warm {
        if w.lambda > 0.0 && w.lambda < 1.0 && w.point_rel_j.iter().all(|v| v.is_finite()) {
            let start = (frame.frame(&w.point_rel_j), w.lambda);
            let cap = WARM_ITERATIONS.min(settings.max_iter);
            match iterate(frame, settings, Form::Implicit, start, cap) {
                Ok(c) => return Ok(c),
                Err((it, _)) => used = it,
            }
        }
    }
    match iterate(
        frame,
        settings,
        Form::SquaredGauge,
        centre_line_start(frame),
        settings.max_iter,
    ) {
        Ok(mut c) => {
            c.diagnostics.iterations += used;
            Ok(c)
        }
        Err((it, gap)) => Err((it + used, gap)),
    }
}

fn iterate(
    frame: &PairFrame,
    settings: &SolverSettings,
    form: Form,
    start: (Vector3<f64>, f64),
    max_iter: u32,
) -> Attempt {
    let ell = frame.scale;
    let inv_ell2 = 1.0 / (ell * ell);
    let (mut x, mut lam) = start;
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    let mut gap = f64::INFINITY;
    let mut monitor = StepMonitor::new();
    for it in 1..=max_iter {
        let (ei, ej) = form.eval(frame, &x);
        let g = ei.grad * lam + ej.grad * (1.0 - lam);
        let h = ei.hess * lam + ej.hess * (1.0 - lam);
        let d = ei.grad - ej.grad;
        let e = ei.psi - ej.psi;
        // w = H⁻¹g and v = H⁻¹d come scaled by s > 0; the Newton δλ = (e − d·w)/(d·v) is formed
        // from the scaled products, so that its division and 1/s run side by side.
        let Some((ws, vs, s)) = solve_spd3_scaled(&h, &g, &d) else {
            return Err((it, gap));
        };
        let (dws, dvs) = (d.dot(&ws), d.dot(&vs));
        let dl_newton = if dvs > 0.0 {
            (e * s - dws) / dvs
        } else {
            f64::NAN
        };
        let inv_s = 1.0 / s;
        let (w, v) = (ws * inv_s, vs * inv_s);
        if !(w.iter().all(|c| c.is_finite()) && v.iter().all(|c| c.is_finite())) {
            return Err((it, gap));
        }
        // Far from the inner minimum: a damped Newton step on L(·, λ) alone.
        if w.norm_squared() > 0.0625 * ell * ell {
            let phi0 = lam * ei.psi + (1.0 - lam) * ej.psi;
            let slope = -g.dot(&w);
            let mut alpha = (0.5 * ell / w.norm()).min(1.0);
            let mut moved = false;
            for _ in 0..40 {
                let xt = x - w * alpha;
                let (vi, vj) = form.values(frame, &xt);
                let phi = lam * vi + (1.0 - lam) * vj;
                if phi <= phi0 + 1e-4 * alpha * slope {
                    x = xt;
                    moved = true;
                    break;
                }
                alpha *= 0.5;
            }
            if !moved {
                return Err((it, gap));
            }
            continue;
        }
        let dw = dws * inv_s;
        // The sign of ψ_i − ψ_j at the inner minimum is reliable once the change to reach that
        // minimum (−d·w to first order) is smaller than |ψ_i − ψ_j|.
        // (Not on rounding noise: a wrong sign would exclude the solution from the bracket.)
        // The second-order term bounds what the linear estimate misses.
        // (Both Hessians are positive semi-definite, so their traces bound their norms.)
        let reliable = || {
            let curv = ei.hess.trace() + ej.hess.trace();
            dw.abs() + w.norm_squared() * curv <= 0.5 * e.abs()
        };
        if e.abs() > 64.0 * f64::EPSILON * ei.psi.max(ej.psi)
            && dw.abs() <= 0.5 * e.abs()
            && reliable()
        {
            if e > 0.0 {
                lo = lo.max(lam);
            } else {
                hi = hi.min(lam);
            }
        }
        let mut dl = dl_newton;
        if !(lam + dl > lo && lam + dl < hi) {
            dl = 0.5 * (lo + hi) - lam;
        }
        let mut dx = -(w + v * dl);
        // Gradient and constraint at rounding level: a solution to working precision (flat
        // faces have a vanishing Hessian, so a Newton step on rounding noise is noise).
        let noise = 16.0 * f64::EPSILON;
        if e.abs() <= noise * ei.psi.max(ej.psi)
            && g.norm() <= noise * (lam * ei.grad.norm() + (1.0 - lam) * ej.grad.norm())
        {
            dx = Vector3::zeros();
            dl = 0.0;
        }
        let step_sq = dx.norm_squared();
        // Converged in position, or the Newton decrement (the decrease of L the step promises)
        // is below rounding: X is then determined as well as double precision allows (flat
        // faces meeting face to face leave the tangential position free at that level).
        let decrement = -(g + d * dl).dot(&dx);
        let flat = decrement.abs() <= 64.0 * f64::EPSILON * ei.psi.max(ej.psi);
        if monitor.converged((step_sq * inv_ell2).max(dl * dl), settings.step_tol) || flat {
            // Quadratic model of L at the Newton point (error cubic in the step), and the
            // gradients there to first order for the normal.
            let l0 = lam * ei.psi + (1.0 - lam) * ej.psi;
            let s = l0 + 0.5 * (g.dot(&dx) + e * dl);
            let lam1 = lam + dl;
            let gi1 = ei.grad + ei.hess * dx;
            let gj1 = ej.grad + ej.hess * dx;
            let nu = gj1 * (1.0 - lam1) - gi1 * lam1;
            let cand = Candidate {
                eta: form.eta(frame, s),
                point: x + dx,
                direction: nu,
                lambda: lam1,
                lower: None,
            };
            match finish(frame, settings, Method::Primal, it, cand) {
                Ok(c) => return Ok(c),
                Err((_, gp)) => gap = gp,
            }
        }
        // Globalisation: dx is the Newton step of the convex L(·, λ + δλ) (with the Hessian at
        // λ), so a backtracking line search on it guarantees progress; near the solution in the
        // quadratic regime full steps are taken unchecked. In the linear regime of degenerate
        // (flat-face) contacts, extrapolate along dx.
        let lam1 = lam + dl;
        if step_sq > 1e-6 * ell * ell || monitor.linear() {
            let l_at = |a: f64| {
                let xt = x + dx * a;
                let (vi, vj) = form.values(frame, &xt);
                lam1 * vi + (1.0 - lam1) * vj
            };
            let l0 = lam1 * ei.psi + (1.0 - lam1) * ej.psi;
            let slope = (g + d * dl).dot(&dx);
            let mut alpha = (0.5 * ell / step_sq.sqrt()).min(1.0);
            let mut accepted = false;
            for _ in 0..40 {
                let v = l_at(alpha);
                if v <= l0 + 1e-4 * alpha * slope.min(0.0) {
                    accepted = true;
                    if alpha == 1.0 && monitor.linear() {
                        alpha = extrapolate(l_at, v);
                    }
                    break;
                }
                alpha *= 0.5;
            }
            if !accepted {
                return Err((it, gap));
            }
            x += dx * alpha;
        } else {
            x += dx;
        }
        lam = lam1;
    }
    Err((max_iter, gap))
}
