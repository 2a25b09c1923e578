//! One minimisation of the compression, to a verdict: unjammed (U/N < U_tol), jammed (the
//! force balance below Δ with U/N > U_tol, or, after every round, the cusp-limited verdict of
//! aligned faces: `policy::cusp_limited`), or unresolved (an error naming what ran).
//!
//! A stalled minimiser looks jammed (physics.md), so force balance is tested on the actual
//! gradient, and a minimiser that stalls or fails its line search hands over to the second one
//! (`Minimisers::confirm`). The gradient tolerance given to the minimiser is derived from the
//! current mean contact force (`round_stop`) and re-derived each round, up to
//! [`MINIMISATION_ROUNDS`] rounds. Optionally the minimiser stops at the first point it
//! accepts where the jammed criterion holds (`Criterion::stop_at_balance`), or the fast phase's
//! looser overshoot test.

use super::objective::{BalanceTest, EnergyObjective, Verdict};
use super::params::{Criterion, Minimisers, MINIMISATION_ROUNDS};
use super::policy::{cusp_limited, RoundsEnd, ALIGNED_TILT};
use crate::contact::ContactError;
use crate::energy::{aligned_faces, force_balance, PairContact, System};
use crate::minimize::{Algorithm, Minimization, Minimizer, Norm, StopCriteria, StopReason};

/// Why the compression to jamming failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProtocolError {
    #[error("contact solver failed during minimisation: {0}")]
    Contact(#[from] ContactError),
    #[error("minimisation at φ = {phi:.6} ended without overlap removal or force balance ({reason}; U/N = {u_per_particle:e}, force balance {balance:e}) after {tried}")]
    Unresolved {
        phi: f64,
        reason: StopReason,
        u_per_particle: f64,
        balance: f64,
        /// The rounds and minimisers that ran, e.g. "8 rounds of FIRE alone, at most 20000
        /// iterations each".
        tried: String,
    },
    #[error(
        "at φ = {phi:.4} particle {particle} touches its own periodic image: the box (L = {length:.4}) \
         is narrower than the particle (bounding diameter {diameter:.4}); use more particles \
         (N ≥ {n_min} keeps the box wider than the particle up to φ = 1)"
    )]
    SelfImage {
        phi: f64,
        particle: usize,
        length: f64,
        diameter: f64,
        n_min: usize,
    },
    #[error("no jamming onset within {0} compression steps")]
    TooManySteps(usize),
    #[error("invalid protocol parameters: {0}")]
    BadParams(String),
}

/// The state one minimisation ended at, and its verdict.
#[derive(Clone, Debug)]
pub struct Relaxation {
    pub u_per_particle: f64,
    pub jammed: bool,
    pub balance: f64,
    pub reason: StopReason,
    pub evaluations: usize,
    /// Judged jammed by the overshoot test (balanced to its looser threshold only).
    pub overshoot: bool,
    /// Judged jammed by the cusp-limited verdict (`policy::cusp_limited`).
    pub cusp_limited: bool,
}

/// Minimises `system` to a verdict under `criterion` (module docs); `overshoot` is the fast
/// phase's early test, if any.
pub fn relax(
    system: &mut System,
    minimisers: &Minimisers,
    criterion: &Criterion,
    overshoot: Option<BalanceTest>,
) -> Result<Relaxation, ProtocolError> {
    let n = system.n() as f64;
    let k = system.coords_per_particle();
    let mut grad = vec![0.0; system.n() * k];
    let mut evaluations = 0;
    let mut reason = StopReason::MaxIterations;
    let mut second = false;
    let mut used = [false; 2];
    let mut u_start = [0.0; MINIMISATION_ROUNDS + 1];
    // the jammed criterion at the points the minimiser accepts (not for spheres: docs/protocol.md)
    let stop_test =
        (criterion.stop_at_balance && !system.shape.is_sphere()).then_some(BalanceTest {
            force_balance_tol: criterion.force_balance_tol,
            u_min: criterion.u_tol,
        });
    for round in 0..=MINIMISATION_ROUNDS {
        let u = system.energy_grad(&mut grad)?;
        let contacts = system.last_contacts();
        let balance = force_balance(&grad, k, contacts);
        let verdict = |jammed| Relaxation {
            u_per_particle: u / n,
            jammed,
            balance,
            reason,
            evaluations,
            overshoot: false,
            cusp_limited: false,
        };
        u_start[round] = u;
        if u / n < criterion.u_tol {
            return Ok(verdict(false));
        }
        if round > 0 && balance < criterion.force_balance_tol {
            return Ok(verdict(true));
        }
        if round == MINIMISATION_ROUNDS {
            let end = RoundsEnd {
                u_per_particle: u / n,
                drop: (u_start[MINIMISATION_ROUNDS / 2] - u) / u,
                balance,
                aligned: aligned_faces(&system.orientations, contacts, ALIGNED_TILT),
            };
            if criterion.cusp_limited
                && used == [true, true]
                && cusp_limited(system.shape.p(), criterion, &end)
            {
                return Ok(Relaxation {
                    cusp_limited: true,
                    ..verdict(true)
                });
            }
            return Err(ProtocolError::Unresolved {
                phi: system.phi(),
                reason,
                u_per_particle: u / n,
                balance,
                tried: tried(minimisers, used),
            });
        }
        let stop = round_stop(criterion, contacts, n, k, minimisers.max_iterations);
        let method = if second {
            minimisers.confirm
        } else {
            minimisers.minimizer
        };
        used[second as usize] = true;
        let (report, stopped) =
            run_round(system, method, minimisers, &stop, (stop_test, overshoot))?;
        evaluations += report.evaluations;
        if let Some(v) = stopped {
            return Ok(Relaxation {
                u_per_particle: report.value / n,
                jammed: true,
                balance: v.balance,
                reason: report.reason,
                evaluations,
                overshoot: v.overshoot,
                cusp_limited: false,
            });
        }
        reason = report.reason;
        second = hand_over(reason, second);
    }
    unreachable!("the loop returns at round MINIMISATION_ROUNDS")
}

