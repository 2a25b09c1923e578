//! Protocol 1 (section 2.2): athermal quasistatic compression from a random dilute state to
//! jamming onset.
//!
//! After each change of the packing fraction the energy is minimised until either the overlaps
//! are gone, U/N < U_tol (unjammed), or the packing is in force balance,
//! ⟨|Σ_j f_ij|⟩/⟨|f_ij|⟩ < Δ with U/N > U_tol (jammed). Compression continues by Δφ while the
//! packing is unjammed; once it jams, onset is bracketed between the last unjammed and the
//! jammed packing and the bracket is narrowed (`search`: bisection, or by default a safeguarded
//! secant on √(U/N)), each new φ minimised from the current state, until the first jammed
//! packing with U_tol < U/N < 2 U_tol. Far from jamming the step is larger (`fast_delta_phi`) until the first
//! jammed state, whereupon the protocol returns to the last unjammed packing and continues with Δφ.
//!
//! The jammed criterion is asked at every point the minimiser accepts after its start
//! (`stop_at_balance`, `BalanceTest` with (Δ, U_tol), or `onset_u_tol` in the sphere onset
//! descent), so a jammed minimisation ends at the first state that meets it. The minimiser's own
//! gradient tolerance, an RMS bound that implies about Δ/2 (`relax`), stays as the backstop: alone
//! it ran on past the criterion, ending at balances of 4–7e-5 ((0.85, 0.7, 2) at N = 400, seeds
//! 1–8: 2–6% of each packing's evaluations came after the criterion first held). The test costs
//! one pass over the contacts per accepted point. With it the non-sphere packings at N = 400 are
//! the same packings, less converged within Δ (against the engine before):
//! - (0.85, 0.7, 2), seeds 1–15: φ_J moved by at most 1.1e-10, N_c by at most one contact;
//!   1.8% fewer evaluations in all, the median 25,804 → 24,309 (the bracket's path varies:
//!   −9.5% to +6.6% by seed).
//! - prolate w = 1.5, oblate w = 0.65, self-dual, superballs p = 1.5 and 0.75, seeds 1–5:
//!   φ_J moved by at most 4e-10, N_c by at most one contact; 1.6–3.5% fewer evaluations by
//!   family.
//! - The quick tables (N = 128, 62 non-sphere packings): 60 moved by less than 1e-6 in φ_J; 2
//!   took other paths (prolate w = 1.5 seed 2020, 0.7032 → 0.7091; oblate w = 0.5 seed 2020,
//!   0.6927 → 0.6926); 2.9% fewer evaluations.
//!
//! Spheres are not tested this way. Their count certificates (below) judge the contact network
//! of the state a minimisation ends at, and on states balanced only to Δ the search met and
//! missed stalled states differently: 5 of 30 seeds at N = 400 took other paths, one to a
//! packing 3e-3 lower in φ_J, for 2.4% fewer evaluations (all 30 still isostatic). Spheres meet
//! their time without it, so they keep their packings.
//!
//! Of the step that ends the fast phase only the verdict counts: its state is dropped for the
//! last unjammed packing. Its minimisation therefore stops at the first state past onset by a
//! looser test, U/N > 1e-5 with force balance below 1e-2 (`BalanceTest::overshoot`), instead of going on
//! to Δ. The test is asked from the step's start point on (an affinely compressed unjammed
//! packing, far from balance) at the points the minimiser reaches, and it changes nothing before
//! it holds, so wherever both tests give the same verdict the packing is the same bits
//! (`tests/protocol.rs`), for fewer evaluations (measured before the stop at the criterion):
//! - (0.85, 0.7, 2) at N = 400, seeds 1–15: all 15 identical, 4.1% fewer evaluations (0 to
//!   2,900 per seed; their unjammed fast steps' lowest balance at U/N > 1e-5 was 0.09, sampled
//!   every tenth evaluation).
//! - The other families at N = 400 (prolate w = 1.5, oblate w = 0.65, self-dual, superballs
//!   p = 1.5 and 0.75, seeds 1–5; spheres, seeds 1–30): 54 of 55 identical, 1–4% fewer
//!   evaluations by family; superball p = 1.5 seed 3 was misjudged (as below).
//! - The quick tables (N = 128, 64 packings of 32 shapes): 62 identical, 3.5% fewer
//!   evaluations. On 2 (prolate w = 1.25 seed 2019, self-dual seed 2020) the test held at
//!   U/N ≈ 6e-5 on a step that went on to unjam: the fast phase ended one step early and the
//!   paper's Δφ steps took over 0.01 lower, a different path to a different packing (and 5k
//!   more evaluations each). With 3e-2 that happened on 7 of the 64.
//!
//! A misjudged step thus changes the packing the way another seed would: the paper's steps start
//! earlier, and the protocol still ends on the first jammed packing of its Δφ walk.
//!
//! For p < 1 each Δφ step of the walk (after the fast phase, or from the second step on without
//! one; before the bracket) starts from a predictor along the compression path (`walk_predictor`, [`walk_predictor_pays`]): the
//! configuration extrapolated from the two unjammed packings before the step (`System::towards`
//! at t = 2: centres in box-scaled coordinates, orientations along the geodesic), rescaled to
//! the new box, instead of the affine compression of the last one. Both discretise the same
//! quasistatic path; the predictor carries the last step's non-affine relaxation over. Near onset
//! a p < 1 minimisation spends most of its evaluations crawling past near-balanced states
//! (plateaus of U/N at force balance ~1e-2, left along soft directions), and the crawl repeats
//! from step to step. Against the affine start, at N = 400 (energy evaluations, which are
//! deterministic; geometric mean of the per-seed ratios ± its standard error in the log; φ_J
//! paired by seed; a seed without a walk keeps its packing):
//! - (0.85, 0.7, 2), seeds 1–15: ×0.83 ± 0.07, the median 24,309 → 20,741 (both without the
//!   confirmation's evaluations, which the summaries now count); φ_J 0.7019 ± 0.0014 →
//!   0.7017 ± 0.0012 (paired −0.0002 ± 0.0002), z_J 11.532 → 11.529.
//! - Superballs p = 0.75, seeds 1–15: ×0.94 ± 0.13 (the sum ×0.84); φ_J +0.0005 ± 0.0005.
//!   Superballs p = 0.85, seeds 1–10: ×0.88 ± 0.04; φ_J −0.0003 ± 0.0002. But p = 0.75 with axes
//!   (0.8, 1, 1.25), seeds 1–10: ×1.13 ± 0.09; φ_J +0.0004 ± 0.0002.
//! - Ellipsoids, seeds 1–15: prolate w = 1.5 ×1.09 ± 0.08 (φ_J +0.0010 ± 0.0005), oblate
//!   w = 0.65 ×1.15 ± 0.09 (+0.0013 ± 0.0005), self-dual ×1.12 ± 0.08 (+0.0005 ± 0.0004);
//!   superballs p = 1.5 ×0.99 ± 0.07; spheres (seeds 1–30) ×1.06 ± 0.07, all isostatic.
//!
//! So the predictor is on for p < 1, where it saved work on three of the four families measured
//! (and cost ×1.13 on the fourth), and off for p ≥ 1: for ellipsoids it costs more and moves φ_J
//! by about half the seed scatter. Every φ_J shift above is below its family's seed scatter and
//! the paper's resolution. (The p < 1 shapes of the figure surveys were not measured one by one.)
//!
//! The packing at U/N ≈ U_tol = 1e-10 is compressed slightly past onset: for spheres it carries a
//! few contacts more than isostatic (z − z_iso ∝ (φ − φ_J)^{1/2}, about +4 at N = 400). For
//! spheres the search therefore continues to a second, much smaller target `onset_u_tol`
//! (default 1e-16) and the contact network is measured there; the state at U_tol is reported
//! beside it. Other shapes report the paper's packing at U_tol, as the paper does: there the
//! descent changed z by 0.005 ± 0.010 (about one contact in 2000) and φ by 1e-5, far below the
//! seed scatter (quick fig5 tables, 62 packings), at up to half of the packing's energy
//! evaluations, because near onset the quartic modes' stiffness vanishes with the pressure
//! (prolate w = 1.5, N = 400, seed 1: 61k of 113k). `onset_all_shapes` asks for it anyway.
//!
//! L-BFGS starts each direction from the Gauss–Newton Hessian of the current contacts
//! (`energy::gauss_newton`, block IC(0), rebuilt every 20 directions; not for spheres, whose
//! closed-form evaluations make it break even, `relax`): near onset the contact
//! stiffnesses exceed the soft modes' by the inverse overlap, and with γI alone the
//! minimisations there took most of a packing's time (prolate w = 1.5, N = 400, five seeds:
//! 54k–100k energy evaluations, median 41.8 s, against 18k–48k and 16.8 s preconditioned).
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
//! no gap). For spheres the search therefore stops there instead of going on to
//! `onset_u_tol`; φ then differs from φ_J by O(√(U/N)), far below the seed scatter. It descends
//! towards onset by factors of 100 in U/N: a deep jump lands on the stalled states above, whose
//! minimisations are the most expensive of all.
//!
//! The bracket can close on a jammed end outside the target window: a branch of jammed packings
//! may unjam discontinuously on decompression (a contact opens and the network loses its
//! rigidity at finite pressure), or the jammed end may belong to another history than the
//! unjammed one (a packing decompressed and recompressed past it without jamming). The search
//! then starts again from the last unjammed packing, compressing by Δφ
//! (`Jammed::branch_restarts`, at most `MAX_RESTARTS`, after which the closest jammed packing is
//! returned and its U/N shows that the window was missed).

