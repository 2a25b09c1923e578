//! The system energy as a minimiser objective. A contact-solver failure inside an evaluation is
//! kept (the first one) and reported as an infinite energy, so that the minimiser stops; the
//! protocol then turns it into an error: it is never hidden. Optionally it preconditions L-BFGS
//! with the Gauss–Newton Hessian of its current contacts (`energy::gauss_newton`).

use crate::contact::ContactError;
use crate::energy::{GaussNewton, GaussNewtonParams, System};
use crate::minimize::Objective;
use nalgebra::{UnitQuaternion, Vector3};

/// Wraps a system; `failure` holds the first contact error met.
pub struct EnergyObjective<'a> {
    pub system: &'a mut System,
    pub failure: Option<ContactError>,
    preconditioner: Option<Preconditioner>,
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
        }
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
        (self.system.centers.clone(), self.system.orient.clone())
    }
    fn set_state(&mut self, s: &Self::State) {
        self.system.centers.clone_from(&s.0);
        self.system.orient.clone_from(&s.1);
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
