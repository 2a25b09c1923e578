//! The contact scale factor η of a posed pair, its tangency point and normal.
//!
//! η is the factor by which both particles, each scaled about its own centre, are exactly tangent
//! (η < 1: overlap). One entry, [`contact`], picks the cheapest exact method the pair allows:
//!
//! | pair | method | file |
//! |---|---|---|
//! | two spheres | closed form η = \|r\|/(R_i + R_j) | `sphere.rs` |
//! | p = 1 | Perram–Wertheim: 1-D maximisation in λ, inner minimum in closed form | `ellipsoid.rs` |
//! | p > 1 | primal: Newton on the tangency system of the squared gauges ψ = f^{1/p} | `primal.rs` |
//! | p < 1 | support form: Newton on min h_i(−n) + h_j(n) over r·n = 1 | `support.rs` |
//!
//! Each general-p formulation is used where its exponent is ≥ 2 (2p for the primal, q = 2p/(2p−1)
//! for the support form), so its Hessian is bounded. Every solve ends with a certificate
//! (`pair.rs`): its point X bounds η from above and its normal n from below; the relative gap
//! between the bounds is the convergence test and is reported. A solve that does not converge
//! falls back to the other formulation (counted in [`Diagnostics::fallbacks`]), and if that fails
//! too the caller gets [`ContactError::NotConverged`], never a number.

pub mod broad_phase;
mod ellipsoid;
pub mod pair;
mod primal;
mod sphere;
mod support;

use crate::geometry::{Pose, Shape};
use nalgebra::Vector3;
pub use pair::PairAnchors;
use pair::PairFrame;
use serde::{Deserialize, Serialize};

/// Which algorithm produced a contact.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    Sphere,
    PerramWertheim,
    Primal,
    Support,
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Sphere => "sphere",
            Method::PerramWertheim => "perram_wertheim",
            Method::Primal => "primal",
            Method::Support => "support",
        }
    }
}

/// Solver settings. `Default` is the chosen point on `figures/contact_speed_accuracy.png`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SolverSettings {
    /// Convergence test: relative certificate gap (upper − lower bound of η) / η. Default 1e-12.
    pub gap_tol: f64,
    /// Newton steps whose size (relative to the pair's length scale) is below this are taken as
    /// converged in position and the certificate is checked. Default 1e-6.
    pub step_tol: f64,
    /// Iteration cap per method before the fallback. Default 200.
    pub max_iter: u32,
    /// Use the closed forms for spheres and p = 1 (false forces the general solvers; for tests
    /// and the speed–accuracy chart). Default true.
    pub special_cases: bool,
}

impl Default for SolverSettings {
    fn default() -> Self {
        SolverSettings {
            gap_tol: 1e-12,
            step_tol: 1e-6,
            max_iter: 200,
            special_cases: true,
        }
    }
}

/// How a solve went.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Diagnostics {
    pub method: Method,
    /// Newton iterations (function + derivative evaluations) over all methods tried.
    pub iterations: u32,
    /// Final relative certificate gap (upper − lower)/η; 0 for the closed form.
    pub gap: f64,
    /// The tolerance the gap was tested against: `gap_tol`, or the rounding floor of the
    /// certificate when that is larger (a point known to absolute precision ε|r| has a gauge known
    /// only to ~ε|r|/a_min, which matters for a tiny particle far from its partner's centre).
    pub tolerance: f64,
    /// Methods that failed before this one succeeded.
    pub fallbacks: u32,
}

/// A solved contact. Lab frame; n points from j toward i.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// Contact scale factor η (< 1: overlap).
    pub eta: f64,
    /// Tangency point X* of the scaled pair (lab coordinates).
    pub point: Vector3<f64>,
    /// Unit normal of the tangent plane, from j toward i.
    pub normal: Vector3<f64>,
    /// r_ij · n (> 0), with r_ij = r_i − r_j.
    pub r_dot_n: f64,
    /// λ of the Perram–Wertheim form (weight on i) at the solution, where the method gives it.
    pub lambda: f64,
    pub diagnostics: Diagnostics,
}

/// A previous solution of the same pair, to start from. Stored relative to particle j's centre,
/// so that it survives translations of the pair.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WarmStart {
    pub point_rel_j: Vector3<f64>,
    pub normal: Vector3<f64>,
    pub lambda: f64,
    pub eta: f64,
    /// The anchors of the powers and roots the pair's solves take ([`PairAnchors`]), updated by
    /// [`contact_update`] and [`certainly_apart`].
    pub anchors: PairAnchors,
}

