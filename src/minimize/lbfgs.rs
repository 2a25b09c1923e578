//! L-BFGS with a strong-Wolfe line search, on a manifold objective.
//!
//! The direction is the two-loop recursion of Nocedal & Wright, *Numerical Optimization*, 2nd ed.
//! (2006), Alg. 7.4, over the last m pairs (s, y) = (step, gradient change), with the initial
//! inverse Hessian γI, γ = sᵀy/yᵀy of the newest pair (eq. 7.20). A pair with
//! sᵀy ≤ ε|s||y| is not stored (its curvature is too small or negative to keep the inverse Hessian
//! positive definite).
//!
//! The line search is Nocedal & Wright Alg. 3.5 (bracketing: cubic extrapolation kept within
//! Moré & Thuente's [1.1, 4]× bounds) and Alg. 3.6 (zoom: safeguarded cubic interpolation from the
//! values and slopes at both ends) for the strong Wolfe conditions, c₁ = 1e-4 and c₂ = 0.9 by
//! default. The first trial is α = 1 for a quasi-Newton direction, a step of length
//! [`LbfgsParams::first_step`] for steepest descent, never beyond [`LbfgsParams::max_step`].
//!
//! With [`LbfgsParams::approx_wolfe_eps`] set, a trial whose value is indistinguishable from the
//! start value (within ε relative) is judged by its slope alone: it is accepted on the approximate
//! Wolfe conditions of Hager & Zhang, SIAM J. Optim. 16, 170 (2005), and the bracket is narrowed
//! on the sign of the slope (secant steps). Near a minimum with a nonzero value (a jammed packing)
//! the value stops resolving progress at double precision long before the gradient is small;
//! without this the search would fail there, or be steered by rounding noise.
//!
//! Every trial step starts from the iteration's start point: `set_state(start)`, then
//! `retract(α·d)`. The domain need not be a vector space, and a failed search returns the
//! objective exactly to where it began.
//!
//! On a failed search with a quasi-Newton direction the memory is dropped and the iteration is
//! retried once from steepest descent; if that fails too the run stops with
//! [`StopReason::LineSearchFailed`].

use super::{dot, Minimization, Minimizer, Monitor, Norm, Objective, StopCriteria, StopReason};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// L-BFGS settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LbfgsParams {
    /// Number m of stored (s, y) pairs. 3–20 is the usual range (Nocedal & Wright §7.2); 0 gives
    /// steepest descent. Default 10.
    pub memory: usize,
    /// Sufficient-decrease (Armijo) constant c₁ of the Wolfe conditions, in (0, c₂).
    /// Dimensionless. Default 1e-4 (Nocedal & Wright §3.1).
    pub c1: f64,
    /// Curvature constant c₂ of the strong Wolfe conditions, |φ'(α)| ≤ c₂|φ'(0)|, in (c₁, 1).
    /// Dimensionless. Default 0.9, the quasi-Newton value (Nocedal & Wright §3.1).
    pub c2: f64,
    /// Values within this fraction of the start value, |φ(α) − φ(0)| ≤ ε|φ(0)|, are taken as
    /// indistinguishable from it (rounding noise): such a trial is judged by its slope alone, by
    /// the approximate Wolfe conditions c₂φ'(0) ≤ φ'(α) ≤ (2c₁ − 1)φ'(0) (Hager & Zhang 2005),
    /// and the bracket is narrowed on the sign of the slope. Dimensionless. This may accept a
    /// rise of the value by ε relative, never more. Default Some(1e-12) (a few thousand ulp);
    /// `None` gives the plain strong-Wolfe search.
    pub approx_wolfe_eps: Option<f64>,
    /// Evaluations allowed in one line search before it fails. Default 20.
    pub max_line_search_evaluations: usize,
    /// Largest step per iteration (tangent units, measured in [`LbfgsParams::max_step_norm`]);
    /// the line search never tries beyond it. Set it for objectives whose far field is
    /// meaningless (e.g. a fraction of the particle size for a packing). Default `None` (no cap).
    pub max_step: Option<f64>,
    /// The norm of [`LbfgsParams::max_step`]. Default [`Norm::MaxAbs`]: no coordinate moves by
    /// more than `max_step`.
    pub max_step_norm: Norm,
    /// Euclidean length (tangent units) of the first trial step from steepest descent (the first
    /// iteration and after a restart), where no curvature is known yet; the line search
    /// extrapolates or interpolates from there. Default 1.
    pub first_step: f64,
    /// ε of the curvature test that skips an update when sᵀy ≤ ε|s||y|. Dimensionless.
    /// Default 1e-8.
    pub curvature_eps: f64,
}

