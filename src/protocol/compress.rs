//! Protocol 1 (section 2.2): athermal quasistatic compression to jamming onset, run as four
//! phases. `docs/protocol.md` gives the algorithm and why each policy ([`super::policy`]) exists.
//!
//! 1. **Fast**: steps of `fast_delta_phi` until the first jammed state, judged early by
//!    the overshoot test; its state is dropped for the last unjammed packing.
//! 2. **Walk**: the paper's steps of Δφ from there until a jammed packing.
//! 3. **Search**: onset bracketed between the last unjammed and the lowest jammed
//!    packing; the bracket is narrowed ([`super::search`]) until a jammed packing lands in the
//!    window U_tol < U/N < 2 U_tol: the paper's packing.
//! 4. **Descent**: for spheres (or every shape if asked), on from the paper's packing
//!    towards `onset_u_tol`, or to the first certified isostatic network.
//!
//! After each change of φ the energy is minimised to a verdict ([`relax`]); the phase takes the
//! verdict and names the next phase, or ends the run. The final packing is measured and
//! confirmed by the second minimiser, whose energy must not drop further (a stalled minimiser
//! looks jammed: physics.md). Protocol 2 is another start ([`super::run`]), then these phases.

use super::objective::EnergyObjective;
use super::params::{Criterion, JamParams};
use super::policy::{
    aim, bracket_closed, descends, one_step_apart, onset_network_by_count, restarts,
    rigid_by_count, ALIGNED_TILT, CUSP_BALANCE_FACTOR,
};
use super::relax::{relax, ProtocolError, Relaxation};
use super::search::Bracket;
use crate::energy::{aligned_faces, force_balance, network, Network, System};
use crate::minimize::{Minimizer, StopCriteria};
use serde::Serialize;

/// What the protocol reports at every step (for progress bars and logs).
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    pub step: usize,
    pub phi: f64,
    pub u_per_particle: f64,
    /// The compression step before onset is bracketed, the bracket's width after.
    pub delta_phi: f64,
    pub jammed: bool,
    /// Energy evaluations of this step's minimisation.
    pub evaluations: usize,
    /// Contacts between non-rattlers, and N_c^iso, of a jammed state (0 when unjammed).
    pub n_contacts: usize,
    pub n_contacts_iso: usize,
}

/// The first jammed packing at U_tol < U/N < 2 U_tol (the paper's), before the search goes on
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
    /// The paper's packing at U/N ≈ U_tol: the reported packing itself, unless the search went
    /// on towards onset.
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
    /// Every energy evaluation of the run, the confirmation's included.
    pub energy_evaluations: u64,
    /// Of those, the confirming minimiser's.
    pub confirm_evaluations: u64,
    /// Force-balanced sphere states with N_c < N_c^iso met on the way, treated as unjammed.
    pub rejected_hypostatic: usize,
    /// Searches started again because the bracket closed on a jammed end outside the window.
    pub branch_restarts: usize,
    /// Fast-phase steps whose minimisation neither minimiser resolved, retreated from like an
    /// overshoot (0 or 1: the fast phase ends there). A step that the overshoot test judges
    /// first retreats the same way but is not counted here.
    pub fast_retreats: usize,
    /// The onset search ended early on a minimisation that neither minimiser resolved; the
    /// packing is the certified one closest to onset met before.
    pub unresolved_onset: bool,
    /// Minimisations judged jammed by the cusp-limited verdict on the way.
    pub cusp_verdicts: usize,
    /// The test the reported packing passes.
    pub decided_by: Decision,
}

/// Which jammed criterion a packing passes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Decision {
    /// The paper's: force balance below Δ.
    Balance,
    /// The cusp-limited verdict (`policy::cusp_limited`): balance within a factor of Δ, held
    /// there by aligned faces.
    CuspLimited,
    /// Neither (the packing is not confirmed).
    None,
}

impl Decision {
    pub fn label(self) -> &'static str {
        match self {
            Decision::Balance => "balance",
            Decision::CuspLimited => "cusp_limited",
            Decision::None => "none",
        }
    }
}

/// Exceptional events of the run, reported with the packing.
#[derive(Clone, Copy, Debug, Default)]
struct Events {
    rejected_hypostatic: usize,
    branch_restarts: usize,
    fast_retreats: usize,
    unresolved_onset: bool,
    cusp_verdicts: usize,
}

