//! The system energy as a minimiser objective. A contact-solver failure inside an evaluation is
//! kept (the first one) and reported as an infinite energy, so that the minimiser stops; the
//! protocol then turns it into an error: it is never hidden. Optionally it preconditions L-BFGS
//! with the Gauss–Newton Hessian of its current contacts (`energy::gauss_newton`), and it can
//! end a minimisation at the first point where a force-balance verdict holds ([`BalanceTest`]):
//! the paper's jammed criterion, and the fast phase's looser overshoot test.

use crate::contact::ContactError;
use crate::energy::{force_balance, GaussNewton, GaussNewtonParams, System};
use crate::minimize::Objective;
use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// A jammed verdict: U/N > `u_min` and ⟨|Σ_j f_ij|⟩/⟨|f_ij|⟩ < `force_balance_tol`. With
/// (Δ, U_tol) it is the paper's criterion (section 2.2); [`BalanceTest::overshoot`] is the fast
/// phase's looser one (Protocol 1's module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BalanceTest {
    /// Force-balance threshold. Dimensionless.
    pub force_balance_tol: f64,
    /// Energy per particle above which the verdict may be given (units of ε).
    pub u_min: f64,
}

impl BalanceTest {
    /// The fast phase's verdict on a step past onset, reached before full force balance: 1e-2
    /// (3e-2 misjudged more steps) above U/N = 1e-5 = 10⁵ U_tol.
    pub const fn overshoot() -> Self {
        BalanceTest {
            force_balance_tol: 1e-2,
            u_min: 1e-5,
        }
    }

    fn holds(&self, u_per_particle: f64, balance: f64) -> bool {
        u_per_particle > self.u_min && balance < self.force_balance_tol
    }
}

/// Which test ended a minimisation, and the force balance there.
#[derive(Clone, Copy, Debug)]
pub struct Verdict {
    pub balance: f64,
    /// By the overshoot test (not the jammed one).
    pub overshoot: bool,
}

/// Wraps a system; `failure` holds the first contact error met.
pub struct EnergyObjective<'a> {
    pub system: &'a mut System,
    pub failure: Option<ContactError>,
    preconditioner: Option<Preconditioner>,
    criterion: Option<BalanceTest>,
    overshoot: Option<BalanceTest>,
    /// `stop_here` has been asked (at the start point) already.
    asked: bool,
    /// The test that stopped the minimisation, if one did.
    pub verdict: Option<Verdict>,
}

/// The Gauss–Newton factor and when to rebuild it.
struct Preconditioner {
    params: GaussNewtonParams,
    factor: Option<GaussNewton>,
    /// Directions asked for since the objective was made.
    directions: usize,
}

impl<'a> EnergyObjective<'a> {
    pub fn new(system: &'a mut System) -> Self {
        EnergyObjective {
            system,
            failure: None,
            preconditioner: None,
            criterion: None,
            overshoot: None,
            asked: false,
            verdict: None,
        }
    }

    /// Stops the minimisation at the first point after its start where the jammed `criterion`
    /// holds, or at the first point where `overshoot` does (`None`: never); the criterion is
    /// asked first.
    pub fn with_stop_tests(
        mut self,
        criterion: Option<BalanceTest>,
        overshoot: Option<BalanceTest>,
    ) -> Self {
        self.criterion = criterion;
        self.overshoot = overshoot;
        self
    }

    /// Preconditions L-BFGS by the Gauss–Newton Hessian, rebuilt from the contacts of the last
    /// evaluation every `params.refresh` directions.
    pub fn with_preconditioner(mut self, params: Option<GaussNewtonParams>) -> Self {
        self.preconditioner = params.map(|params| Preconditioner {
            params,
            factor: None,
            directions: 0,
        });
        self
    }
}

impl Objective for EnergyObjective<'_> {
    type State = (Vec<Vector3<f64>>, Vec<UnitQuaternion<f64>>);

    fn dim(&self) -> usize {
        self.system.n() * self.system.coords_per_particle()
    }
    fn state(&self) -> Self::State {
        (
            self.system.centers.clone(),
            self.system.orientations.clone(),
        )
    }
    fn set_state(&mut self, s: &Self::State) {
        self.system.centers.clone_from(&s.0);
        self.system.orientations.clone_from(&s.1);
    }
    fn retract(&mut self, delta: &[f64]) {
        self.system.retract(delta);
    }
    /// M⁻¹v from the current contacts (L-BFGS asks right after evaluating its accepted point).
    /// Without contacts, or where M cannot be factorised (counted in
    /// `Counters::preconditioner_failures`), L-BFGS keeps its γI for this direction.
    fn precondition(&mut self, v: &mut [f64]) -> bool {
        let Some(p) = self.preconditioner.as_mut() else {
            return false;
        };
        // (re)built at the first direction and every `refresh` directions; a failed build is
        // not retried before then either
        if p.directions % p.params.refresh.max(1) == 0 {
            let contacts = self.system.last_contacts();
            p.factor = if contacts.is_empty() {
                None
            } else {
                let f = GaussNewton::new(self.system, contacts, p.params.shift);
                self.system.counters.preconditioner_builds += 1;
                if f.is_none() {
                    self.system.counters.preconditioner_failures += 1;
                }
                f
            };
        }
        p.directions += 1;
        let Some(f) = p.factor.as_ref() else {
            return false;
        };
        f.solve_in_place(v);
        true
    }
    /// The stop tests, on the contacts of the evaluation just made (the minimiser's contract
    /// for `stop_here`), the criterion first. The criterion is not asked at the start point:
    /// `relax` judges the state a round starts from itself, and not before it has minimised.
    /// The balance (one pass over the contacts) is computed only above a test's energy.
    fn stop_here(&mut self, value: f64, grad: &[f64]) -> bool {
        let criterion = self.criterion.filter(|_| self.asked);
        self.asked = true;
        let u = value / self.system.n() as f64;
        let above = |t: Option<BalanceTest>| t.is_some_and(|t| u > t.u_min);
        if !above(criterion) && !above(self.overshoot) {
            return false;
        }
        let k = self.system.coords_per_particle();
        let balance = force_balance(grad, k, self.system.last_contacts());
        let holds = |t: Option<BalanceTest>| t.is_some_and(|t| t.holds(u, balance));
        self.verdict = if holds(criterion) {
            Some(Verdict {
                balance,
                overshoot: false,
            })
        } else if holds(self.overshoot) {
            Some(Verdict {
                balance,
                overshoot: true,
            })
        } else {
            None
        };
        self.verdict.is_some()
    }
    fn value_grad(&mut self, grad: &mut [f64]) -> f64 {
        match self.system.energy_grad(grad) {
            Ok(u) => u,
            Err(e) => {
                self.failure.get_or_insert(e);
                grad.iter_mut().for_each(|g| *g = 0.0);
                f64::INFINITY
            }
        }
    }
}
