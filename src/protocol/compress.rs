//! Protocol 1 (section 2.2): athermal quasistatic compression from a random dilute state to
//! jamming onset.
//!
//! After each change of the packing fraction the energy is minimised until either the overlaps
//! are gone, U/N < U_tol (unjammed), or the packing is in force balance,
//! ⟨|Σ_j f_ij|⟩/⟨|f_ij|⟩ < Δ with U/N > U_tol (jammed). Compression continues by Δφ while the
//! packing is unjammed; once it jams, φ is bisected (the step halves at every change of direction,
//! decompressing jammed and compressing unjammed states) until the first jammed packing with
//! U_tol < U/N < 2 U_tol. Far from jamming the step is larger (`fast_delta_phi`) until the first
//! jammed state, whereupon the protocol returns to the last unjammed packing and continues with Δφ.
//!
//! The packing at U/N ≈ U_tol = 1e-10 is compressed slightly past onset: for spheres it carries a
//! few contacts more than isostatic (z − z_iso ∝ (φ − φ_J)^{1/2}, about +4 at N = 400). The
//! bisection therefore continues to a second, much smaller target `onset_u_tol` (default 1e-16)
//! and the contact network is measured there; the state at U_tol is reported beside it.
//!
//! A stalled minimiser looks jammed (physics.md): force balance is tested on the actual gradient,
//! a stalled L-BFGS hands over to FIRE, and the final packing is confirmed by a second minimiser
//! whose energy must not drop further.
//!
//! Spheres carry one more certificate. Near onset the overlaps are ~1e-9 and absolute rounding of
//! the centres (~1e-15) limits every contact force to ~1e-7 relative precision, so a network one
//! contact short of isostatic can pass Δ = 1e-4 while having no state of self-stress (its contact
//! Jacobian's smallest singular value is ~1e-7, not ~1e-16): a marginal state that would unjam in
//! exact arithmetic. Spheres have no quartic modes, so a rigid sphere network needs
//! N_c ≥ N_c^iso = 3N′ − 2 (an exact count); a force-balanced sphere state with fewer contacts is
//! counted as a stalled minimum (`Jammed::rejected_hypostatic`) and treated as unjammed.
//! Conversely, a certified sphere packing with exactly N_c = N_c^iso below U_tol already has the
//! onset network: its unique state of self-stress is positive, so as the pressure goes to zero
//! every force shrinks in proportion and no contact opens before φ_J (and decompression closes
//! no gap). For spheres the bisection therefore stops there instead of going on to
//! `onset_u_tol`; φ then differs from φ_J by O(√(U/N)), far below the seed scatter.

use super::objective::EnergyObjective;
use crate::contact::ContactError;
use crate::energy::{force_balance, network, Network, System};
use crate::minimize::{FireParams, Method, Minimizer, Norm, StopCriteria, StopReason};
use serde::{Deserialize, Serialize};

/// Parameters of Protocol 1 (paper settings as defaults).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Protocol1Params {
    /// Compression step Δφ near jamming. Default 1e-3 (paper).
    pub delta_phi: f64,
    /// Larger step used until the first jammed state (then the protocol steps back). Default 1e-2;
    /// equal to `delta_phi` to disable.
    pub fast_delta_phi: f64,
    /// Energy tolerance per particle U_tol (units of ε). Default 1e-10 (paper).
    pub u_tol: f64,
    /// Energy per particle of the reported onset packing: the bisection goes on from the U_tol
    /// packing to the first jammed packing with `onset_u_tol` < U/N < 2 `onset_u_tol`. Default
    /// 1e-16; equal to `u_tol` to stop at the paper's packing.
    pub onset_u_tol: f64,
    /// Force-balance threshold Δ on ⟨|Σ_j f_ij|⟩/⟨|f_ij|⟩. Default 1e-4 (paper).
    pub force_balance_tol: f64,
    /// Packing fraction of the initial dilute state. Default 0.1.
    pub phi_init: f64,
    /// Main minimiser. Default L-BFGS (paper).
    pub minimizer: Method,
    /// Second minimiser: takes over when the main one stalls, and confirms the final minimum.
    /// Default FIRE.
    pub confirm: Method,
    /// Largest number of compression/decompression steps. Default 2000.
    pub max_steps: usize,
    /// Iterations per minimisation round. Default 20 000.
    pub max_iterations: usize,
    /// Relative energy drop under the confirming minimiser above which the minimum is not
    /// confirmed. Default 1e-3.
    pub confirm_tol: f64,
}