impl WarmStart {
    /// The solution part.
    pub(crate) fn start(&self) -> Start {
        Start {
            point_rel_j: self.point_rel_j,
            normal: self.normal,
            lambda: self.lambda,
            eta: self.eta,
        }
    }

    /// Takes the solution `c` of the pair (j's centre `center_j`) as the next start, keeping
    /// the anchors.
    pub fn update(&mut self, c: &Contact, center_j: &Vector3<f64>) {
        self.point_rel_j = c.point - center_j;
        self.normal = c.normal;
        self.lambda = c.lambda;
        self.eta = c.eta;
    }
}

/// What a solve starts from: the last solution of the pair, if any, and the anchors it takes
/// and leaves.
struct Warm<'a> {
    start: Option<Start>,
    anchors: &'a mut PairAnchors,
}

/// The solution part of a warm start, at the scale a method works at.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Start {
    pub point_rel_j: Vector3<f64>,
    pub normal: Vector3<f64>,
    pub lambda: f64,
    pub eta: f64,
}

impl Contact {
    /// The state to warm-start the next solve of this pair from (no anchors yet).
    pub fn warm_start(&self, center_j: &Vector3<f64>) -> WarmStart {
        WarmStart {
            point_rel_j: self.point - center_j,
            normal: self.normal,
            lambda: self.lambda,
            eta: self.eta,
            anchors: PairAnchors::default(),
        }
    }
}

/// Why no contact could be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ContactError {
    #[error(
        "particles of different p ({p_i} and {p_j}) are not supported: η needs a common exponent"
    )]
    MixedP { p_i: f64, p_j: f64 },
    #[error("the two centres coincide: η = 0 and the normal is undefined")]
    CoincidentCentres,
    #[error("the centres are not finite")]
    NonFinite,
    #[error(
        "the centres are so far apart (beyond 1e154) that their squared distance overflows; \
         the pair is apart, but η cannot be computed"
    )]
    TooFarApart,
    #[error("method {0:?} does not apply to this pair")]
    NotApplicable(Method),
    #[error("contact solver did not converge ({method:?} and fallbacks, {iterations} iterations, final gap {gap:e})")]
    NotConverged {
        method: Method,
        iterations: u32,
        gap: f64,
    },
}

/// Internal result of one method: either a contact or the state it reached.
pub(crate) type Attempt = Result<Contact, (u32, f64)>;

/// Decides when a Newton iteration has converged in position. Newton's error after a step of
/// size s is predicted from the contraction of the last two steps, ρ = s/s_prev: about s ρ² in
/// the quadratic regime (and more in the linear regime of degenerate contacts, where ρ stays
/// large). The step is accepted once that prediction is below tol², i.e. the returned point and
/// normal are good to ~tol² relative, not merely the step below tol. A first step (no ρ yet) is
/// accepted only if it is itself below tol². Steps are given squared and the tests are taken on
/// powers of them (s ρ² ≤ tol² as s⁶ ≤ tol⁴ s_prev⁴): no square root or division on the
/// iteration's critical path.
#[derive(Clone, Copy, Debug)]
pub(crate) struct StepMonitor {
    prev_sq: f64,
    last_sq: f64,
}

impl StepMonitor {
    pub fn new() -> Self {
        StepMonitor {
            prev_sq: f64::INFINITY,
            last_sq: f64::INFINITY,
        }
    }
    /// Records a step of squared size `step_sq`; true when the iteration has converged.
    pub fn converged(&mut self, step_sq: f64, tol: f64) -> bool {
        let first = self.last_sq.is_infinite();
        self.prev_sq = self.last_sq;
        self.last_sq = step_sq;
        let tol2 = tol * tol;
        let tol4 = tol2 * tol2;
        step_sq <= tol4
            || (!first
                && step_sq <= tol2
                && step_sq * step_sq * step_sq <= tol4 * self.prev_sq * self.prev_sq)
    }
    /// True when the last two steps shrank by less than a factor 4: Newton is in the linear
    /// regime of a degenerate minimum (objective ~ |y|^e along y, e > 2, where the Newton step is
    /// 1/(e − 1) of the distance), and a longer step along the Newton direction pays.
    pub fn linear(&self) -> bool {
        self.prev_sq.is_finite() && self.last_sq > 0.0625 * self.prev_sq
    }
}

/// Extrapolating line search for the linear regime: from the Newton step (α = 1, value `v1`),
/// doubles α while the objective `phi(α)` keeps decreasing (up to α = 32, enough for exponents
/// e − 1 ≤ 2p_max − 1 = 7 and q − 1 ≤ 5). Returns the best α.
pub(crate) fn extrapolate(mut phi: impl FnMut(f64) -> f64, v1: f64) -> f64 {
    let (mut best, mut best_v) = (1.0, v1);
    let mut a = 2.0;
    while a <= 32.0 {
        let v = phi(a);
        if v.is_nan() || v >= best_v {
            break;
        }
        best = a;
        best_v = v;
        a *= 2.0;
    }
    best
}