impl Default for LbfgsParams {
    fn default() -> Self {
        LbfgsParams {
            memory: 10,
            c1: 1e-4,
            c2: 0.9,
            approx_wolfe_eps: Some(1e-12),
            max_line_search_evaluations: 20,
            max_step: None,
            max_step_norm: Norm::MaxAbs,
            first_step: 1.0,
            curvature_eps: 1e-8,
        }
    }
}

impl Minimizer for LbfgsParams {
    fn minimize<O: Objective>(&self, obj: &mut O, stop: &StopCriteria) -> Minimization {
        let n = obj.dim();
        let mut mon = Monitor::new(stop);
        let mut g = vec![0.0; n];
        let mut f = match mon.start(obj, &mut g) {
            Ok(f) => f,
            Err(report) => return report,
        };
        let mut memory = Memory::new(self.memory);
        let mut d = vec![0.0; n];
        let mut g_new = vec![0.0; n];
        let mut scratch = Scratch::new(n, self.memory);
        loop {
            let start = obj.state();
            let mut steepest = memory.is_empty();
            let outcome = loop {
                let mut preconditioned = false;
                if steepest {
                    d.copy_from_slice(&g);
                    preconditioned = obj.precondition(&mut d);
                    d.iter_mut().for_each(|di| *di = -*di);
                } else {
                    memory.direction(&g, &mut d, &mut scratch.alpha, |v| obj.precondition(v));
                }
                let slope = dot(&g, &d);
                if slope.is_nan() || slope >= 0.0 {
                    // A quasi-Newton direction can lose descent to rounding; steepest descent
                    // only if g = 0 (or non-finite), which the gradient test catches unless
                    // grad_tol < 0.
                    if steepest {
                        break Err(Failure::NotDescent);
                    }
                    memory.clear();
                    mon.restarts += 1;
                    steepest = true;
                    continue;
                }
                let alpha_max = match self.max_step {
                    Some(max) => max / self.max_step_norm.of(&d),
                    None => f64::INFINITY,
                };
                let alpha0 = if steepest && !preconditioned {
                    self.first_step / Norm::Euclidean.of(&d)
                } else {
                    1.0
                };
                let search = LineSearch {
                    params: self,
                    start: &start,
                    f0: f,
                    slope0: slope,
                    d: &d,
                };
                match search.run(
                    obj,
                    &mut mon,
                    alpha0.min(alpha_max),
                    alpha_max,
                    &mut scratch.step,
                    &mut g_new,
                ) {
                    Ok(accepted) => break Ok(accepted),
                    Err(Failure::Budget) => break Err(Failure::Budget),
                    Err(e) if steepest => break Err(e),
                    Err(_) => {
                        memory.clear();
                        mon.restarts += 1;
                        steepest = true;
                    }
                }
            };
            match outcome {
                Ok((alpha, f_new)) => {
                    let s: Vec<f64> = d.iter().map(|di| alpha * di).collect();
                    let y: Vec<f64> = g_new.iter().zip(&g).map(|(a, b)| a - b).collect();
                    let sy = dot(&s, &y);
                    if sy > self.curvature_eps * Norm::Euclidean.of(&s) * Norm::Euclidean.of(&y) {
                        memory.push(s, y, sy);
                    }
                    std::mem::swap(&mut g, &mut g_new);
                    f = f_new;
                    mon.iterations += 1;
                    // the accepted point is the line search's last evaluation
                    if let Some(reason) = mon.check_evaluated(obj, f, &g) {
                        return mon.report(reason, f, &g);
                    }
                }
                Err(failure) => {
                    obj.set_state(&start);
                    let reason = match failure {
                        Failure::Budget => StopReason::MaxEvaluations,
                        Failure::NotDescent | Failure::Exhausted => StopReason::LineSearchFailed,
                    };
                    return mon.report(reason, f, &g);
                }
            }
        }
    }
}

