//! Generic minimisers (L-BFGS, FIRE) over an objective on a manifold. They know nothing about
//! particles: the objective owns its state, moves it along tangent vectors (a retraction, e.g.
//! translations plus rotation vectors composed onto quaternions), and reports value and gradient
//! in those tangent coordinates.
//!
//! One entry for both: [`Minimizer::minimize`], implemented by [`LbfgsParams`], [`FireParams`]
//! and the run-time choice [`Algorithm`]. Every run stops on one of the [`StopCriteria`] and says
//! which in its [`Minimization`]; a failure (a line search that finds no acceptable step, a non-finite
//! value) is a [`StopReason`] like any other, never hidden behind a "converged" flag. On return
//! the objective is left at the state whose value and gradient the report gives.
//!
//! Everything here is deterministic: no randomness and no threads (the objective may use threads
//! inside `value_grad`, as long as its sums are deterministic).
//!
//! | method | file | evaluations per iteration | reference |
//! |---|---|---|---|
//! | L-BFGS | `lbfgs.rs` | ≥ 1 (line search) | Nocedal & Wright (2006) Alg. 7.4/7.5; line search Alg. 3.5/3.6 |
//! | FIRE | `fire.rs` | 1 | Bitzek et al. (2006); FIRE 2.0 of Guénolé et al. (2020) |

pub mod fire;
pub mod lbfgs;

pub use fire::FireParams;
pub use lbfgs::LbfgsParams;

use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::fmt;

/// A function to minimise, with its own state.
///
/// Contract the minimisers rely on: the gradient is the derivative along the retraction,
/// d/dt f(retract(x, t·v)) at t = 0 equals ⟨grad f(x), v⟩ for every tangent vector v. The line
/// search of L-BFGS also takes ⟨grad f(retract(x, α·d)), d⟩ as the slope at α, and L-BFGS and FIRE
/// compare tangent vectors taken at different states coordinate by coordinate; both are exact when
/// the coordinates do not depend on the state along a ray (translations; rotation vectors in the
/// lab frame with q ← exp(θ/2) ⊗ q), and good approximations for any smooth retraction.
///
/// A non-finite value or gradient at a trial point is taken as a step too far: L-BFGS shortens
/// its step, FIRE returns to its last finite point with a shorter time step. Only at the start
/// point, or after many such retries (FIRE), does the run stop with [`StopReason::NonFinite`].
pub trait Objective {
    /// A snapshot of the state, to return to (line searches, rejected steps).
    type State: Clone;
    /// Number of tangent coordinates.
    fn dim(&self) -> usize;
    fn state(&self) -> Self::State;
    fn set_state(&mut self, s: &Self::State);
    /// Moves the current state along the tangent vector `delta` (a retraction).
    fn retract(&mut self, delta: &[f64]);
    /// Value and gradient (tangent coordinates) at the current state.
    fn value_grad(&mut self, grad: &mut [f64]) -> f64;
    /// Replaces v by M⁻¹v for a symmetric positive definite approximation M of the Hessian at
    /// the current state, and returns true; false (v untouched) when the objective has none.
    /// L-BFGS takes M⁻¹ as its initial inverse Hessian.
    fn precondition(&mut self, _v: &mut [f64]) -> bool {
        false
    }
    /// The objective's own stopping test, asked at the start point and at every accepted point
    /// right after evaluating it (not where FIRE returns to its last finite point), once none of
    /// the [`StopCriteria`] holds: true ends the run there with [`StopReason::ObjectiveTest`]. It
    /// must not change the state, so a run it never stops is the same, bit for bit, as one
    /// without it. Default: never.
    fn stop_here(&mut self, _value: f64, _grad: &[f64]) -> bool {
        false
    }
}

/// A norm over tangent coordinates (gradients, steps).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Norm {
    /// max_i |v_i|: bounds every coordinate, independent of the dimension (a force-balance or
    /// per-particle displacement test).
    MaxAbs,
    /// sqrt(Σ v_i² / n): a typical coordinate, independent of the dimension.
    Rms,
    /// sqrt(Σ v_i²): the plain Euclidean length, which grows like √n.
    Euclidean,
}

impl Norm {
    /// The norm of `v`; 0 for an empty vector.
    pub fn of(self, v: &[f64]) -> f64 {
        match self {
            Norm::MaxAbs => v.iter().fold(0.0, |m: f64, x| m.max(x.abs())),
            Norm::Rms if v.is_empty() => 0.0,
            Norm::Rms => (dot(v, v) / v.len() as f64).sqrt(),
            Norm::Euclidean => dot(v, v).sqrt(),
        }
    }
}