use super::objective::{BalanceTest, EnergyObjective};
use super::search::{s_target, Bracket, SearchMethod};
use crate::contact::ContactError;
use crate::energy::{force_balance, network, GaussNewtonParams, Network, System};
use crate::geometry::Shape;
use crate::minimize::{FireParams, LbfgsParams, Method, Minimizer, Norm, StopCriteria, StopReason};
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
    /// Energy per particle of the reported sphere onset packing: the search goes on from the
    /// U_tol packing to the first jammed packing with `onset_u_tol` < U/N < 2 `onset_u_tol`, or
    /// to the first certified isostatic one (module docs). Default 1e-16; equal to `u_tol` to
    /// stop at the paper's packing.
    pub onset_u_tol: f64,
    /// Descend to `onset_u_tol` for every shape, not only spheres. Default false: other shapes
    /// report the paper's packing at U_tol (module docs).
    #[serde(default)]
    pub onset_all_shapes: bool,
    /// How the bracket around onset is narrowed. Default: the safeguarded secant.
    #[serde(default)]
    pub search: SearchMethod,
    /// Force-balance threshold Δ on ⟨|Σ_j f_ij|⟩/⟨|f_ij|⟩. Default 1e-4 (paper).
    pub force_balance_tol: f64,
    /// Packing fraction of the initial dilute state. Default 0.1.
    pub phi_init: f64,
    /// Main minimiser. Default L-BFGS (paper) with the memory of [`PROTOCOL_LBFGS_MEMORY`]
    /// ([`Protocol1Params::for_shape`]: [`SPHERE_LBFGS_MEMORY`] for spheres).
    pub minimizer: Method,
    /// Second minimiser: takes over when the main one stalls, and confirms the final minimum.
    /// Default FIRE.
    pub confirm: Method,
    /// L-BFGS's initial inverse Hessian: the Gauss–Newton Hessian of the current contacts
    /// (`energy::gauss_newton`), or `None` for the plain γI. Default: on, default settings.
    /// Not used for spheres (`relax`).
    /// (Packing files written before it existed read as `None`, as they were computed.)
    #[serde(default)]
    pub preconditioner: Option<GaussNewtonParams>,
    /// The fast phase's early verdict on a step past onset (module docs), or `None` to wait for
    /// force balance Δ there too. Default: on, default settings. (Packing files written before
    /// it existed read as `None`, as they were computed.)
    #[serde(default)]
    pub overshoot: Option<BalanceTest>,
    /// Each minimisation stops at the first point the minimiser accepts, after its start, where
    /// the jammed criterion itself holds (U/N > U_tol, force balance < Δ), instead of running on
    /// to the gradient tolerance that bounds it (module docs). Not for spheres. Default true.
    /// (Packing files written before it existed read as false, as they were computed.)
    #[serde(default)]
    pub stop_at_balance: bool,
    /// Each Δφ step of the walk to onset starts from the extrapolation of the two unjammed
    /// packings before it (a predictor along the compression path), not from an affine
    /// rescaling of the last one (module docs). Default false, the paper's affine start;
    /// [`Protocol1Params::for_shape`] turns it on for p < 1 ([`walk_predictor_pays`]). (Packing
    /// files written before it existed read as false, as they were computed.)
    #[serde(default)]
    pub walk_predictor: bool,
    /// Largest number of compression/decompression steps. Default 2000.
    pub max_steps: usize,
    /// Iterations per minimisation round. Default 20 000.
    pub max_iterations: usize,
    /// Relative energy drop under the confirming minimiser above which the minimum is not
    /// confirmed. Default 1e-3.
    pub confirm_tol: f64,
}