/// Why a line search gave up.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Failure {
    /// The direction is not a descent direction.
    NotDescent,
    /// No acceptable step within `max_line_search_evaluations`, or the bracket shrank to rounding.
    Exhausted,
    /// [`StopCriteria::max_evaluations`] ran out mid-search.
    Budget,
}

/// Buffers reused across iterations.
struct Scratch {
    step: Vec<f64>,
    alpha: Vec<f64>,
}

impl Scratch {
    fn new(n: usize, m: usize) -> Self {
        Scratch {
            step: vec![0.0; n],
            alpha: vec![0.0; m],
        }
    }
}

/// The stored pairs, oldest first.
struct Memory {
    capacity: usize,
    /// (s, y, sᵀy).
    pairs: VecDeque<(Vec<f64>, Vec<f64>, f64)>,
}

impl Memory {
    fn new(capacity: usize) -> Self {
        Memory {
            capacity,
            pairs: VecDeque::with_capacity(capacity),
        }
    }

    fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    fn clear(&mut self) {
        self.pairs.clear();
    }

    fn push(&mut self, s: Vec<f64>, y: Vec<f64>, sy: f64) {
        if self.capacity == 0 {
            return;
        }
        if self.pairs.len() == self.capacity {
            self.pairs.pop_front();
        }
        self.pairs.push_back((s, y, sy));
    }

    /// d = −H g by the two-loop recursion (Nocedal & Wright Alg. 7.4), H₀ = M⁻¹ when
    /// `precondition` applies one (an approximate Hessian, taken at its own scale), otherwise
    /// γI with γ = sᵀy/yᵀy of the newest pair. `alpha` holds at least `pairs.len()` scratch values.
    fn direction(
        &self,
        g: &[f64],
        d: &mut [f64],
        alpha: &mut [f64],
        precondition: impl FnOnce(&mut [f64]) -> bool,
    ) {
        d.copy_from_slice(g);
        for (i, (s, y, sy)) in self.pairs.iter().enumerate().rev() {
            let a = dot(s, d) / sy;
            alpha[i] = a;
            d.iter_mut().zip(y).for_each(|(di, yi)| *di -= a * yi);
        }
        if !precondition(d) {
            let gamma = self.pairs.back().map_or(1.0, |(_, y, sy)| sy / dot(y, y));
            d.iter_mut().for_each(|di| *di *= gamma);
        }
        for (i, (s, y, sy)) in self.pairs.iter().enumerate() {
            let b = dot(y, d) / sy;
            let c = alpha[i] - b;
            d.iter_mut().zip(s).for_each(|(di, si)| *di += c * si);
        }
        d.iter_mut().for_each(|di| *di = -*di);
    }
}

/// φ(α) = f(retract(start, α·d)) and its slope φ'(α) = ⟨g(α), d⟩ at one trial.
#[derive(Clone, Copy, Debug)]
struct Trial {
    alpha: f64,
    value: f64,
    slope: f64,
}

/// One strong-Wolfe line search along `d` from `start`.
struct LineSearch<'a, S> {
    params: &'a LbfgsParams,
    start: &'a S,
    f0: f64,
    /// φ'(0) < 0.
    slope0: f64,
    d: &'a [f64],
}