/// Where the compression stands (module docs). The search phases own the bracket.
enum Phase {
    Fast,
    Walk,
    Search(Bracket<System>),
    Descent(Bracket<System>),
}

/// What a phase's step leads to.
enum Next {
    Go(Phase),
    Done,
}

/// A minimisation's verdict, with the contact network of a jammed state.
struct Outcome {
    relaxed: Relaxation,
    network: Option<Network>,
    /// The network is the certified sphere onset network ([`onset_network_by_count`]).
    onset_network: bool,
}

impl Outcome {
    fn jammed_in_window(&self, u_target: f64) -> bool {
        self.relaxed.jammed && self.relaxed.u_per_particle < 2.0 * u_target
    }
}

impl Phase {
    fn first(params: &JamParams) -> Phase {
        let c = &params.compression;
        if c.fast_delta_phi > c.delta_phi {
            Phase::Fast
        } else {
            Phase::Walk
        }
    }

    /// The energy target U_tol of the phase's minimisations.
    fn u_target(&self, params: &JamParams) -> f64 {
        match self {
            Phase::Descent(_) => params.onset.onset_u_tol,
            _ => params.criterion.u_tol,
        }
    }

    /// The compression step before onset is bracketed, the bracket's width after.
    fn width(&self, params: &JamParams) -> f64 {
        match self {
            Phase::Fast => params.compression.fast_delta_phi,
            Phase::Walk => params.compression.delta_phi,
            Phase::Search(b) | Phase::Descent(b) => b.width(),
        }
    }

    fn step(self, run: &mut Run, out: Outcome) -> Next {
        match self {
            Phase::Fast => run.fast(out),
            Phase::Walk => run.walk(out),
            Phase::Search(b) => run.search(b, out),
            Phase::Descent(b) => run.descend(b, out),
        }
    }

    /// A minimisation neither minimiser resolved: in the fast phase a retreat like an
    /// overshoot (cubes crystallising pin aligned faces whose energy has a |θ|^q cusp, whose
    /// torque cannot be balanced), counted; in the descent the end of the run with the
    /// certified jammed packing closest to onset, counted; otherwise the error.
    fn unresolved(self, run: &mut Run, e: ProtocolError) -> Result<Next, ProtocolError> {
        match (self, e) {
            (Phase::Fast, ProtocolError::Unresolved { .. }) => {
                run.events.fast_retreats += 1;
                Ok(run.retreat())
            }
            (Phase::Descent(b), ProtocolError::Unresolved { .. }) => {
                restore(&mut run.system, b.lowest_jammed().clone());
                run.events.unresolved_onset = true;
                Ok(Next::Done)
            }
            (_, e) => Err(e),
        }
    }
}

/// The state the phases share.
struct Run<'a> {
    params: &'a JamParams,
    system: System,
    /// The φ the box was last set to (the box's own φ can differ from it in the last bit).
    phi: f64,
    last_unjammed: System,
    last_unjammed_u: f64,
    /// The paper's packing, once met (then the run is in the descent, or done).
    at_u_tol: Option<AtUTol>,
    events: Events,
    start_evaluations: u64,
}

/// Runs Protocol 1 from `system` (a dilute, overlap-free state) to jamming onset.
pub fn jam(
    system: System,
    params: &JamParams,
    mut progress: impl FnMut(&Progress),
) -> Result<Jammed, ProtocolError> {
    if let Some(why) = params.invalid() {
        return Err(ProtocolError::BadParams(why));
    }
    let mut run = Run {
        params,
        phi: system.phi(),
        last_unjammed: system.clone(),
        last_unjammed_u: 0.0,
        at_u_tol: None,
        events: Events::default(),
        start_evaluations: system.counters.evaluations,
        system,
    };
    let mut phase = Phase::first(params);
    for k in 0..params.compression.max_steps {
        let next = match run.minimise(&phase) {
            Ok(out) => {
                progress(&run.progress(k, &phase, &out));
                phase.step(&mut run, out)
            }
            Err(e) => phase.unresolved(&mut run, e)?,
        };
        match next {
            Next::Go(p) => phase = p,
            Next::Done => return run.finish(k + 1),
        }
    }
    Err(ProtocolError::TooManySteps(params.compression.max_steps))
}

