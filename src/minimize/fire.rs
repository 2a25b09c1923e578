//! FIRE, the fast inertial relaxation engine: damped molecular dynamics with unit masses on the
//! force F = −grad, whose velocity is steered toward the force and whose time step grows while
//! the motion goes downhill and is cut (with the velocity zeroed) when it turns uphill.
//!
//! Bitzek, Koskinen, Gähler, Moseler & Gumbsch, PRL 97, 170201 (2006), with the changes of
//! FIRE 2.0, Guénolé et al., Comput. Mater. Sci. 175, 109584 (2020): semi-implicit Euler
//! integration, a half step back on an uphill event, no time-step changes during the first
//! N_delay steps, a minimum time step and a cap on consecutive uphill steps. [`FireParams`]'s
//! `Default` is FIRE 2.0 with that paper's recommended values; [`FireParams::bitzek2006`] switches
//! the 2.0 changes off (keeping the Euler integrator).
//!
//! One step, at the state x with force F and velocity v (P = F·v):
//! 1. P > 0 (downhill): after more than N_delay downhill steps in a row, Δt ← min(f_inc Δt,
//!    Δt_max) and α ← f_α α.
//! 2. P ≤ 0 (uphill): unless within the initial delay, Δt ← f_dec Δt (not below Δt_min) and
//!    α ← α_start; then x ← retract(x, −Δt v/2) (the half step back) and v ← 0. More than
//!    `max_uphill` uphill steps in a row end the run as [`StopReason::Stalled`].
//! 3. v ← v + Δt F; v ← (1 − α) v + α |v| F/|F|; x ← retract(x, Δt v); evaluate F.
//!
//! The velocity lives in tangent coordinates and is carried unchanged from one state to the next
//! (see the contract on [`Objective`]). The state at the start has v = 0, which counts as neither
//! downhill nor uphill. FIRE reads only the gradient; the value is used by the stop criteria.

use super::{
    all_finite, dot, Minimization, Minimizer, Monitor, Norm, Objective, StopCriteria, StopReason,
};
use serde::{Deserialize, Serialize};

/// Consecutive non-finite evaluations (each retried from the last finite point with half the time
/// step and zero velocity) after which a run stops with [`StopReason::NonFinite`].
const MAX_NON_FINITE: usize = 30;

/// FIRE settings. Times are in the objective's time unit with unit masses: a step moves
/// Δt² × (gradient units) in tangent units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FireParams {
    /// Initial time step Δt (the "MD time step" Δt_MD the papers scale the others by).
    /// Default 0.1 (as jax-md's `fire_descent`).
    pub dt_start: f64,
    /// Largest time step Δt_max. Default 1.0 = 10 Δt_start (Bitzek 2006 and Guénolé 2020 both
    /// recommend about 10 Δt_MD).
    pub dt_max: f64,
    /// Smallest time step Δt_min an uphill event may cut to (FIRE 2.0). Default 0.002 =
    /// 0.02 Δt_start (Guénolé 2020); 0 in [`FireParams::bitzek2006`].
    pub dt_min: f64,
    /// Downhill steps in a row before Δt may grow and α shrink; also the length of the initial
    /// delay. N_min in Bitzek 2006 (5), N_delay in Guénolé 2020. Default 20 (Guénolé 2020).
    pub n_delay: usize,
    /// Time-step growth factor f_inc. Default 1.1 (Bitzek 2006).
    pub f_inc: f64,
    /// Time-step cut factor f_dec on an uphill event. Default 0.5 (Bitzek 2006).
    pub f_dec: f64,
    /// Mixing α after an uphill event (and at the start). Dimensionless. Default 0.25
    /// (Guénolé 2020); Bitzek 2006 used 0.1.
    pub alpha_start: f64,
    /// Mixing decay factor f_α per downhill step past the delay. Default 0.99 (Bitzek 2006).
    pub f_alpha: f64,
    /// Stop (as [`StopReason::Stalled`]) after more than this many uphill steps in a row
    /// (N_P<0,max, FIRE 2.0). Default 2000 (Guénolé 2020); `usize::MAX` in
    /// [`FireParams::bitzek2006`].
    pub max_uphill: usize,
    /// No time-step cut and no α reset during the first `n_delay` steps (FIRE 2.0's
    /// "initialdelay"). Default true.
    pub initial_delay: bool,
    /// Step back by Δt v/2 on an uphill event (FIRE 2.0), undoing part of the step that
    /// overshot. Default true.
    pub half_step_back: bool,
    /// Largest displacement per step (tangent units, in [`FireParams::max_step_norm`]); a longer
    /// step Δt v is scaled down for that step only. Default `None` (no cap).
    pub max_step: Option<f64>,
    /// The norm of [`FireParams::max_step`]. Default [`Norm::MaxAbs`].
    pub max_step_norm: Norm,
}

impl Default for FireParams {
    /// FIRE 2.0 (Guénolé et al. 2020) with its recommended parameters.
    fn default() -> Self {
        FireParams {
            dt_start: 0.1,
            dt_max: 1.0,
            dt_min: 0.002,
            n_delay: 20,
            f_inc: 1.1,
            f_dec: 0.5,
            alpha_start: 0.25,
            f_alpha: 0.99,
            max_uphill: 2000,
            initial_delay: true,
            half_step_back: true,
            max_step: None,
            max_step_norm: Norm::MaxAbs,
        }
    }
}