impl Protocol1Params {
    /// The defaults for `shape`: as [`Protocol1Params::default`], with the L-BFGS memory of
    /// [`protocol_lbfgs_memory`] in both minimiser slots and the walk's predictor where it
    /// pays ([`walk_predictor_pays`]).
    pub fn for_shape(shape: &Shape) -> Protocol1Params {
        let memory = protocol_lbfgs_memory(shape);
        let d = Protocol1Params::default();
        let with_memory = |m: Method| match m {
            Method::Lbfgs(l) => Method::Lbfgs(LbfgsParams { memory, ..l }),
            other => other,
        };
        Protocol1Params {
            minimizer: with_memory(d.minimizer),
            confirm: with_memory(d.confirm),
            walk_predictor: walk_predictor_pays(shape),
            ..d
        }
    }
}

impl Default for Protocol1Params {
    fn default() -> Self {
        Protocol1Params {
            delta_phi: 1e-3,
            fast_delta_phi: 1e-2,
            u_tol: 1e-10,
            onset_u_tol: 1e-16,
            onset_all_shapes: false,
            search: SearchMethod::default(),
            force_balance_tol: 1e-4,
            phi_init: 0.1,
            minimizer: Method::Lbfgs(protocol_lbfgs(PROTOCOL_LBFGS_MEMORY)),
            confirm: Method::Fire(FireParams::default()),
            preconditioner: Some(GaussNewtonParams::default()),
            overshoot: Some(BalanceTest::overshoot()),
            stop_at_balance: true,
            walk_predictor: false,
            max_steps: 2000,
            max_iterations: 20_000,
            confirm_tol: 1e-3,
        }
    }
}