impl Default for Protocol1Params {
    fn default() -> Self {
        Protocol1Params {
            delta_phi: 1e-3,
            fast_delta_phi: 1e-2,
            u_tol: 1e-10,
            onset_u_tol: 1e-16,
            force_balance_tol: 1e-4,
            phi_init: 0.1,
            minimizer: Method::default(),
            confirm: Method::Fire(FireParams::default()),
            max_steps: 2000,
            max_iterations: 20_000,
            confirm_tol: 1e-3,
        }
    }
}

/// Why Protocol 1 failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProtocolError {
    #[error("contact solver failed during minimisation: {0}")]
    Contact(#[from] ContactError),
    #[error("minimisation at φ = {phi:.6} ended without overlap removal or force balance ({reason}; U/N = {u_per_particle:e}, force balance {balance:e}) with both minimisers")]
    Unresolved {
        phi: f64,
        reason: StopReason,
        u_per_particle: f64,
        balance: f64,
    },
    #[error("φ bisected to rounding at φ = {0:.9} without a certified jammed packing")]
    NoJammedState(f64),
    #[error("no jamming onset within {0} compression steps")]
    TooManySteps(usize),
    #[error("invalid protocol parameters: {0}")]
    BadParams(String),
}

/// The state after one minimisation.
#[derive(Clone, Debug)]
pub struct Relaxed {
    pub u_per_particle: f64,
    pub jammed: bool,
    pub balance: f64,
    pub reason: StopReason,
    pub evaluations: usize,
}

/// What the protocol reports at every step (for progress bars and logs).
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    pub step: usize,
    pub phi: f64,
    pub u_per_particle: f64,
    pub delta_phi: f64,
    pub jammed: bool,
    /// Energy evaluations of this step's minimisation.
    pub evaluations: usize,
    /// Contacts between non-rattlers, and N_c^iso, of a jammed state (0 when unjammed).
    pub n_contacts: usize,
    pub n_contacts_iso: usize,
}

/// The first jammed packing at U_tol < U/N < 2 U_tol (the paper's), before the bisection goes on
/// to the onset packing.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AtUTol {
    pub phi: f64,
    pub u_per_particle: f64,
    pub n_contacts: usize,
    pub n_rattlers: usize,
    pub n_contacts_iso: usize,
    pub z: f64,
}

/// The jammed packing and its measurements.
#[derive(Clone, Debug)]
pub struct Jammed {
    /// The paper's packing at U/N ≈ U_tol, if the bisection went on past it.
    pub at_u_tol: Option<AtUTol>,
    pub system: System,
    pub phi: f64,
    pub u_per_particle: f64,
    pub pressure: f64,
    pub network: Network,
    pub force_balance: f64,
    /// The confirming minimiser found no lower energy and a balanced state.
    pub confirmed: bool,
    pub steps: usize,
    pub energy_evaluations: u64,
    /// Force-balanced sphere states with N_c < N_c^iso met on the way, treated as unjammed.
    pub rejected_hypostatic: usize,
}

/// The isostatic count certificate: for d_f = 3 (spheres, no quartic modes) a rigid network has
/// N_c ≥ N_c^iso; other shapes may be hypostatic by their quartic modes and pass.
fn rigid_by_count(net: &Network, dof: usize) -> bool {
    dof != 3 || net.n_contacts >= net.n_contacts_iso
}

/// A certified sphere network with exactly N_c^iso contacts is the onset network (module docs).
fn onset_network_by_count(net: &Network, dof: usize) -> bool {
    dof == 3 && net.n_contacts == net.n_contacts_iso
}