/// When to stop. Every test is checked at the start point and after every iteration, in the
/// order of the fields; the first that holds is the [`StopReason`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StopCriteria {
    /// Stop when the value is ≤ this (objective's units). Jamming uses it as "unjammed":
    /// U/N < U_tol, i.e. `value_tol = N·U_tol` for the total energy. Default `None` (off).
    pub value_tol: Option<f64>,
    /// Stop when the gradient, measured in [`StopCriteria::grad_norm`], is ≤ this (objective's
    /// gradient units, value per tangent unit). Default 1e-10.
    pub grad_tol: f64,
    /// The norm of the gradient test. Default [`Norm::MaxAbs`]: the largest single force or
    /// torque component, which does not dilute one unbalanced particle among many balanced ones.
    /// The report gives both max-abs and RMS whatever this is.
    pub grad_norm: Norm,
    /// Stalled: stop when, over the last [`StopCriteria::stall_window`] iterations, the best value
    /// found so far improved by no more than this fraction of its magnitude,
    /// best_{k−w} − best_k ≤ tol · max(|best_{k−w}|, |best_k|), *and* so did the smallest
    /// gradient norm (in [`StopCriteria::grad_norm`]) found so far. Dimensionless.
    ///
    /// Why the gradient too: near a minimum with a nonzero value (a jammed packing) the value
    /// stops resolving progress once the gradient is about √ε·(value·curvature)^½, long before
    /// `grad_tol`, while the gradient, computed without that cancellation, keeps improving; a
    /// value-only test would stop a converging run there as "stalled". The default, Some(1e-14)
    /// (about 45 ulp over the window), fires only when neither has changed at double precision;
    /// `None` turns the test off.
    pub rel_decrease_tol: Option<f64>,
    /// The window w (iterations) of the stall test; 0 is taken as 1. Default 100: FIRE's value and
    /// gradient are not monotone, and with a small time step one swing of its damped dynamics
    /// spans tens of iterations. (L-BFGS usually ends on its line search first when truly stuck.)
    pub stall_window: usize,
    /// Stop after this many iterations (accepted L-BFGS steps, FIRE MD steps). Default 100 000.
    pub max_iterations: usize,
    /// Stop once this many value-and-gradient evaluations have been spent, the start point
    /// included; a line search cut short by it returns to its start point. Default 1 000 000.
    pub max_evaluations: usize,
}

impl Default for StopCriteria {
    fn default() -> Self {
        StopCriteria {
            value_tol: None,
            grad_tol: 1e-10,
            grad_norm: Norm::MaxAbs,
            rel_decrease_tol: Some(1e-14),
            stall_window: 100,
            max_iterations: 100_000,
            max_evaluations: 1_000_000,
        }
    }
}

/// Why a run stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The value fell to [`StopCriteria::value_tol`].
    ValueTolerance,
    /// The gradient norm fell to [`StopCriteria::grad_tol`].
    GradientTolerance,
    /// Neither the best value nor the smallest gradient norm improved over the stall window
    /// ([`StopCriteria::rel_decrease_tol`]), or FIRE met more
    /// than [`FireParams::max_uphill`] uphill steps in a row. Not a certified minimum: check the
    /// gradient norms in the report.
    Stalled,
    /// [`StopCriteria::max_iterations`] reached.
    MaxIterations,
    /// [`StopCriteria::max_evaluations`] reached.
    MaxEvaluations,
    /// L-BFGS found no step satisfying its line-search conditions, also after a restart from
    /// steepest descent. The state is the start point of the failed search. Usually the gradient
    /// is inconsistent with the value, the objective is not smooth, or the value is at rounding
    /// level.
    LineSearchFailed,
    /// The objective returned a non-finite value or gradient at the start point, or (FIRE) at
    /// every one of many successively shorter steps. The state is the last finite point.
    NonFinite,
    /// The objective's own test held ([`Objective::stop_here`]). What it certifies is the
    /// objective's to say.
    ObjectiveTest,
}

impl StopReason {
    /// True for the two tolerances that certify the result (value or gradient small enough).
    pub fn is_converged(self) -> bool {
        matches!(
            self,
            StopReason::ValueTolerance | StopReason::GradientTolerance
        )
    }

    pub fn name(self) -> &'static str {
        match self {
            StopReason::ValueTolerance => "value_tolerance",
            StopReason::GradientTolerance => "gradient_tolerance",
            StopReason::Stalled => "stalled",
            StopReason::MaxIterations => "max_iterations",
            StopReason::MaxEvaluations => "max_evaluations",
            StopReason::LineSearchFailed => "line_search_failed",
            StopReason::NonFinite => "non_finite",
            StopReason::ObjectiveTest => "objective_test",
        }
    }
}