impl Run<'_> {
    /// Minimises at the current φ under the phase's target (with the overshoot test in the
    /// fast phase); a balanced sphere state short of isostatic is unjammed in exact arithmetic
    /// ([`rigid_by_count`]), whatever its energy: counted and returned as unjammed.
    fn minimise(&mut self, phase: &Phase) -> Result<Outcome, ProtocolError> {
        let p = self.params;
        let criterion = Criterion {
            u_tol: phase.u_target(p),
            ..p.criterion
        };
        let overshoot = match phase {
            Phase::Fast => p.compression.overshoot,
            _ => None,
        };
        let mut relaxed = relax(&mut self.system, &p.minimisers, &criterion, overshoot)?;
        refuse_self_image(&self.system)?;
        self.events.cusp_verdicts += relaxed.cusp_limited as usize;
        let dof = self.system.shape.dof();
        let mut net = None;
        // the overshoot verdict is balanced to its looser threshold only: the count certifies
        // nothing there, and the step is retreated from in any case
        if relaxed.jammed {
            let nw = network(self.system.n(), dof, self.system.last_contacts());
            if !relaxed.overshoot && !rigid_by_count(&nw, dof) {
                relaxed.jammed = false;
                relaxed.u_per_particle = 0.0;
                self.events.rejected_hypostatic += 1;
            } else {
                net = Some(nw);
            }
        }
        let onset_network = net.as_ref().is_some_and(|n| onset_network_by_count(n, dof));
        Ok(Outcome {
            relaxed,
            network: net,
            onset_network,
        })
    }

    fn progress(&self, step: usize, phase: &Phase, out: &Outcome) -> Progress {
        let net = out.network.as_ref();
        Progress {
            step,
            // the packing's own φ, as its summary reports it
            phi: self.system.phi(),
            u_per_particle: out.relaxed.u_per_particle,
            delta_phi: phase.width(self.params),
            jammed: out.relaxed.jammed,
            evaluations: out.relaxed.evaluations,
            n_contacts: net.map_or(0, |n| n.n_contacts),
            n_contacts_iso: net.map_or(0, |n| n.n_contacts_iso),
        }
    }

    /// Fast phase: unjammed, compress by the fast step; jammed (or judged so by the overshoot
    /// test), back to the last unjammed packing and on with the walk.
    fn fast(&mut self, out: Outcome) -> Next {
        if out.relaxed.jammed {
            return self.retreat();
        }
        let step = self.params.compression.fast_delta_phi;
        self.advance(out.relaxed.u_per_particle, step, false);
        Next::Go(Phase::Fast)
    }

    /// The walk: unjammed, compress by Δφ (from the predictor if it is on); jammed, bracket
    /// onset, or in the window already, take the paper's packing.
    fn walk(&mut self, out: Outcome) -> Next {
        let c = &self.params.compression;
        if !out.relaxed.jammed {
            self.advance(out.relaxed.u_per_particle, c.delta_phi, c.walk_predictor);
            return Next::Go(Phase::Walk);
        }
        let mut u_target = self.params.criterion.u_tol;
        let descent = out.jammed_in_window(u_target);
        if descent {
            if !self.paper_packing(&out) {
                return Next::Done;
            }
            u_target = self.params.onset.onset_u_tol;
        }
        let b = Bracket::new(
            self.params.onset.search,
            u_target,
            (self.last_unjammed.phi(), self.last_unjammed_u),
            (self.phi, out.relaxed.u_per_particle.sqrt()),
            self.system.clone(),
        );
        self.narrow(b, descent)
    }

    /// The search: record the state in the bracket and narrow it; a jammed state in the window
    /// is the paper's packing, where the run ends or goes on to the descent.
    fn search(&mut self, mut b: Bracket<System>, out: Outcome) -> Next {
        let descent = out.jammed_in_window(self.params.criterion.u_tol);
        if descent {
            if !self.paper_packing(&out) {
                return Next::Done;
            }
            b.retarget(self.params.onset.onset_u_tol);
        }
        self.record(&mut b, &out);
        self.narrow(b, descent)
    }

    /// The descent: done at a jammed state in the onset window or with the certified onset
    /// network; otherwise as the search.
    fn descend(&mut self, mut b: Bracket<System>, out: Outcome) -> Next {
        let onset = self.params.onset.onset_u_tol;
        if out.jammed_in_window(onset) || (out.relaxed.jammed && out.onset_network) {
            return Next::Done;
        }
        self.record(&mut b, &out);
        self.narrow(b, true)
    }

    /// Records the paper's packing (the first jammed one in the U_tol window) and says whether
    /// the run descends from it ([`descends`]).
    fn paper_packing(&mut self, out: &Outcome) -> bool {
        let net = out
            .network
            .as_ref()
            .expect("a certified jammed state has its network");
        let phi = self.system.phi();
        self.at_u_tol.get_or_insert(AtUTol {
            phi,
            u_per_particle: out.relaxed.u_per_particle,
            n_contacts: net.n_contacts,
            n_rattlers: net.n_rattlers,
            n_contacts_iso: net.n_contacts_iso,
            z: net.z,
        });
        let p = self.params;
        descends(
            p.criterion.u_tol,
            p.onset.onset_u_tol,
            self.system.shape.dof(),
            p.onset.onset_all_shapes,
            out.onset_network,
        )
    }

    /// Compresses an unjammed state by `step`, from the walk's predictor if `predict` and the
    /// two packings before are one step apart.
    fn advance(&mut self, u_per_particle: f64, step: f64, predict: bool) {
        let before = std::mem::replace(&mut self.last_unjammed, self.system.clone());
        self.last_unjammed_u = u_per_particle;
        self.phi += step;
        set_phi(&mut self.system, self.phi);
        let (a, c) = (before.phi(), self.last_unjammed.phi());
        if predict && one_step_apart(a, c, step) {
            let t = (self.phi - a) / (c - a);
            start_predicted(&mut self.system, &before, &self.last_unjammed, t);
        }
    }

    /// Back to the last unjammed packing, compressed by Δφ: the walk.
    fn retreat(&mut self) -> Next {
        let dphi = self.params.compression.delta_phi;
        self.phi = compress_from(&mut self.system, &self.last_unjammed, dphi);
        Next::Go(Phase::Walk)
    }

    fn record(&mut self, b: &mut Bracket<System>, out: &Outcome) {
        let u = out.relaxed.u_per_particle;
        if out.relaxed.jammed {
            b.record_jammed(self.phi, u.sqrt(), self.system.clone());
        } else {
            b.record_unjammed(self.phi, u);
            self.last_unjammed = self.system.clone();
            self.last_unjammed_u = u;
        }
    }

    /// The next φ inside the bracket, started from the bracket's predictor; a bracket closed
    /// to rounding ends the run at its lowest jammed packing, or ([`restarts`]) starts the
    /// walk again from the last unjammed packing.
    fn narrow(&mut self, b: Bracket<System>, descent: bool) -> Next {
        let u_target = if descent {
            self.params.onset.onset_u_tol
        } else {
            self.params.criterion.u_tol
        };
        if bracket_closed(b.width(), self.phi) {
            if restarts(b.lowest_s().powi(2), u_target, self.events.branch_restarts) {
                self.at_u_tol = None;
                self.events.branch_restarts += 1;
                return self.retreat();
            }
            restore(&mut self.system, b.lowest_jammed().clone());
            return Next::Done;
        }
        let sphere_descent = descent && self.system.shape.dof() == 3;
        self.phi = b.next(aim(u_target, sphere_descent, b.lowest_s()));
        set_phi(&mut self.system, self.phi);
        if let Some((a, c, t)) = b.predictor(self.phi) {
            start_predicted(&mut self.system, a, c, t);
        }
        Next::Go(if descent {
            Phase::Descent(b)
        } else {
            Phase::Search(b)
        })
    }

    /// Measures the final packing and confirms it with the second minimiser: at a tight
    /// gradient tolerance it must not lower U by more than `confirm_tol`.
    fn finish(self, steps: usize) -> Result<Jammed, ProtocolError> {
        let Run {
            params,
            mut system,
            at_u_tol,
            events,
            start_evaluations,
            ..
        } = self;
        let n = system.n() as f64;
        let k = system.coords_per_particle();
        let mut grad = vec![0.0; system.n() * k];
        let u0 = system.energy_grad(&mut grad)?;
        let contacts = system.last_contacts();
        let mut probe = system.clone();
        let stop = StopCriteria {
            grad_tol: 1e-3 * params.criterion.force_balance_tol * (2.0 * u0 / n).sqrt(),
            max_iterations: 2000,
            ..StopCriteria::default()
        };
        let mut obj = EnergyObjective::new(&mut probe);
        let report = params.minimisers.confirm.minimize(&mut obj, &stop);
        if let Some(e) = obj.failure.take() {
            return Err(e.into());
        }
        let confirm_evaluations = probe.counters.evaluations - system.counters.evaluations;
        let u1 = report.value;
        let confirmed =
            u1 >= u0 * (1.0 - params.minimisers.confirm_tol) && u1 / n > params.onset.onset_u_tol;
        let net = network(system.n(), system.shape.dof(), contacts);
        let pressure = System::pressure(contacts, system.pbc.volume());
        let balance = force_balance(&grad, k, contacts);
        let delta = params.criterion.force_balance_tol;
        // the conditions of the cusp-limited verdict that one state shows (its energy was
        // stationary over the rounds that judged it)
        let decided_by = if balance < delta {
            Decision::Balance
        } else if params.criterion.cusp_limited
            && system.shape.p() > 1.0
            && balance < CUSP_BALANCE_FACTOR * delta
            && aligned_faces(&system.orientations, contacts, ALIGNED_TILT) > 0
        {
            Decision::CuspLimited
        } else {
            Decision::None
        };
        Ok(Jammed {
            at_u_tol,
            phi: system.phi(),
            u_per_particle: u0 / n,
            pressure,
            force_balance: balance,
            network: net,
            confirmed: confirmed && decided_by != Decision::None,
            steps,
            energy_evaluations: system.counters.evaluations - start_evaluations
                + confirm_evaluations,
            confirm_evaluations,
            rejected_hypostatic: events.rejected_hypostatic,
            branch_restarts: events.branch_restarts,
            fast_retreats: events.fast_retreats,
            unresolved_onset: events.unresolved_onset,
            cusp_verdicts: events.cusp_verdicts,
            decided_by,
            system,
        })
    }
}