/// L-BFGS pairs kept by the protocol's minimiser: 30, not the generic 10. Near onset the
/// Hessian's spectrum spans many decades (the stiffness of the soft modes vanishes with the
/// pressure) and a longer memory resolves more of it: prolate w = 1.5 at N = 400, seeds 2–5,
/// took 51k–100k energy evaluations (mean 67k) against 71k–131k (mean 102k) with 10, at the
/// same φ_J scatter; 50 gave no further gain on seeds 2–3 at more work per iteration.
pub const PROTOCOL_LBFGS_MEMORY: usize = 30;

/// L-BFGS pairs for spheres: 20. Their closed-form evaluation (~25 µs at N = 400) is cheap next
/// to the two-loop recursion (4m passes over the 3N coordinates), and they are not
/// preconditioned: N = 400, seeds 1–10, two processes at once, memory 20 took a median 1.8 s
/// (mean 1.9 s, 35k evaluations, 55 µs each) against 2.4 s (2.7 s, 42k, 64 µs) with 30, 2.4 s
/// with 12 and 2.0 s with 8, every packing isostatic and φ_J the same within its scatter
/// (0.6336 ± 0.0028 against 0.6331 ± 0.0020).
pub const SPHERE_LBFGS_MEMORY: usize = 20;

/// The protocol's L-BFGS memory for `shape`: [`SPHERE_LBFGS_MEMORY`] for spheres,
/// [`PROTOCOL_LBFGS_MEMORY`] otherwise.
pub fn protocol_lbfgs_memory(shape: &Shape) -> usize {
    if shape.is_sphere() {
        SPHERE_LBFGS_MEMORY
    } else {
        PROTOCOL_LBFGS_MEMORY
    }
}