/// Minimises until unjammed (U/N < U_tol) or force-balanced. The gradient tolerance handed to
/// the minimiser is derived from the current mean contact force, so it is re-derived and the run
/// continued until the force balance itself holds; a run that stalls or fails its line search
/// hands over to the second minimiser.
pub fn relax(system: &mut System, params: &Protocol1Params) -> Result<Relaxed, ProtocolError> {
    const ROUNDS: usize = 8;
    let n = system.n() as f64;
    let k = system.coords_per_particle();
    let mut grad = vec![0.0; system.n() * k];
    let mut evaluations = 0;
    let mut last_reason = StopReason::MaxIterations;
    let mut use_second = false;
    for round in 0..=ROUNDS {
        let u = system.energy_grad(&mut grad)?;
        let contacts = system.last_contacts();
        let balance = force_balance(&grad, k, &contacts);
        if u / n < params.u_tol {
            return Ok(Relaxed {
                u_per_particle: u / n,
                jammed: false,
                balance,
                reason: last_reason,
                evaluations,
            });
        }
        if round > 0 && balance < params.force_balance_tol {
            return Ok(Relaxed {
                u_per_particle: u / n,
                jammed: true,
                balance,
                reason: last_reason,
                evaluations,
            });
        }
        if round == ROUNDS {
            return Err(ProtocolError::Unresolved {
                phi: system.phi(),
                reason: last_reason,
                u_per_particle: u / n,
                balance,
            });
        }
        // A max-abs gradient of Δ f̄ / (2√k) per coordinate bounds every particle's net force by
        // Δ f̄ / 2; the margin absorbs the change of f̄ during the run.
        let mean_f = contacts
            .iter()
            .map(|c| c.interaction.force_i.norm())
            .sum::<f64>()
            / contacts.len().max(1) as f64;
        let stop = StopCriteria {
            value_tol: Some(n * params.u_tol),
            grad_tol: 0.5 * params.force_balance_tol * mean_f / (k as f64).sqrt(),
            grad_norm: Norm::MaxAbs,
            max_iterations: params.max_iterations,
            ..StopCriteria::default()
        };
        let method = if use_second {
            params.confirm
        } else {
            params.minimizer
        };
        let mut obj = EnergyObjective::new(system);
        let report = method.minimize(&mut obj, &stop);
        if let Some(e) = obj.failure.take() {
            return Err(e.into());
        }
        evaluations += report.evaluations;
        last_reason = report.reason;
        // stalls and failed line searches go to the other minimiser; tolerances to another round
        use_second = !report.reason.is_converged() && !use_second;
    }
    unreachable!("the loop returns at round ROUNDS")
}

fn set_phi(system: &mut System, phi: f64) {
    let l = (system.n() as f64 * system.shape.volume() / phi).cbrt();
    system.rescale_box(l).expect("positive box length");
}