/// Two spheres of radii `ri`, `rj` centred at `ci`, `cj`: the closed form, straight in the lab
/// frame (no poses, no pair frame, no rotations).
#[inline]
pub fn contact_spheres(
    ri: f64,
    ci: &Vector3<f64>,
    rj: f64,
    cj: &Vector3<f64>,
) -> Result<Contact, ContactError> {
    sphere::solve_lab(ri, ci, rj, cj)
}

/// η, X*, n for particles i and j (same p). `warm` is a previous solution of this pair.
/// Dispatches to the cheapest method the pair allows, falling back to the other formulation.
pub fn contact(
    shape_i: &Shape,
    pose_i: &Pose,
    shape_j: &Shape,
    pose_j: &Pose,
    settings: &SolverSettings,
    warm: Option<&WarmStart>,
) -> Result<Contact, ContactError> {
    if let Some(c) = closed_sphere(shape_i, pose_i, shape_j, pose_j, settings) {
        return c;
    }
    // A copy of the warm start's anchors, made in place (here and in `contact_with`): a helper
    // returning the copy, or taking a closure, was measurably slower (docs/decisions/0006).
    let mut anchors = warm.map_or_else(PairAnchors::default, |w| w.anchors);
    let from = Warm {
        start: warm.map(WarmStart::start),
        anchors: &mut anchors,
    };
    dispatch(shape_i, pose_i, shape_j, pose_j, settings, from)
}

/// The closed form, when the settings allow it and both particles are spheres.
#[inline]
fn closed_sphere(
    shape_i: &Shape,
    pose_i: &Pose,
    shape_j: &Shape,
    pose_j: &Pose,
    settings: &SolverSettings,
) -> Option<Result<Contact, ContactError>> {
    (settings.special_cases && shape_i.is_sphere() && shape_j.is_sphere()).then(|| {
        contact_spheres(
            shape_i.axes().x,
            &pose_i.center,
            shape_j.axes().x,
            &pose_j.center,
        )
    })
}

/// [`contact`] for a pair solved again and again (a packing's energy evaluations): starts from
/// `warm` if there is one, and leaves there the state to start the next solve from, the solution
/// and the anchors of the powers and roots its evaluations took (cleared on failure).
pub fn contact_update(
    shape_i: &Shape,
    pose_i: &Pose,
    shape_j: &Shape,
    pose_j: &Pose,
    settings: &SolverSettings,
    warm: &mut Option<WarmStart>,
) -> Result<Contact, ContactError> {
    if let Some(c) = closed_sphere(shape_i, pose_i, shape_j, pose_j, settings) {
        *warm = c.as_ref().ok().map(|c| c.warm_start(&pose_j.center));
        return c;
    }
    let start = warm.as_ref().map(WarmStart::start);
    let mut cold = None;
    let anchors = match warm.as_mut() {
        Some(w) => &mut w.anchors,
        None => cold.insert(PairAnchors::default()),
    };
    let result = dispatch(
        shape_i,
        pose_i,
        shape_j,
        pose_j,
        settings,
        Warm { start, anchors },
    );
    match (&result, warm.as_mut()) {
        (Ok(c), Some(w)) => w.update(c, &pose_j.center),
        (Ok(c), None) => {
            *warm = Some(WarmStart {
                anchors: cold.unwrap_or_default(),
                ..c.warm_start(&pose_j.center)
            })
        }
        (Err(_), _) => *warm = None,
    }
    result
}

/// The dispatch of [`contact`] beyond the closed sphere form, from `from`.
fn dispatch(
    shape_i: &Shape,
    pose_i: &Pose,
    shape_j: &Shape,
    pose_j: &Pose,
    settings: &SolverSettings,
    from: Warm,
) -> Result<Contact, ContactError> {
    let p = shape_i.p();
    let order: &[Method] = if settings.special_cases && p == 1.0 {
        // p = 1, cold or warm: Perram–Wertheim's 1-D Newton in λ, C(λ) solved by its adjugate,
        // is the cheapest (data/contact_speed_accuracy.csv; docs/decisions/0006).
        &[Method::PerramWertheim, Method::Primal, Method::Support]
    } else if p >= 1.0 {
        &[Method::Primal, Method::Support]
    } else {
        &[Method::Support, Method::Primal]
    };
    solve_in_order(order, shape_i, pose_i, shape_j, pose_j, settings, from)
}