impl fmt::Display for StopReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The outcome of one run. The objective is left at the state these numbers describe.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Minimization {
    pub reason: StopReason,
    /// Value at the final state.
    pub value: f64,
    /// max_i |g_i| at the final state.
    pub grad_max_abs: f64,
    /// sqrt(Σ g_i² / n) at the final state.
    pub grad_rms: f64,
    /// Iterations done (accepted L-BFGS steps, FIRE MD steps).
    pub iterations: usize,
    /// Value-and-gradient evaluations, the start point included.
    pub evaluations: usize,
    /// L-BFGS: memory resets to steepest descent. FIRE: uphill events (velocity zeroed).
    pub restarts: usize,
}

impl Minimization {
    /// True if the run stopped on a value or gradient tolerance.
    pub fn converged(&self) -> bool {
        self.reason.is_converged()
    }
}

/// A minimiser: drives `obj` from its current state toward a minimum until `stop` says so.
pub trait Minimizer {
    fn minimize<O: Objective>(&self, obj: &mut O, stop: &StopCriteria) -> Minimization;
}

/// A minimiser chosen at run time (configuration files, CLI).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Algorithm {
    Lbfgs(LbfgsParams),
    Fire(FireParams),
}

impl Algorithm {
    /// The method's name for messages: "L-BFGS" or "FIRE".
    pub fn label(&self) -> &'static str {
        match self {
            Algorithm::Lbfgs(_) => "L-BFGS",
            Algorithm::Fire(_) => "FIRE",
        }
    }
}

impl Default for Algorithm {
    /// L-BFGS, the paper's minimiser for Protocol 1.
    fn default() -> Self {
        Algorithm::Lbfgs(LbfgsParams::default())
    }
}

impl Minimizer for Algorithm {
    fn minimize<O: Objective>(&self, obj: &mut O, stop: &StopCriteria) -> Minimization {
        match self {
            Algorithm::Lbfgs(p) => p.minimize(obj, stop),
            Algorithm::Fire(p) => p.minimize(obj, stop),
        }
    }
}

/// Bookkeeping shared by the minimisers: counts evaluations and iterations and applies the
/// [`StopCriteria`], so both methods stop on exactly the same tests.
struct Monitor<'a> {
    stop: &'a StopCriteria,
    evaluations: usize,
    iterations: usize,
    restarts: usize,
    /// Running minima of the value and of the gradient norm after each of the last
    /// `stall_window + 1` checks.
    best: VecDeque<(f64, f64)>,
}

impl<'a> Monitor<'a> {
    fn new(stop: &'a StopCriteria) -> Self {
        Monitor {
            stop,
            evaluations: 0,
            iterations: 0,
            restarts: 0,
            best: VecDeque::with_capacity(stop.stall_window.max(1) + 1),
        }
    }

    /// One counted evaluation at the objective's current state.
    fn evaluate<O: Objective>(&mut self, obj: &mut O, grad: &mut [f64]) -> f64 {
        self.evaluations += 1;
        obj.value_grad(grad)
    }

    /// Evaluates the start point and applies the stop criteria there: `Err` is the report of a
    /// run that ends before its first iteration (non-finite start, or already converged).
    fn start<O: Objective>(&mut self, obj: &mut O, grad: &mut [f64]) -> Result<f64, Minimization> {
        let f = self.evaluate(obj, grad);
        if !all_finite(f, grad) {
            return Err(self.report(StopReason::NonFinite, f, grad));
        }
        if let Some(reason) = self.check_evaluated(obj, f, grad) {
            return Err(self.report(reason, f, grad));
        }
        Ok(f)
    }

    /// Whether another evaluation is allowed.
    fn can_evaluate(&self) -> bool {
        self.evaluations < self.stop.max_evaluations
    }

    /// Applies the stop criteria to the point (value, grad), the start point or the point after
    /// iteration `self.iterations`.
    fn check(&mut self, value: f64, grad: &[f64]) -> Option<StopReason> {
        let stop = self.stop;
        if stop.value_tol.is_some_and(|tol| value <= tol) {
            return Some(StopReason::ValueTolerance);
        }
        let grad_norm = stop.grad_norm.of(grad);
        if grad_norm <= stop.grad_tol {
            return Some(StopReason::GradientTolerance);
        }
        let window = stop.stall_window.max(1);
        let best = self.best.back().map_or((value, grad_norm), |&(v, g)| {
            (v.min(value), g.min(grad_norm))
        });
        self.best.push_back(best);
        if self.best.len() > window + 1 {
            self.best.pop_front();
        }
        if let Some(tol) = stop.rel_decrease_tol {
            if self.best.len() == window + 1 {
                let no_progress = |old: f64, new: f64| old - new <= tol * old.abs().max(new.abs());
                let (old_value, old_grad) = self.best[0];
                if no_progress(old_value, best.0) && no_progress(old_grad, best.1) {
                    return Some(StopReason::Stalled);
                }
            }
        }
        if self.iterations >= stop.max_iterations {
            return Some(StopReason::MaxIterations);
        }
        if !self.can_evaluate() {
            return Some(StopReason::MaxEvaluations);
        }
        None
    }