/// One round of `method` from the current state, with the stop tests (the criterion, the
/// overshoot test); the verdict of the test that ended it, if one did.
fn run_round(
    system: &mut System,
    method: Algorithm,
    minimisers: &Minimisers,
    stop: &StopCriteria,
    (criterion, overshoot): (Option<BalanceTest>, Option<BalanceTest>),
) -> Result<(Minimization, Option<Verdict>), ProtocolError> {
    // spheres are not preconditioned: with their closed-form pair solve the factor costs as
    // much as the evaluations it saves (docs/protocol.md)
    let preconditioner = minimisers
        .preconditioner
        .filter(|_| !system.shape.is_sphere());
    let mut obj = EnergyObjective::new(system)
        .with_preconditioner(preconditioner)
        .with_stop_tests(criterion, overshoot);
    let report = method.minimize(&mut obj, stop);
    if let Some(e) = obj.failure.take() {
        return Err(e.into());
    }
    let verdict = (report.reason == StopReason::ObjectiveTest)
        .then(|| obj.verdict.expect("a stop test records its verdict"));
    Ok((report, verdict))
}

/// The minimiser's stop for one round. An RMS gradient t = Δ f̄ / (2√k) over the n·k
/// coordinates bounds the mean net force over the m particles with contacts by
/// √(n/m)·√k·t ≈ Δ f̄ / 2 (Cauchy–Schwarz); the margin absorbs the change of the mean contact
/// force f̄ during the round and a few contact-free particles. A max-abs test would bound every
/// particle, which the paper's mean criterion does not ask, at several times the iterations
/// near onset. The criterion itself is re-checked on the state the round ends at.
fn round_stop(
    criterion: &Criterion,
    contacts: &[PairContact],
    n: f64,
    k: usize,
    max_iterations: usize,
) -> StopCriteria {
    let mean_f = contacts
        .iter()
        .map(|c| c.interaction.force_i.norm())
        .sum::<f64>()
        / contacts.len().max(1) as f64;
    StopCriteria {
        value_tol: Some(n * criterion.u_tol),
        grad_tol: 0.5 * criterion.force_balance_tol * mean_f / (k as f64).sqrt(),
        grad_norm: Norm::Rms,
        max_iterations,
        ..StopCriteria::default()
    }
}

/// Whether the next round runs the second minimiser. Stalls and failed line searches go to the
/// other minimiser; tolerances, and a round cut off by its iteration limit, to another round of
/// the same one (near onset L-BFGS converges slowly but steadily, and a switch to FIRE there
/// spends a round for nothing).
fn hand_over(reason: StopReason, second: bool) -> bool {
    match reason {
        StopReason::ValueTolerance | StopReason::GradientTolerance => false,
        StopReason::MaxIterations | StopReason::MaxEvaluations | StopReason::ObjectiveTest => {
            second
        }
        StopReason::Stalled | StopReason::LineSearchFailed | StopReason::NonFinite => !second,
    }
}

/// What ran, for the unresolved error: "8 rounds of L-BFGS and FIRE, at most 20000 iterations
/// each".
fn tried(minimisers: &Minimisers, used: [bool; 2]) -> String {
    let names = match used {
        [true, true] => format!(
            "{} and {}",
            minimisers.minimizer.label(),
            minimisers.confirm.label()
        ),
        [false, true] => format!("{} alone", minimisers.confirm.label()),
        _ => format!("{} alone", minimisers.minimizer.label()),
    };
    format!(
        "{MINIMISATION_ROUNDS} rounds of {names}, at most {} iterations each",
        minimisers.max_iterations
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A stall hands over to the other minimiser and back; a limit keeps the current one.
    #[test]
    fn stalls_hand_over_and_limits_do_not() {
        assert!(hand_over(StopReason::Stalled, false));
        assert!(!hand_over(StopReason::LineSearchFailed, true));
        assert!(hand_over(StopReason::MaxIterations, true));
        assert!(!hand_over(StopReason::MaxIterations, false));
        assert!(!hand_over(StopReason::GradientTolerance, true));
    }

    #[test]
    fn tried_names_what_ran() {
        let m = Minimisers::default();
        assert_eq!(
            tried(&m, [true, true]),
            "8 rounds of L-BFGS and FIRE, at most 20000 iterations each"
        );
        assert_eq!(
            tried(&m, [false, true]),
            "8 rounds of FIRE alone, at most 20000 iterations each"
        );
    }
}