/// A certificate that two particles do not overlap, from the normal of an earlier solve of the
/// pair (lab frame, from j toward i): η ≥ r_ij·n / (h_i(−n) + h_j(n)), so a bound ≥ 1 proves
/// η ≥ 1 (no energy, no force) without solving. Two support-function evaluations, taken at the
/// direction's scale r·n = 1 (the bound is scale-free), where the support form's anchors lie:
/// `warm`'s anchors serve them and keep them for the next check.
///
/// `Some(gap)` when certified: the plane normal to n separates the particles by gap ≥ 0
/// (length units), so they stay apart while their points move by less than gap in all.
pub fn certainly_apart(
    shape_i: &Shape,
    pose_i: &Pose,
    shape_j: &Shape,
    pose_j: &Pose,
    warm: &mut WarmStart,
) -> Option<f64> {
    let r = pose_i.center - pose_j.center;
    let rn = r.dot(&warm.normal);
    if rn.is_nan() || rn <= 0.0 {
        return None;
    }
    let n = warm.normal * (1.0 / rn);
    let (hi, hj) =
        warm.anchors
            .supports(shape_i, &pose_i.to_body(&-n), shape_j, &pose_j.to_body(&n));
    // h is positively homogeneous: along the unit normal normal/|normal| the supports are
    // rn·(hi, hj)/|normal|, and the plane's gap rn·(1 − hi − hj)/|normal|
    (hi + hj <= 1.0).then(|| rn * (1.0 - (hi + hj)) / warm.normal.norm())
}

/// Like [`contact`] but with exactly one method and no fallback (for cross-checks and the
/// speed–accuracy chart). `Sphere` needs two spheres and `PerramWertheim` p = 1.
pub fn contact_with(
    method: Method,
    shape_i: &Shape,
    pose_i: &Pose,
    shape_j: &Shape,
    pose_j: &Pose,
    settings: &SolverSettings,
    warm: Option<&WarmStart>,
) -> Result<Contact, ContactError> {
    let applicable = match method {
        Method::Sphere => shape_i.is_sphere() && shape_j.is_sphere(),
        Method::PerramWertheim => shape_i.p() == 1.0,
        Method::Primal | Method::Support => true,
    };
    if !applicable {
        return Err(ContactError::NotApplicable(method));
    }
    let mut anchors = warm.map_or_else(PairAnchors::default, |w| w.anchors);
    let from = Warm {
        start: warm.map(WarmStart::start),
        anchors: &mut anchors,
    };
    solve_in_order(&[method], shape_i, pose_i, shape_j, pose_j, settings, from)
}

/// Why a separation r has no finite norm: components that are not finite, or a distance whose
/// square overflows.
pub(crate) fn unrepresentable(r: &Vector3<f64>) -> ContactError {
    if r.iter().all(|x| x.is_finite()) {
        ContactError::TooFarApart
    } else {
        ContactError::NonFinite
    }
}