/// Bracket shrinking below this relative width is taken as rounding noise.
const MIN_RELATIVE_WIDTH: f64 = 1e-14;
/// Bracketing phase: the next trial extrapolates by at most this many times the last increment
/// (Moré & Thuente's bound), capped at the maximum step.
const EXTRAPOLATION: f64 = 4.0;
/// Zoom phase: trials keep this fraction of the bracket from either end, so every trial shrinks
/// the bracket by at least that much.
const SAFEGUARD: f64 = 0.1;

impl<S: Clone> LineSearch<'_, S> {
    /// Evaluates φ at α: set_state(start), retract(α·d), value and gradient (into `grad`). A
    /// non-finite value or slope is returned as φ = +∞ (a step too far).
    fn evaluate<O: Objective<State = S>>(
        &self,
        obj: &mut O,
        mon: &mut Monitor,
        alpha: f64,
        step: &mut [f64],
        grad: &mut [f64],
    ) -> Trial {
        obj.set_state(self.start);
        step.iter_mut()
            .zip(self.d)
            .for_each(|(si, di)| *si = alpha * di);
        obj.retract(step);
        let value = mon.evaluate(obj, grad);
        let slope = dot(grad, self.d);
        if value.is_finite() && slope.is_finite() {
            Trial {
                alpha,
                value,
                slope,
            }
        } else {
            Trial {
                alpha,
                value: f64::INFINITY,
                slope: f64::NAN,
            }
        }
    }

    fn armijo(&self, t: &Trial) -> bool {
        t.value <= self.f0 + self.params.c1 * t.alpha * self.slope0
    }

    fn strong_wolfe(&self, t: &Trial) -> bool {
        self.armijo(t) && t.slope.abs() <= -self.params.c2 * self.slope0
    }

    /// Hager & Zhang's approximate Wolfe conditions, c₂φ'(0) ≤ φ'(α) ≤ (2c₁ − 1)φ'(0), the
    /// upper bound being the Armijo condition on the quadratic model of φ, applied only where
    /// the value cannot judge the step ([`LineSearch::flat`]): elsewhere they would accept
    /// overshooting steps that strong Wolfe rightly rejects.
    fn approx_wolfe(&self, t: &Trial) -> bool {
        let p = self.params;
        self.flat(t) && t.slope >= p.c2 * self.slope0 && t.slope <= (2.0 * p.c1 - 1.0) * self.slope0
    }

    /// Whether a trial's value is within the approximate-Wolfe band of the start value, where
    /// differences of values are taken as rounding noise and only slopes are trusted
    /// (Hager & Zhang's approximate-Wolfe regime). Never with `approx_wolfe_eps = None`.
    fn flat(&self, t: &Trial) -> bool {
        self.params.approx_wolfe_eps.is_some_and(|eps| {
            t.value.is_finite()
                && t.slope.is_finite()
                && (t.value - self.f0).abs() <= eps * self.f0.abs()
        })
    }

    fn acceptable(&self, t: &Trial) -> bool {
        self.strong_wolfe(t) || self.approx_wolfe(t)
    }

    /// Runs the search from the trial step `alpha0` (≤ `alpha_max`). On success the objective is
    /// at the accepted point, `grad` holds its gradient, and (α, φ(α)) is returned.
    fn run<O: Objective<State = S>>(
        &self,
        obj: &mut O,
        mon: &mut Monitor,
        alpha0: f64,
        alpha_max: f64,
        step: &mut [f64],
        grad: &mut [f64],
    ) -> Result<(f64, f64), Failure> {
        let descent = self.slope0 < 0.0;
        if !descent || alpha0.is_nan() || alpha0 <= 0.0 || alpha0.is_infinite() {
            return Err(Failure::NotDescent);
        }
        let budget = self.params.max_line_search_evaluations;
        let mut used = 0;
        let mut prev = Trial {
            alpha: 0.0,
            value: self.f0,
            slope: self.slope0,
        };
        let mut alpha = alpha0;
        // Bracketing (Alg. 3.5): extrapolate until a trial is acceptable or brackets one.
        let (mut lo, mut hi) = loop {
            if used == budget {
                return Err(Failure::Exhausted);
            }
            if !mon.can_evaluate() {
                return Err(Failure::Budget);
            }
            used += 1;
            let t = self.evaluate(obj, mon, alpha, step, grad);
            if self.acceptable(&t) {
                return Ok((t.alpha, t.value));
            }
            if self.flat(&t) && self.flat(&prev) {
                // Values are noise here: a rising slope brackets a stationary point.
                if t.slope >= 0.0 {
                    break (prev, t);
                }
            } else if !self.armijo(&t) || (prev.alpha > 0.0 && t.value >= prev.value) {
                break (prev, t);
            } else if t.slope >= 0.0 {
                break (t, prev);
            }
            if alpha >= alpha_max {
                // Sufficient decrease at the longest step allowed, still going down: take it.
                return Ok((t.alpha, t.value));
            }
            // Extrapolate to the cubic's minimiser, kept within Moré & Thuente's bounds
            // [α + 1.1(α − α_prev), α + 4(α − α_prev)].
            let width = alpha - prev.alpha;
            let (low, high) = (alpha + 1.1 * width, alpha + EXTRAPOLATION * width);
            let next = cubic_minimizer(&prev, &t).map_or(high, |x| x.clamp(low, high));
            prev = t;
            alpha = next.min(alpha_max);
        };
        // Zoom (Alg. 3.6): `lo` is the best trial satisfying sufficient decrease, and the
        // slope at `lo` points toward `hi`.
        loop {
            let width = (hi.alpha - lo.alpha).abs();
            if width <= MIN_RELATIVE_WIDTH * lo.alpha.abs().max(hi.alpha.abs()) {
                return Err(Failure::Exhausted);
            }
            if used == budget {
                return Err(Failure::Exhausted);
            }
            if !mon.can_evaluate() {
                return Err(Failure::Budget);
            }
            used += 1;
            let slopes_only = self.flat(&lo) && self.flat(&hi);
            let alpha = interpolate(&lo, &hi, slopes_only);
            let t = self.evaluate(obj, mon, alpha, step, grad);
            if self.acceptable(&t) {
                return Ok((t.alpha, t.value));
            }
            if self.flat(&t) && self.flat(&lo) {
                // Values are noise: keep the sign change of the slope bracketed.
                if t.slope * (hi.alpha - lo.alpha) >= 0.0 {
                    hi = t;
                } else {
                    lo = t;
                }
            } else if !self.armijo(&t) || t.value >= lo.value {
                hi = t;
            } else {
                if t.slope * (hi.alpha - lo.alpha) >= 0.0 {
                    hi = lo;
                }
                lo = t;
            }
        }
    }
}