impl FireParams {
    /// These settings with the time steps rescaled to an MD step `dt` as the papers prescribe:
    /// Δt_start = dt, Δt_max = 10 dt, Δt_min = 0.02 dt (if it was nonzero). FIRE is stable only
    /// if dt is below about 2/√λ_max, λ_max the largest Hessian eigenvalue (unit masses), and the
    /// FIRE 2.0 initial delay does not cut the step in the first `n_delay` steps, so pick dt for
    /// the stiffest part of the problem.
    pub fn with_time_step(self, dt: f64) -> Self {
        FireParams {
            dt_start: dt,
            dt_max: 10.0 * dt,
            dt_min: if self.dt_min > 0.0 { 0.02 * dt } else { 0.0 },
            ..self
        }
    }

    /// The original FIRE of Bitzek et al., PRL 97, 170201 (2006): N_min = 5, f_inc = 1.1,
    /// f_dec = 0.5, α_start = 0.1, f_α = 0.99, Δt_max = 10 Δt, without the FIRE 2.0 additions.
    /// The integrator stays semi-implicit Euler (the paper used velocity Verlet).
    pub fn bitzek2006() -> Self {
        FireParams {
            dt_min: 0.0,
            n_delay: 5,
            alpha_start: 0.1,
            max_uphill: usize::MAX,
            initial_delay: false,
            half_step_back: false,
            ..FireParams::default()
        }
    }
}

impl Minimizer for FireParams {
    fn minimize<O: Objective>(&self, obj: &mut O, stop: &StopCriteria) -> Minimization {
        let n = obj.dim();
        let mut mon = Monitor::new(stop);
        let mut g = vec![0.0; n];
        let mut f = match mon.start(obj, &mut g) {
            Ok(f) => f,
            Err(report) => return report,
        };
        let mut v = vec![0.0; n];
        let mut g_new = vec![0.0; n];
        let mut step = vec![0.0; n];
        let mut dt = self.dt_start;
        let mut alpha = self.alpha_start;
        let mut downhill = 0usize;
        let mut uphill = 0usize;
        let mut non_finite = 0usize;
        loop {
            // The last finite point, to return to if the step lands on a non-finite one.
            let last = obj.state();
            let power = -dot(&g, &v);
            if power > 0.0 {
                downhill += 1;
                uphill = 0;
                if downhill > self.n_delay {
                    dt = (dt * self.f_inc).min(self.dt_max);
                    alpha *= self.f_alpha;
                }
            } else if v.iter().any(|&vi| vi != 0.0) {
                downhill = 0;
                uphill += 1;
                if uphill > self.max_uphill {
                    return mon.report(StopReason::Stalled, f, &g);
                }
                mon.restarts += 1;
                if !(self.initial_delay && mon.iterations < self.n_delay) {
                    if dt * self.f_dec >= self.dt_min {
                        dt *= self.f_dec;
                    }
                    alpha = self.alpha_start;
                }
                if self.half_step_back {
                    step.iter_mut()
                        .zip(&v)
                        .for_each(|(si, vi)| *si = -0.5 * dt * vi);
                    self.cap(&mut step);
                    obj.retract(&step);
                }
                v.fill(0.0);
            }
            // Semi-implicit Euler with FIRE mixing, on the force F = −g at the last evaluation.
            v.iter_mut().zip(&g).for_each(|(vi, gi)| *vi -= dt * gi);
            let g_norm = Norm::Euclidean.of(&g);
            if g_norm > 0.0 {
                let mix = alpha * Norm::Euclidean.of(&v) / g_norm;
                v.iter_mut()
                    .zip(&g)
                    .for_each(|(vi, gi)| *vi = (1.0 - alpha) * *vi - mix * gi);
            }
            step.iter_mut().zip(&v).for_each(|(si, vi)| *si = dt * vi);
            self.cap(&mut step);
            obj.retract(&step);
            let f_new = mon.evaluate(obj, &mut g_new);
            mon.iterations += 1;
            let fresh = all_finite(f_new, &g_new);
            if fresh {
                non_finite = 0;
                f = f_new;
                std::mem::swap(&mut g, &mut g_new);
            } else {
                // Back to the last finite point, at rest, with a shorter step.
                non_finite += 1;
                obj.set_state(&last);
                if non_finite > MAX_NON_FINITE {
                    return mon.report(StopReason::NonFinite, f, &g);
                }
                v.fill(0.0);
                dt *= self.f_dec;
                alpha = self.alpha_start;
                downhill = 0;
                mon.restarts += 1;
            }
            // the objective's own test only where (f, g) is its latest evaluation, not after a
            // return to the last finite point
            let reason = if fresh {
                mon.check_evaluated(obj, f, &g)
            } else {
                mon.check(f, &g)
            };
            if let Some(reason) = reason {
                return mon.report(reason, f, &g);
            }
        }
    }
}

impl FireParams {
    /// Scales `step` down to [`FireParams::max_step`] if it is longer.
    fn cap(&self, step: &mut [f64]) {
        if let Some(max) = self.max_step {
            let len = self.max_step_norm.of(step);
            if len > max {
                let k = max / len;
                step.iter_mut().for_each(|s| *s *= k);
            }
        }
    }
}