/// Whether the walk's predictor (`Protocol1Params::walk_predictor`) is used for `shape` by
/// default: for p < 1, whose sharp tips and edges make the minimisations near onset crawl along
/// the soft directions that the previous step's relaxation already found (it saved work on three
/// of the four p < 1 families measured); not for ellipsoids and p > 1, where it cost more than
/// it saved (module docs).
pub fn walk_predictor_pays(shape: &Shape) -> bool {
    shape.p() < 1.0
}

/// The protocol's L-BFGS settings with `memory` pairs.
pub fn protocol_lbfgs(memory: usize) -> LbfgsParams {
    LbfgsParams {
        memory,
        ..LbfgsParams::default()
    }
}

/// Why Protocol 1 failed.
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
    /// Judged jammed by the overshoot test (balanced to its looser threshold only).
    pub overshoot: bool,
}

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
}

/// Restarts of the search (`Jammed::branch_restarts`) before it settles for the closest jammed
/// packing it has.
const MAX_RESTARTS: usize = 4;

/// Exceptional events of the search, reported with the packing.
#[derive(Clone, Copy, Debug, Default)]
struct Tally {
    rejected_hypostatic: usize,
    branch_restarts: usize,
    fast_retreats: usize,
    unresolved_onset: bool,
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
/// hands over to the second minimiser. With `params.stop_at_balance` (not for spheres) the
/// minimiser stops at the first point after its start where the jammed criterion holds, and with
/// `overshoot` at the first where that test holds (the fast phase's verdict, module docs); either
/// is returned as jammed at once.
pub fn relax(
    system: &mut System,
    params: &Protocol1Params,
    overshoot: Option<BalanceTest>,
) -> Result<Relaxed, ProtocolError> {
    const ROUNDS: usize = 8;
    let n = system.n() as f64;
    let k = system.coords_per_particle();
    let mut grad = vec![0.0; system.n() * k];
    let mut evaluations = 0;
    let mut last_reason = StopReason::MaxIterations;
    let mut use_second = false;
    let mut used = [false; 2];
    // the jammed criterion at the points the minimiser accepts (not for spheres: module docs)
    let criterion = (params.stop_at_balance && !system.shape.is_sphere()).then_some(BalanceTest {
        force_balance_tol: params.force_balance_tol,
        u_min: params.u_tol,
    });
    for round in 0..=ROUNDS {
        let u = system.energy_grad(&mut grad)?;
        let contacts = system.last_contacts();
        let balance = force_balance(&grad, k, contacts);
        if u / n < params.u_tol {
            return Ok(Relaxed {
                u_per_particle: u / n,
                jammed: false,
                balance,
                reason: last_reason,
                evaluations,
                overshoot: false,
            });
        }
        if round > 0 && balance < params.force_balance_tol {
            return Ok(Relaxed {
                u_per_particle: u / n,
                jammed: true,
                balance,
                reason: last_reason,
                evaluations,
                overshoot: false,
            });
        }
        if round == ROUNDS {
            let names = match used {
                [true, true] => format!(
                    "{} and {}",
                    params.minimizer.label(),
                    params.confirm.label()
                ),
                [false, true] => format!("{} alone", params.confirm.label()),
                _ => format!("{} alone", params.minimizer.label()),
            };
            return Err(ProtocolError::Unresolved {
                phi: system.phi(),
                reason: last_reason,
                u_per_particle: u / n,
                balance,
                tried: format!(
                    "{ROUNDS} rounds of {names}, at most {} iterations each",
                    params.max_iterations
                ),
            });
        }
        // An RMS gradient t = Δ f̄ / (2√k) over the n·k coordinates bounds the mean net force
        // over the m particles with contacts by √(n/m)·√k·t ≈ Δ f̄ / 2 (Cauchy–Schwarz); the
        // margin absorbs the change of f̄ during the run and a few contact-free particles. (A
        // max-abs test would bound every particle, which the paper's mean criterion does not ask,
        // at several times the iterations near onset.) The criterion itself is re-checked above.
        let mean_f = contacts
            .iter()
            .map(|c| c.interaction.force_i.norm())
            .sum::<f64>()
            / contacts.len().max(1) as f64;
        let stop = StopCriteria {
            value_tol: Some(n * params.u_tol),
            grad_tol: 0.5 * params.force_balance_tol * mean_f / (k as f64).sqrt(),
            grad_norm: Norm::Rms,
            max_iterations: params.max_iterations,
            ..StopCriteria::default()
        };
        let method = if use_second {
            params.confirm
        } else {
            params.minimizer
        };
        used[use_second as usize] = true;
        // Spheres are not preconditioned: their pair solve is a closed form, so the factor
        // costs as much as the evaluations it saves (N = 400, seeds 1–5, one machine state:
        // mean 3.5 s either way, medians 3.2 s preconditioned and 3.6–3.8 s plain, at 31k
        // against 51k evaluations), and the plain minimiser keeps their packings as they were.
        let preconditioner = params.preconditioner.filter(|_| !system.shape.is_sphere());
        let mut obj = EnergyObjective::new(system)
            .with_preconditioner(preconditioner)
            .with_stop_tests(criterion, overshoot);
        let report = method.minimize(&mut obj, &stop);
        if let Some(e) = obj.failure.take() {
            return Err(e.into());
        }
        evaluations += report.evaluations;
        if report.reason == StopReason::ObjectiveTest {
            let verdict = obj.verdict.expect("a stop test records its verdict");
            return Ok(Relaxed {
                u_per_particle: report.value / n,
                jammed: true,
                balance: verdict.balance,
                reason: report.reason,
                evaluations,
                overshoot: verdict.overshoot,
            });
        }
        last_reason = report.reason;
        // Stalls and failed line searches go to the other minimiser; tolerances, and a run cut
        // off by its iteration limit, to another round of the same one (near onset L-BFGS
        // converges slowly but steadily, where a switch to FIRE spends a round for nothing:
        // 20 000 iterations for 4e-4 of U/N on a prolate packing at U/N ≈ 1.5e-10).
        use_second = match report.reason {
            StopReason::ValueTolerance | StopReason::GradientTolerance => false,
            StopReason::ObjectiveTest => unreachable!("returned above"),
            StopReason::MaxIterations | StopReason::MaxEvaluations => use_second,
            StopReason::Stalled | StopReason::LineSearchFailed | StopReason::NonFinite => {
                !use_second
            }
        };
    }
    unreachable!("the loop returns at round ROUNDS")
}

/// Sets the box so that the packing fraction is `phi`, scaling the centres affinely.
pub(crate) fn set_phi(system: &mut System, phi: f64) {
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
        && params.force_balance_tol > 0.0
        && params.max_iterations > 0
        && params
            .overshoot
            .is_none_or(|o| o.force_balance_tol > 0.0 && o.u_min > params.u_tol))
    {
        return Err(ProtocolError::BadParams(format!("{params:?}")));
    }
    let start_evals = system.counters.evaluations;
    let mut phi = system.phi();
    let mut step = params.fast_delta_phi;
    let mut fast = params.fast_delta_phi > params.delta_phi;
    let mut last_unjammed = system.clone();
    let mut last_unjammed_u = 0.0;
    // onset bracketed between an unjammed and a jammed packing (after the first jammed state)
    let mut bracket: Option<Bracket<System>> = None;
    // the energy target: U_tol first, then onset_u_tol
    let mut target = *params;
    let mut at_u_tol = None;
    let mut tally = Tally::default();
    let done = |system: System, at_u_tol: Option<AtUTol>, steps: usize, tally: Tally| {
        finish(system, params, at_u_tol, steps, start_evals, tally)
    };
    for k in 0..params.max_steps {
        let overshoot = if fast { params.overshoot } else { None };
        let mut r = match relax(&mut system, &target, overshoot) {
            Ok(r) => r,
            Err(ProtocolError::Unresolved { .. }) if at_u_tol.is_some() => {
                // Past the paper's packing, near U/N ~ onset_u_tol, neither minimiser reached
                // force balance or U/N < onset_u_tol: end with the certified jammed packing
                // closest to onset (counted, `Jammed::unresolved_onset`).
                let b = bracket.as_ref().expect("the onset phase has a bracket");
                restore(&mut system, b.lowest_jammed().clone());
                tally.unresolved_onset = true;
                return done(system, at_u_tol, k + 1, tally);
            }
            Err(ProtocolError::Unresolved { .. }) if fast => {
                // A fast step can land where neither minimiser resolves the state (p = 3 cubes
                // crystallising at φ ≈ 0.87 pin aligned faces, whose energy has a |θ|^q cusp,
                // q = 2p/(2p − 1) < 2, so the torque cannot be balanced): treated as an
                // overshoot, counted (`Jammed::fast_retreats`), and the paper's steps resume
                // from the last unjammed packing.
                fast = false;
                step = params.delta_phi;
                tally.fast_retreats += 1;
                phi = compress_from(&mut system, &last_unjammed, step);
                continue;
            }
            Err(e) => return Err(e),
        };
        let dof = system.shape.dof();
        let mut net = None;
        // the overshoot test's verdict is balanced to 1e-2 only: the count certifies nothing
        // there, and the step is retreated from below in any case
        if r.jammed {
            let nw = network(system.n(), dof, system.last_contacts());
            if !r.overshoot && !rigid_by_count(&nw, dof) {
                // unjammed in exact arithmetic, whatever its energy: a lower bound of onset
                r.jammed = false;
                r.u_per_particle = 0.0;
                tally.rejected_hypostatic += 1;
            } else {
                net = Some(nw);
            }
        }
        progress(&Progress {
            step: k,
            // the packing's own φ (from its box), as its summary reports it: the target φ the
            // box was scaled to can differ from it in the last bit
            phi: system.phi(),
            u_per_particle: r.u_per_particle,
            delta_phi: bracket.as_ref().map_or(step, Bracket::width),
            jammed: r.jammed,
            evaluations: r.evaluations,
            n_contacts: net.as_ref().map_or(0, |n| n.n_contacts),
            n_contacts_iso: net.as_ref().map_or(0, |n| n.n_contacts_iso),
        });
        let onset_network = net.as_ref().is_some_and(|n| onset_network_by_count(n, dof));
        if r.jammed && fast {
            // overshot during the fast phase: back to the last unjammed packing, fine steps
            fast = false;
            step = params.delta_phi;
            phi = compress_from(&mut system, &last_unjammed, step);
            continue;
        }
        if r.jammed && r.u_per_particle < 2.0 * target.u_tol {
            let net = net
                .as_ref()
                .expect("a certified jammed state has its network");
            // the paper's packing: recorded, then (spheres) the search goes on towards onset
            at_u_tol.get_or_insert_with(|| AtUTol {
                phi: system.phi(),
                u_per_particle: r.u_per_particle,
                n_contacts: net.n_contacts,
                n_rattlers: net.n_rattlers,
                n_contacts_iso: net.n_contacts_iso,
                z: net.z,
            });
            let descend = target.u_tol > params.onset_u_tol
                && (dof == 3 || params.onset_all_shapes)
                && !onset_network;
            if !descend {
                return done(system, at_u_tol, k + 1, tally);
            }
            target.u_tol = params.onset_u_tol;
            if let Some(b) = bracket.as_mut() {
                b.retarget(target.u_tol);
            }
        } else if r.jammed && at_u_tol.is_some() && onset_network {
            return done(system, at_u_tol, k + 1, tally);
        }
        let s = r.u_per_particle.sqrt();
        let b = match bracket.as_mut() {
            None if !r.jammed => {
                let before = std::mem::replace(&mut last_unjammed, system.clone());
                last_unjammed_u = r.u_per_particle;
                phi += step;
                set_phi(&mut system, phi);
                // the walk's last two packings, one Δφ step apart: extrapolate (module docs)
                let (a, c) = (before.phi(), last_unjammed.phi());
                if params.walk_predictor && !fast && ((c - a) - step).abs() < 1e-6 * step {
                    start_predicted(&mut system, &before, &last_unjammed, (phi - a) / (c - a));
                }
                continue;
            }
            None => bracket.insert(Bracket::new(
                params.search,
                target.u_tol,
                (last_unjammed.phi(), last_unjammed_u),
                (phi, s),
                system.clone(),
            )),
            Some(b) => {
                if r.jammed {
                    b.record_jammed(phi, s, system.clone());
                } else {
                    b.record_unjammed(phi, r.u_per_particle);
                    last_unjammed = system.clone();
                    last_unjammed_u = r.u_per_particle;
                }
                b
            }
        };
        if b.width() < 1e-12 * phi {
            let lowest_u = b.lowest_s().powi(2);
            if lowest_u >= 2.0 * target.u_tol && tally.branch_restarts < MAX_RESTARTS {
                // The bracket closed on a jammed end outside the window: that branch unjams
                // discontinuously, or belongs to another history than the unjammed end
                // (module docs). Start again from the last unjammed packing, compressing by Δφ.
                bracket = None;
                target = *params;
                at_u_tol = None;
                tally.branch_restarts += 1;
                phi = compress_from(&mut system, &last_unjammed, params.delta_phi);
                continue;
            }
            // φ is resolved to rounding: the certified jammed packing closest to onset
            restore(&mut system, b.lowest_jammed().clone());
            return done(system, at_u_tol, k + 1, tally);
        }
        let aim = if dof == 3 && at_u_tol.is_some() {
            // spheres: the count certificate usually ends the search far above onset_u_tol, and
            // a deep jump lands on marginal, stalled states (module docs): descend by factors
            // of 100 in U/N
            s_target(target.u_tol).max(0.1 * b.lowest_s())
        } else {
            s_target(target.u_tol)
        };
        phi = b.next(aim);
        set_phi(&mut system, phi);
        if let Some((a, c, t)) = b.predictor(phi) {
            // start from the branch's extrapolation, not an affine rescaling (module docs)
            start_predicted(&mut system, a, c, t);
        }
    }
    Err(ProtocolError::TooManySteps(params.max_steps))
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

/// Measures the jammed packing and confirms it with the second minimiser.
fn finish(
    mut system: System,
    params: &Protocol1Params,
    at_u_tol: Option<AtUTol>,
    steps: usize,
    start_evals: u64,
    tally: Tally,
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
    // the confirmation's evaluations count with the others (the wall time includes them too)
    let confirm_evaluations = probe.counters.evaluations - system.counters.evaluations;
    let u1 = report.value;
    let confirmed = u1 >= u0 * (1.0 - params.confirm_tol) && u1 / n > params.onset_u_tol;
    let net = network(system.n(), system.shape.dof(), contacts);
    let pressure = System::pressure(contacts, system.pbc.volume());
    Ok(Jammed {
        at_u_tol,
        phi: system.phi(),
        u_per_particle: u0 / n,
        pressure,
        force_balance: force_balance(&grad, k, contacts),
        network: net,
        confirmed,
        steps,
        energy_evaluations: system.counters.evaluations - start_evals + confirm_evaluations,
        confirm_evaluations,
        rejected_hypostatic: tally.rejected_hypostatic,
        branch_restarts: tally.branch_restarts,
        fast_retreats: tally.fast_retreats,
        unresolved_onset: tally.unresolved_onset,
        system,
    })
}