/// The next zoom trial between `lo` and `hi`: the minimiser of the cubic through both values and
/// slopes (Nocedal & Wright eq. 3.59), or with `slopes_only` (values at rounding level) the zero
/// of the secant through the slopes; kept at least [`SAFEGUARD`] of the bracket from either end;
/// the midpoint if there is no such point or an end is non-finite.
fn interpolate(lo: &Trial, hi: &Trial, slopes_only: bool) -> f64 {
    let (a, b) = (lo.alpha, hi.alpha);
    let (left, right) = (a.min(b), a.max(b));
    let margin = SAFEGUARD * (right - left);
    let mid = 0.5 * (a + b);
    if !(hi.value.is_finite() && hi.slope.is_finite()) {
        return mid;
    }
    if slopes_only {
        let x = a - lo.slope * (b - a) / (hi.slope - lo.slope);
        return if x.is_finite() {
            x.clamp(left + margin, right - margin)
        } else {
            mid
        };
    }
    cubic_minimizer(lo, hi).map_or(mid, |x| x.clamp(left + margin, right - margin))
}

/// The minimiser of the cubic through the values and slopes at two trials (Nocedal & Wright
/// eq. 3.59), if it exists and is finite. Exact for a quadratic or cubic φ.
fn cubic_minimizer(p: &Trial, q: &Trial) -> Option<f64> {
    let (a, b) = (p.alpha, q.alpha);
    let d1 = p.slope + q.slope - 3.0 * (p.value - q.value) / (a - b);
    let disc = d1 * d1 - p.slope * q.slope;
    if disc.is_nan() || disc < 0.0 {
        return None;
    }
    let d2 = (b - a).signum() * disc.sqrt();
    let x = b - (b - a) * (q.slope + d2 - d1) / (q.slope - p.slope + 2.0 * d2);
    x.is_finite().then_some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trial(alpha: f64, value: f64, slope: f64) -> Trial {
        Trial {
            alpha,
            value,
            slope,
        }
    }

    #[test]
    fn cubic_interpolation_is_exact_for_a_cubic() {
        // φ(α) = α³ − 1.5α²: minimiser α = 1.
        let phi = |a: f64| a * a * a - 1.5 * a * a;
        let dphi = |a: f64| 3.0 * a * a - 3.0 * a;
        let lo = trial(0.2, phi(0.2), dphi(0.2));
        let hi = trial(1.6, phi(1.6), dphi(1.6));
        assert!((interpolate(&lo, &hi, false) - 1.0).abs() < 1e-12);
        // Same with the ends swapped (zoom keeps lo on either side of hi).
        assert!((interpolate(&hi, &lo, false) - 1.0).abs() < 1e-12);
        // The secant of the slopes is exact for a quadratic, whatever the values say.
        let x = interpolate(&trial(0.0, 7.0, -2.0), &trial(1.0, 7.0, 1.0), true);
        assert!((x - 2.0 / 3.0).abs() < 1e-15);
    }

    #[test]
    fn interpolation_is_safeguarded() {
        // A minimiser near the end is pulled in to 10 % of the bracket.
        let phi = |a: f64| (a - 0.999) * (a - 0.999);
        let dphi = |a: f64| 2.0 * (a - 0.999);
        let lo = trial(0.0, phi(0.0), dphi(0.0));
        let x = interpolate(&lo, &trial(1.0, phi(1.0), dphi(1.0)), false);
        assert!((x - 0.9).abs() < 1e-12);
        // A non-finite end: bisection.
        let x = interpolate(
            &trial(0.0, 1.0, -1.0),
            &trial(1.0, f64::INFINITY, f64::NAN),
            false,
        );
        assert_eq!(x, 0.5);
    }

    #[test]
    fn two_loop_matches_inverse_secant_update_in_one_dimension() {
        // One pair on f = x²·3/2 (curvature 3): H = γ = s y / y y = 1/3, so d = −g/3.
        let mut m = Memory::new(5);
        m.push(vec![2.0], vec![6.0], 12.0);
        let mut d = [0.0];
        m.direction(&[3.0], &mut d, &mut [0.0; 5], |_| false);
        assert!((d[0] + 1.0).abs() < 1e-15);
    }

    #[test]
    fn memory_keeps_the_newest_pairs() {
        let mut m = Memory::new(2);
        for k in 1..=3 {
            m.push(vec![k as f64], vec![1.0], k as f64);
        }
        let s: Vec<f64> = m.pairs.iter().map(|p| p.0[0]).collect();
        assert_eq!(s, vec![2.0, 3.0]);
        let mut none = Memory::new(0);
        none.push(vec![1.0], vec![1.0], 1.0);
        assert!(none.is_empty());
    }
}