fn solve_in_order(
    order: &[Method],
    shape_i: &Shape,
    pose_i: &Pose,
    shape_j: &Shape,
    pose_j: &Pose,
    settings: &SolverSettings,
    from: Warm,
) -> Result<Contact, ContactError> {
    if shape_i.p() != shape_j.p() {
        return Err(ContactError::MixedP {
            p_i: shape_i.p(),
            p_j: shape_j.p(),
        });
    }
    // The warm start's anchors serve this solve's first evaluations (the pair has moved a
    // little) and keep its last ones for the next.
    let Warm {
        start: warm,
        anchors,
    } = from;
    let mut frame = PairFrame::new(shape_i, pose_i, shape_j, pose_j, anchors);
    let rn = frame.r_norm;
    if !rn.is_finite() {
        return Err(unrepresentable(&(pose_i.center - pose_j.center)));
    }
    if rn <= 1e-14 * frame.scale {
        return Err(ContactError::CoincidentCentres);
    }
    // Scale invariance: with orientations fixed, η(κ r) = κ η(r), and the tangency point scales
    // about j's centre. Far apart or deeply overlapping pairs are solved at r/κ, where η ≈ 1, so
    // that every solver works at unit scale; κ is the previous η, or the centre-line estimate.
    // (The closed form and Perram–Wertheim are scale-free as they stand.)
    let scale_free = matches!(order[0], Method::Sphere | Method::PerramWertheim);
    let kappa = match warm {
        _ if scale_free => 1.0,
        Some(w) if w.eta.is_finite() && w.eta > 0.0 => w.eta,
        _ => frame.centre_line().0,
    };
    let kappa = if (0.5..=2.0).contains(&kappa) || !kappa.is_finite() {
        1.0
    } else {
        kappa
    };
    frame.scale_by(kappa);
    let inv_kappa = 1.0 / kappa;
    let warm = warm.map(|w| Start {
        point_rel_j: w.point_rel_j * inv_kappa,
        eta: w.eta * inv_kappa,
        ..w
    });
    let warm = warm.as_ref();
    if let Some(w) = warm {
        // The last η predicts the gauge root (the pair has moved a little). The support roots
        // are anchored where the scale of the direction they take is known: by the support form
        // at its iterates, by `finish` at the certificate's direction.
        frame.anchor_gauge(w.eta);
    }
    let mut iterations = 0;
    let mut gap = f64::INFINITY;
    for (k, &m) in order.iter().enumerate() {
        let attempt = match m {
            Method::Sphere => Ok(sphere::solve(&frame)),
            Method::PerramWertheim => ellipsoid::solve(&frame, settings, warm),
            Method::Primal => primal::solve(&frame, settings, warm),
            Method::Support => support::solve(&frame, settings, warm),
        };
        match attempt {
            Ok(mut c) => {
                c.eta *= kappa;
                c.r_dot_n *= kappa;
                c.point = pose_j.center + frame.lab(&(c.point * kappa));
                c.normal = frame.lab(&c.normal);
                c.diagnostics.iterations += iterations;
                c.diagnostics.fallbacks = k as u32;
                return Ok(c);
            }
            Err((it, g)) => {
                iterations += it;
                gap = g;
            }
        }
    }
    Err(ContactError::NotConverged {
        method: order[0],
        iterations,
        gap,
    })
}

/// A method's solution before certification, in the pair frame.
pub(crate) struct Candidate {
    pub eta: f64,
    /// Tangency point X (frame coordinates, relative to j's centre).
    pub point: Vector3<f64>,
    /// Any normal direction ν with r·ν > 0, of any length (normalised here).
    pub direction: Vector3<f64>,
    pub lambda: f64,
    /// A lower bound of η the method has already evaluated exactly, r·n/(h_i(−n) + h_j(n)) at
    /// an iterate n, when it is as tight as the one at ν would be (the support form near
    /// convergence: off by the Newton decrement, second order in the last step). `None`: the
    /// certificate evaluates the supports at ν.
    pub lower: Option<f64>,
}

/// Builds a contact from a candidate, checking the certificate. `Err` carries (iterations, gap)
/// when the gap is too large.
pub(crate) fn finish(
    frame: &PairFrame,
    settings: &SolverSettings,
    method: Method,
    iterations: u32,
    cand: Candidate,
) -> Attempt {
    let Candidate {
        eta,
        point,
        direction: nu,
        lambda,
        lower,
    } = cand;
    let normal = nu * (1.0 / nu.norm());
    match lower {
        Some(_) => frame.anchor_gauge(eta),
        // The lower bound is scale-free in the direction: it is taken at ν as the method gives
        // it, where the support form's roots are already anchored.
        None => frame.anchor_roots(eta, &point, &nu),
    }
    // the support form's anchors of f sit at unit scale (`PairFrame::upper_bound`)
    let scale = if method == Method::Support && frame.shape_j.pow_f().general() {
        eta
    } else {
        1.0
    };
    let upper = frame.upper_bound(&point, scale);
    let lower = lower.unwrap_or_else(|| frame.lower_bound(&nu));
    let gap = (upper - lower) / eta;
    let slack = 32.0 * f64::EPSILON * eta;
    let tolerance = frame.gap_tolerance(settings.gap_tol);
    // A negative gap beyond rounding means inconsistent bounds: never accept it.
    let ok = eta.is_finite() && gap.is_finite() && gap.abs() <= tolerance;
    if !ok {
        return Err((
            iterations,
            if gap.is_finite() { gap } else { f64::INFINITY },
        ));
    }
    // The certified interval holds the true η; a method's own estimate can stray outside it by
    // its rounding (Perram–Wertheim's rᵀC⁻¹r for an ill-conditioned C), so clamp into it.
    let (lo, hi) = (lower.min(upper), lower.max(upper));
    let eta = if eta < lo - slack || eta > hi + slack {
        eta.clamp(lo, hi)
    } else {
        eta
    };
    Ok(Contact {
        eta,
        point,
        normal,
        r_dot_n: frame.r.dot(&normal),
        lambda,
        diagnostics: Diagnostics {
            method,
            iterations,
            gap: gap.max(0.0),
            tolerance,
            fallbacks: 0,
        },
    })
}