    /// [`Monitor::check`], then the objective's own test, at the point the objective has just
    /// evaluated (its state and any data it keeps from the evaluation belong to this point).
    fn check_evaluated<O: Objective>(
        &mut self,
        obj: &mut O,
        value: f64,
        grad: &[f64],
    ) -> Option<StopReason> {
        self.check(value, grad).or_else(|| {
            obj.stop_here(value, grad)
                .then_some(StopReason::ObjectiveTest)
        })
    }

    fn report(&self, reason: StopReason, value: f64, grad: &[f64]) -> Minimization {
        Minimization {
            reason,
            value,
            grad_max_abs: Norm::MaxAbs.of(grad),
            grad_rms: Norm::Rms.of(grad),
            iterations: self.iterations,
            evaluations: self.evaluations,
            restarts: self.restarts,
        }
    }
}

/// aᵀb with eight partial sums (a fixed order, so the same bits every time): a single running
/// sum is bound by the latency of one addition per element, eight independent ones vectorise.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "dot of vectors of different lengths");
    const LANES: usize = 8;
    let (ca, cb) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    let mut acc = [0.0; LANES];
    for (x, y) in ca.zip(cb) {
        for k in 0..LANES {
            acc[k] += x[k] * y[k];
        }
    }
    acc.iter().sum::<f64>() + tail
}

fn all_finite(value: f64, grad: &[f64]) -> bool {
    value.is_finite() && grad.iter().all(|g| g.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The eight-lane dot product equals the plain sum to rounding (≤ n ε Σ|a_i b_i|), for
    /// lengths with and without a remainder, and exactly on integers.
    #[test]
    fn dot_matches_the_plain_sum() {
        for n in [0, 1, 7, 8, 9, 100, 1203] {
            let a: Vec<f64> = (0..n).map(|i| ((i * 37 % 11) as f64 - 5.0) * 0.3).collect();
            let b: Vec<f64> = (0..n).map(|i| ((i * 13 % 7) as f64 - 3.0) / 7.0).collect();
            let plain: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            let bound: f64 = a.iter().zip(&b).map(|(x, y)| (x * y).abs()).sum();
            assert!(
                (dot(&a, &b) - plain).abs() <= n as f64 * f64::EPSILON * bound,
                "n = {n}"
            );
            let ia: Vec<f64> = (0..n).map(|i| (i % 5) as f64).collect();
            let exact: f64 = ia.iter().map(|x| x * x).sum();
            assert_eq!(dot(&ia, &ia), exact);
        }
    }

    #[test]
    fn norms() {
        let v = [3.0, -4.0];
        assert_eq!(Norm::MaxAbs.of(&v), 4.0);
        assert_eq!(Norm::Euclidean.of(&v), 5.0);
        assert!((Norm::Rms.of(&v) - 12.5f64.sqrt()).abs() < 1e-15);
        assert_eq!(Norm::Rms.of(&[]), 0.0);
        assert_eq!(Norm::MaxAbs.of(&[]), 0.0);
    }

    #[test]
    fn stall_uses_running_minimum_over_window() {
        let stop = StopCriteria {
            stall_window: 2,
            rel_decrease_tol: Some(1e-3),
            ..StopCriteria::default()
        };
        let mut mon = Monitor::new(&stop);
        let g = [1.0];
        assert_eq!(mon.check(1.0, &g), None);
        assert_eq!(mon.check(0.5, &g), None);
        // A rise does not count as progress, but the window still holds the drop 1.0 → 0.5.
        assert_eq!(mon.check(2.0, &g), None);
        // Best 0.5 two checks ago and now, gradient unchanged: stalled.
        assert_eq!(mon.check(0.7, &g), Some(StopReason::Stalled));
        // The value at its floor while the gradient keeps shrinking is progress.
        let mut mon = Monitor::new(&stop);
        for k in 0..10 {
            let g = [0.5f64.powi(k)];
            assert_eq!(mon.check(1.0, &g), None);
        }
    }

    #[test]
    fn serde_round_trip() {
        let m = Algorithm::Fire(FireParams::default());
        let json = serde_json::to_string(&m).unwrap();
        let back: Algorithm = serde_json::from_str(&json).unwrap();
        assert_eq!(m, back);
        let s = StopCriteria::default();
        let back: StopCriteria = serde_json::from_str(&serde_json::to_string(&s).unwrap()).unwrap();
        assert_eq!(s, back);
    }
}