/// Runs Protocol 1 from `system` (a dilute, overlap-free state) to jamming onset.
pub fn jam(
    mut system: System,
    params: &Protocol1Params,
    mut progress: impl FnMut(&Progress),
) -> Result<Jammed, ProtocolError> {
    if !(params.delta_phi > 0.0
        && params.fast_delta_phi >= params.delta_phi
        && params.u_tol > 0.0
        && params.onset_u_tol > 0.0
        && params.onset_u_tol <= params.u_tol
        && params.force_balance_tol > 0.0)
    {
        return Err(ProtocolError::BadParams(format!("{params:?}")));
    }
    let start_evals = system.counters.evaluations;
    let mut phi = system.phi();
    let mut step = params.fast_delta_phi;
    let mut fast = params.fast_delta_phi > params.delta_phi;
    let mut direction = 1.0;
    let mut last_unjammed = system.clone();
    // the energy target: U_tol first, then onset_u_tol
    let mut target = *params;
    let mut at_u_tol = None;
    let mut rejected = 0;
    // the last certified jammed packing of the current target: returned if the step runs out
    let mut last_jammed: Option<System> = None;
    let done = |system: System, at_u_tol: Option<AtUTol>, steps: usize, rejected: usize| {
        finish(system, params, at_u_tol, steps, start_evals, rejected)
    };
    for k in 0..params.max_steps {
        let mut r = relax(&mut system, &target)?;
        let dof = system.shape.dof();
        let mut net = None;
        if r.jammed {
            let nw = network(system.n(), dof, &system.last_contacts());
            if !rigid_by_count(&nw, dof) {
                r.jammed = false;
                rejected += 1;
            } else {
                net = Some(nw);
            }
        }
        progress(&Progress {
            step: k,
            phi,
            u_per_particle: r.u_per_particle,
            delta_phi: step,
            jammed: r.jammed,
            evaluations: r.evaluations,
            n_contacts: net.as_ref().map_or(0, |n| n.n_contacts),
            n_contacts_iso: net.as_ref().map_or(0, |n| n.n_contacts_iso),
        });
        let onset_network = net.as_ref().is_some_and(|n| onset_network_by_count(n, dof));
        if r.jammed && fast {
            // overshot during the fast phase: back to the last unjammed packing, fine steps
            system = last_unjammed.clone();
            phi = system.phi();
            fast = false;
            step = params.delta_phi;
            direction = 1.0;
            phi += step;
            set_phi(&mut system, phi);
            continue;
        }
        if r.jammed && at_u_tol.is_some() && onset_network {
            return done(system, at_u_tol, k + 1, rejected);
        }
        if r.jammed && r.u_per_particle < 2.0 * target.u_tol {
            if target.u_tol > params.onset_u_tol {
                // the paper's packing: record it, then bisect on towards onset
                let net = net
                    .as_ref()
                    .expect("a certified jammed state has its network");
                at_u_tol = Some(AtUTol {
                    phi: system.phi(),
                    u_per_particle: r.u_per_particle,
                    n_contacts: net.n_contacts,
                    n_rattlers: net.n_rattlers,
                    n_contacts_iso: net.n_contacts_iso,
                    z: net.z,
                });
                target.u_tol = params.onset_u_tol;
                if onset_network {
                    return done(system, at_u_tol, k + 1, rejected);
                }
            } else {
                return done(system, at_u_tol, k + 1, rejected);
            }
        }
        if r.jammed {
            last_jammed = Some(system.clone());
        } else {
            last_unjammed = system.clone();
        }
        let new_direction = if r.jammed { -1.0 } else { 1.0 };
        if new_direction != direction {
            // bracketed: bisect
            step *= 0.5;
            direction = new_direction;
        }
        if step < 1e-12 * phi {
            // φ is resolved to rounding: the closest certified jammed packing
            let Some(best) = last_jammed.take() else {
                return Err(ProtocolError::NoJammedState(system.phi()));
            };
            return done(best, at_u_tol, k + 1, rejected);
        }
        phi += direction * step;
        set_phi(&mut system, phi);
    }
    Err(ProtocolError::TooManySteps(params.max_steps))
}

/// Measures the jammed packing and confirms it with the second minimiser.
fn finish(
    mut system: System,
    params: &Protocol1Params,
    at_u_tol: Option<AtUTol>,
    steps: usize,
    start_evals: u64,
    rejected_hypostatic: usize,
) -> Result<Jammed, ProtocolError> {
    let n = system.n() as f64;
    let k = system.coords_per_particle();
    let mut grad = vec![0.0; system.n() * k];
    let u0 = system.energy_grad(&mut grad)?;
    let contacts = system.last_contacts();
    // confirmation: the second minimiser, tight gradient tolerance, must not lower U noticeably
    let mut probe = system.clone();
    let stop = StopCriteria {
        grad_tol: 1e-3 * params.force_balance_tol * (2.0 * u0 / n).sqrt(),
        max_iterations: 2000,
        ..StopCriteria::default()
    };
    let mut obj = EnergyObjective::new(&mut probe);
    let report = params.confirm.minimize(&mut obj, &stop);
    if let Some(e) = obj.failure.take() {
        return Err(e.into());
    }
    let u1 = report.value;
    let confirmed = u1 >= u0 * (1.0 - params.confirm_tol) && u1 / n > params.onset_u_tol;
    let net = network(system.n(), system.shape.dof(), &contacts);
    let pressure = System::pressure(&contacts, system.pbc.volume());
    Ok(Jammed {
        at_u_tol,
        phi: system.phi(),
        u_per_particle: u0 / n,
        pressure,
        force_balance: force_balance(&grad, k, &contacts),
        network: net,
        confirmed,
        steps,
        energy_evaluations: system.counters.evaluations - start_evals,
        rejected_hypostatic,
        system,
    })
}