/// A particle in contact with its own periodic image is not a packing of N particles (and
/// `analyze` refuses it): the error names the N at which the box stays wider than a particle.
fn refuse_self_image(system: &System) -> Result<(), ProtocolError> {
    let Some(c) = system.last_contacts().iter().find(|c| c.pair.i == c.pair.j) else {
        return Ok(());
    };
    let diameter = 2.0 * system.shape.bounding_radius();
    Err(ProtocolError::SelfImage {
        phi: system.phi(),
        particle: c.pair.i as usize,
        length: system.pbc.length(),
        diameter,
        n_min: (diameter.powi(3) / system.shape.volume()).ceil() as usize,
    })
}

/// Sets the box so that the packing fraction is `phi`, scaling the centres affinely.
pub(crate) fn set_phi(system: &mut System, phi: f64) {
    let l = (system.n() as f64 * system.shape.volume() / phi).cbrt();
    system.rescale_box(l).expect("positive box length");
}

/// Goes back to the packing `from` and compresses it by `dphi`; returns the new φ.
fn compress_from(system: &mut System, from: &System, dphi: f64) -> f64 {
    restore(system, from.clone());
    let phi = system.phi() + dphi;
    set_phi(system, phi);
    phi
}

/// Starts the next minimisation of `system` (its box already set) from the configuration a
/// fraction `t` of the way from packing `a` to packing `c` (`System::towards`, t > 1
/// extrapolates) rescaled to that box; keeps `system` as it is if the prediction has no valid
/// box.
fn start_predicted(system: &mut System, a: &System, c: &System, t: f64) {
    if let Ok(mut start) = a.towards(c, t) {
        if start.rescale_box(system.pbc.length()).is_ok() {
            restore(system, start);
        }
    }
}

/// Replaces the configuration by `from`'s, keeping the work counters.
fn restore(system: &mut System, from: System) {
    let counters = system.counters;
    *system = from;
    system.counters = counters;
}
