//! Properties of the contact solve and the pair energy on random configurations (fixed seeds):
//! force and torque are the exact negative gradient of U (finite differences), invariances of η,
//! an independent Perram–Wertheim evaluation for p = 1, warm starts, errors and the certificate.

mod support;
use support::{random_unit, within};

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use superjam::contact::Method;
use superjam::contact::{
    contact, contact_update, Contact, ContactError, SolverSettings, WarmStart,
};
use superjam::energy::interaction;
use superjam::geometry::{Pose, Shape, ASPECT_MAX};

/// The p values exercised: the paper's, plus both ends of the supported range.
const PS: [f64; 9] = [0.6, 0.75, 0.85, 1.0, 1.25, 1.5, 2.0, 3.0, 4.0];

// ---------------------------------------------------------------------------------------------
// Random configurations
// ---------------------------------------------------------------------------------------------

/// Uniform on SO(3) (Shoemake's subgroup algorithm), written here independently of the crate.
fn random_rotation(rng: &mut ChaCha8Rng) -> UnitQuaternion<f64> {
    let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    let t = std::f64::consts::TAU;
    UnitQuaternion::from_quaternion(Quaternion::new(
        b * (t * u3).cos(),
        a * (t * u2).sin(),
        a * (t * u2).cos(),
        b * (t * u3).sin(),
    ))
}

/// Semi-axes b·e^{u_k}/√aspect_max, b uniform in [0.5, 1.5], u_k uniform in [0, ln aspect_max]:
/// aspect ratios up to `aspect_max`, sizes around b.
fn random_shape(rng: &mut ChaCha8Rng, p: f64, aspect_max: f64) -> Shape {
    let b: f64 = rng.random_range(0.5..1.5);
    let axes = [0; 3].map(|_| b * rng.random_range(0.0..aspect_max.ln()).exp() / aspect_max.sqrt());
    Shape::new(p, axes).unwrap()
}

#[derive(Clone, Copy, Debug)]
struct Pair {
    si: Shape,
    sj: Shape,
    pi: Pose,
    pj: Pose,
}

impl Pair {
    /// The pair's length scale: mean bounding radius.
    fn scale(&self) -> f64 {
        0.5 * (self.si.bounding_radius() + self.sj.bounding_radius())
    }
    fn solve(&self, settings: &SolverSettings) -> Contact {
        solve(&self.si, &self.pi, &self.sj, &self.pj, settings, None)
            .unwrap_or_else(|e| panic!("{e}: {self:?}"))
    }
    fn swapped(&self) -> Pair {
        Pair {
            si: self.sj,
            sj: self.si,
            pi: self.pj,
            pj: self.pi,
        }
    }
}

/// A random pair of common p (different semi-axes with probability 1/2), uniform random
/// orientations, a random direction of the centre line and a separation that gives η = `eta`
/// (η is linear in the separation at fixed orientations).
fn random_pair(rng: &mut ChaCha8Rng, p: f64, aspect_max: f64, eta: f64) -> Pair {
    let si = random_shape(rng, p, aspect_max);
    let sj = if rng.random_bool(0.5) {
        si
    } else {
        random_shape(rng, p, aspect_max)
    };
    let cj = Vector3::new(
        rng.random_range(-3.0..3.0),
        rng.random_range(-3.0..3.0),
        rng.random_range(-3.0..3.0),
    );
    let u = random_unit(rng);
    let pj = Pose::new(cj, random_rotation(rng));
    let qi = random_rotation(rng);
    let probe = Pair {
        si,
        sj,
        pi: Pose::new(cj + u, qi),
        pj,
    };
    let e1 = probe.solve(&SolverSettings::default()).eta;
    Pair {
        pi: Pose::new(cj + u * (eta / e1), qi),
        ..probe
    }
}

/// The rounding floor of the certificate: a point known to absolute precision ~ε|r| has a gauge
/// known only to ~ε|r|/a_min. For |r|/a_min below ~70 it is under the default gap_tol = 1e-12,
/// which covers almost all configurations here; where it is larger (the extreme separations,
/// and a few far-apart pairs with a thin particle) the crate tests the gap against it instead
/// (`Diagnostics::tolerance`, 64ε|r|/a_min), and so does this check.
fn gap_floor(si: &Shape, sj: &Shape, pi: &Pose, pj: &Pose) -> f64 {
    let amin = si.axes().min().min(sj.axes().min());
    64.0 * f64::EPSILON * (pi.center - pj.center).norm() / amin
}

/// Every solve in this file goes through here, so every returned contact is checked: finite,
/// certified (gap ≤ gap_tol, or ≤ the rounding floor of the certificate where that is larger),
/// unit normal, r·n > 0 and equal to (r_i − r_j)·n, and its interaction finite.
fn solve(
    si: &Shape,
    pi: &Pose,
    sj: &Shape,
    pj: &Pose,
    settings: &SolverSettings,
    warm: Option<&WarmStart>,
) -> Result<Contact, ContactError> {
    let res = contact(si, pi, sj, pj, settings, warm);
    if let Ok(c) = &res {
        let finite = c.eta.is_finite()
            && c.point.iter().all(|v| v.is_finite())
            && c.normal.iter().all(|v| v.is_finite())
            && c.r_dot_n.is_finite()
            && c.lambda.is_finite()
            && c.diagnostics.gap.is_finite();
        assert!(finite, "non-finite contact {c:?}");
        assert!(c.eta > 0.0, "η = {} ≤ 0", c.eta);
        let allowed = settings.gap_tol.max(gap_floor(si, sj, pi, pj));
        assert!(
            c.diagnostics.gap <= allowed && c.diagnostics.gap >= 0.0,
            "gap {:e} > gap_tol {:e} (rounding floor {:e})",
            c.diagnostics.gap,
            settings.gap_tol,
            gap_floor(si, sj, pi, pj)
        );
        // unit to rounding (a normalised vector's norm, recomputed, is within a few ulps of 1)
        assert!(
            (c.normal.norm() - 1.0).abs() <= 16.0 * f64::EPSILON,
            "|n| = {}",
            c.normal.norm()
        );
        assert!(c.r_dot_n > 0.0, "r·n = {}", c.r_dot_n);
        let r = pi.center - pj.center;
        assert!(
            (c.r_dot_n - r.dot(&c.normal)).abs() <= 1e-14 * r.norm(),
            "r_dot_n inconsistent"
        );
        let it = interaction(c, &pi.center, &pj.center);
        let all = [it.force_i, it.torque_i, it.force_j, it.torque_j];
        assert!(
            it.energy.is_finite() && all.iter().all(|v| v.iter().all(|x| x.is_finite())),
            "non-finite {it:?}"
        );
    }
    res
}

/// Upper bound on |η − η_exact| / η that the certificate of a solve of `pair` guarantees: the
/// gap, plus the slack `finish` allows between η and its bounds (32ε), plus the rounding of the
/// bounds themselves: the gauges are evaluated at a point known to ~ε|r| absolute, i.e. to
/// ~ε|r|/a_min relative, which is the crate's rounding floor 64ε|r|/a_min (`gap_floor`).
fn certified(c: &Contact, pair: &Pair) -> f64 {
    c.diagnostics.gap + 64.0 * f64::EPSILON + gap_floor(&pair.si, &pair.sj, &pair.pi, &pair.pj)
}

// ---------------------------------------------------------------------------------------------
// Force and torque = −∇U
// ---------------------------------------------------------------------------------------------

fn energy(pair: &Pair) -> f64 {
    let c = pair.solve(&SolverSettings::default());
    interaction(&c, &pair.pi.center, &pair.pj.center).energy
}

/// −∂U/∂r_i, −∂U/∂θ_i, −∂U/∂r_j, −∂U/∂θ_j by central differences with steps `h` (length) and
/// `ha` (angle; lab rotation vectors through `Pose::rotated`, q ← exp(θ/2) ⊗ q).
fn fd_generalised_forces(pair: &Pair, h: f64, ha: f64) -> [Vector3<f64>; 4] {
    let mut out = [Vector3::zeros(); 4];
    for k in 0..3 {
        let mut e = Vector3::zeros();
        e[k] = 1.0;
        let minus_diff = |f: &dyn Fn(&mut Pair, f64)| {
            let (mut a, mut b) = (*pair, *pair);
            f(&mut a, 1.0);
            f(&mut b, -1.0);
            -(energy(&a) - energy(&b))
        };
        out[0][k] = minus_diff(&|q, s| q.pi = q.pi.translated(&(e * (s * h)))) / (2.0 * h);
        out[1][k] = minus_diff(&|q, s| q.pi = q.pi.rotated(&(e * (s * ha)))) / (2.0 * ha);
        out[2][k] = minus_diff(&|q, s| q.pj = q.pj.translated(&(e * (s * h)))) / (2.0 * h);
        out[3][k] = minus_diff(&|q, s| q.pj = q.pj.rotated(&(e * (s * ha)))) / (2.0 * ha);
    }
    out
}

/// Relative mismatch of a candidate (F_i, τ_i, F_j, τ_j) against the finite differences: force
/// errors over |F|, torque errors over ℓ|F| (a torque is a lever arm ~ℓ times the force).
fn mismatch(cand: &[Vector3<f64>; 4], fd: &[Vector3<f64>; 4], fref: f64, ell: f64) -> f64 {
    let ef = (cand[0] - fd[0]).norm().max((cand[2] - fd[2]).norm()) / fref;
    let et = (cand[1] - fd[1]).norm().max((cand[3] - fd[3]).norm()) / (ell * fref);
    ef.max(et)
}

/// Steps of the central differences, relative to the pair scale ℓ (translations) and in radians
/// (rotations). Error of a central difference of U with step h, relative to |F| = |U′|:
/// - truncation h²|U‴|/(6|U′|). With U = g(η), g = (1 − η²)²/2, U‴/U′ is dominated by
///   g‴η′²/g′ ~ 6/(1 − η²)/ℓ², i.e. ~300/ℓ² at η = 0.99, times shape factors (curvature): about
///   C (h/ℓ)² with C ≲ 100 seen (measured with h/ℓ = 1e-3 … 1e-5, exactly quadratic), so ~1e-8;
/// - rounding/convergence noise ε_U/h. Each U carries the error of its η; the certificate
///   guarantees |δη|/η ≤ gap ≤ 1e-12, so |δU| ≤ |g′| η gap and, with |F| = |g′| η/(r·n), the
///   relative error is ≤ gap (r·n)/h ≤ 1e-12 · 2ℓ/h = 2e-7 in the worst case (in practice η is
///   converged to ~1e-16 and the noise is ~1e-10 at this step).
///
/// h = 1e-5 balances the two for the worst-case certified noise (the optimum of
/// C h² + 2e-12/h is h ~ 1e-5 for C ~ 100); the tolerance 1e-6 covers both bounds with a factor
/// ~4. It is 4 orders of magnitude below what the paper's eq. (3) gets wrong: its force is
/// −F/η (wrong sign: error ≥ 2|F|), and even with the sign corrected η in place of η² is off
/// by 1/η − 1 ≥ 1% for η ≤ 0.99.
const FD_STEP: f64 = 1e-5;
const FD_TOL: f64 = 1e-6;

#[test]
fn force_and_torque_are_the_exact_negative_gradient() {
    let mut rng = ChaCha8Rng::seed_from_u64(0xF0CE);
    let set = SolverSettings::default();
    let mut report = Vec::new();
    let mut failures = Vec::new();
    for &p in &PS {
        let (mut worst, mut best_wrong) = (0.0f64, f64::INFINITY);
        for case in 0..40 {
            let eta = rng.random_range(0.5..0.99);
            let pair = random_pair(&mut rng, p, 8.0, eta);
            let ell = pair.scale();
            let c = pair.solve(&set);
            assert!((c.eta - eta).abs() < 1e-9, "η = {} for target {eta}", c.eta);
            let it = interaction(&c, &pair.pi.center, &pair.pj.center);
            let e2 = c.eta * c.eta;
            assert!((it.energy - 0.5 * (1.0 - e2).powi(2)).abs() <= 1e-15);
            assert_eq!(it.force_j, -it.force_i);
            let fd = fd_generalised_forces(&pair, FD_STEP * ell, FD_STEP);
            let exact = [it.force_i, it.torque_i, it.force_j, it.torque_j];
            let fref = it.force_i.norm();
            let err = mismatch(&exact, &fd, fref, ell);
            worst = worst.max(err);
            if !within(err, FD_TOL) {
                failures.push(format!(
                    "p={p} case {case} η={}: mismatch {err:e} > {FD_TOL:e}; {pair:?}",
                    c.eta
                ));
            }
            // The paper's eq. (3), F = 2ζη n/(r·n) with ζ = η² − 1, and its magnitude-only
            // correction (η instead of η², repulsive): both must fail the same check.
            let zeta = e2 - 1.0;
            let paper_f = c.normal * (2.0 * zeta * c.eta / c.r_dot_n);
            for f in [paper_f, -paper_f] {
                let cand = [
                    f,
                    (c.point - pair.pi.center).cross(&f),
                    -f,
                    (c.point - pair.pj.center).cross(&-f),
                ];
                let wrong = mismatch(&cand, &fd, fref, ell);
                best_wrong = best_wrong.min(wrong);
                assert!(
                    wrong > 100.0 * FD_TOL,
                    "p={p}: eq. (3)-type force passes the check ({wrong:e})"
                );
            }
        }
        report.push(format!(
            "p={p}: worst {worst:.1e} (wrong formulas ≥ {best_wrong:.1e})"
        ));
    }
    eprintln!(
        "finite differences, h = {FD_STEP:e} ℓ / rad, tol {FD_TOL:e}:\n  {}",
        report.join("\n  ")
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Separated pairs (η ≥ 1) have no energy and no force; just inside, a small repulsive one.
#[test]
fn no_interaction_without_overlap() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x0FF);
    for &p in &PS {
        for eta in [1.0 + 1e-9, 1.3, 5.0] {
            let pair = random_pair(&mut rng, p, 8.0, eta);
            let c = pair.solve(&SolverSettings::default());
            let it = interaction(&c, &pair.pi.center, &pair.pj.center);
            assert_eq!(it.energy, 0.0);
            assert_eq!(
                [it.force_i, it.torque_i, it.force_j, it.torque_j],
                [Vector3::zeros(); 4]
            );
        }
        let pair = random_pair(&mut rng, p, 8.0, 1.0 - 1e-6);
        let c = pair.solve(&SolverSettings::default());
        let it = interaction(&c, &pair.pi.center, &pair.pj.center);
        assert!(it.energy > 0.0 && it.energy < 1e-11);
        // repulsive: F_i pushes i away from j
        assert!(it.force_i.dot(&(pair.pi.center - pair.pj.center)) > 0.0);
    }
}

// ---------------------------------------------------------------------------------------------
// Invariances
// ---------------------------------------------------------------------------------------------

/// Tolerance for the contact point (relative to ℓ) and normal when two solves take different
/// Newton paths to the same contact (scaled separation, warm vs cold, another method). Only η is
/// certified by the gap; X and n are as converged as the last Newton step leaves them. A solve
/// accepts a step once the error it leaves, predicted from the contraction of the last two steps,
/// is below step_tol² = 1e-12 (relative); the prediction holds up to the spread of the quadratic
/// convergence constant along the path (curvature ratios: large for thin particles and flat p > 1
/// faces), seen up to ~20 here (2e-11 in n at p = 4), so 1e-10 allows a factor 100.
/// With step_tol = 1e-9 the same comparisons agree to ~1e-13 (`scaling_with_tight_steps`).
const XN_TOL: f64 = 1e-10;

/// Worst discrepancies seen, for the report.
#[derive(Default)]
struct Worst {
    eta: f64,
    point: f64,
    normal: f64,
}

impl Worst {
    fn show(&self) -> String {
        format!(
            "η {:.1e}, X {:.1e}, n {:.1e}",
            self.eta, self.point, self.normal
        )
    }
}

/// Asserts that contact `a` agrees with the expected (η, X, n): η within the two certificates
/// (`eta_slack`, relative), X within `tol_x` ℓ and n within `tol_n`.
#[allow(clippy::too_many_arguments)]
fn agree(
    what: &str,
    a: &Contact,
    eta: f64,
    eta_slack: f64,
    point: Vector3<f64>,
    normal: Vector3<f64>,
    ell: f64,
    tol_x: f64,
    tol_n: f64,
    worst: &mut Worst,
    failures: &mut Vec<String>,
) {
    let e = (a.eta - eta).abs() / eta;
    let x = (a.point - point).norm() / ell;
    let n = (a.normal - normal).norm();
    worst.eta = worst.eta.max(e);
    worst.point = worst.point.max(x);
    worst.normal = worst.normal.max(n);
    if !(within(e, eta_slack) && within(x, tol_x) && within(n, tol_n)) {
        failures.push(format!(
            "{what}: η {} vs {eta} (rel {e:e}, allowed {eta_slack:e}), X err {x:e} ℓ, n err {n:e}; {:?}",
            a.eta, a.diagnostics
        ));
    }
}

/// Swap, rigid motion and separation scaling, on pairs overlapping and apart (η ∈ [0.3, 2]).
///
/// η must agree within the sum of the two certificates (each solve brackets the exact η within
/// its gap ≤ 1e-12): a rigorous bound, ~1e-12. Point and normal are not certified by the gap.
/// A swap or a rigid motion leaves each solver's iteration the same up to rounding (the solvers
/// work relative to j's centre, in lab axes, and the pair is solved by the same method), so its
/// point and normal must agree to rounding amplified by the contact's conditioning: 1e-12 (ℓ
/// for X; up to ~6e-14 seen). Scaling the separation changes the iteration path: X and n to
/// XN_TOL.
#[test]
fn swap_rigid_motion_and_scaling_invariances() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x1A7);
    let set = SolverSettings::default();
    let mut failures = Vec::new();
    let mut report = Vec::new();
    for &p in &PS {
        let (mut ws, mut wr, mut wsc) = (Worst::default(), Worst::default(), Worst::default());
        for case in 0..150 {
            let eta = rng.random_range(0.3..2.0);
            let pair = random_pair(&mut rng, p, 8.0, eta);
            let ell = pair.scale();
            let c = pair.solve(&set);
            let tag = |w: &str| format!("p={p} case {case} {w}");

            // i ↔ j: same η and point, opposite normal
            let d = pair.swapped().solve(&set);
            let slack = certified(&c, &pair) + certified(&d, &pair);
            agree(
                &tag("swap"),
                &d,
                c.eta,
                slack,
                c.point,
                -c.normal,
                ell,
                1e-12,
                1e-12,
                &mut ws,
                &mut failures,
            );

            // rigid motion of both: X → Q X + t, n → Q n, η unchanged
            let q = random_rotation(&mut rng);
            let t = random_unit(&mut rng) * rng.random_range(0.0..10.0);
            let mv = |ps: &Pose| Pose::new(q * ps.center + t, q * ps.orientation);
            let m = Pair {
                pi: mv(&pair.pi),
                pj: mv(&pair.pj),
                ..pair
            };
            let cm = m.solve(&set);
            let slack = certified(&c, &pair) + certified(&cm, &m);
            // the translated coordinates carry rounding ~ε|t| in absolute terms
            let tol_x = 1e-12
                + 4.0 * f64::EPSILON * (t.norm() + q.transform_vector(&pair.pj.center).norm())
                    / ell;
            agree(
                &tag("rigid"),
                &cm,
                c.eta,
                slack,
                q * c.point + t,
                q * c.normal,
                ell,
                tol_x,
                1e-12,
                &mut wr,
                &mut failures,
            );

            // r → s r with orientations fixed: η → s η, X − r_j → s (X − r_j), same normal
            let s = rng.random_range(0.3..3.0);
            let cj = pair.pj.center;
            let sp = Pair {
                pi: Pose::new(cj + (pair.pi.center - cj) * s, pair.pi.orientation),
                ..pair
            };
            let cs = sp.solve(&set);
            let slack = certified(&c, &pair) + certified(&cs, &sp);
            let xs = cj + (c.point - cj) * s;
            agree(
                &tag("scale"),
                &cs,
                c.eta * s,
                slack,
                xs,
                c.normal,
                ell * s.max(1.0),
                XN_TOL,
                XN_TOL,
                &mut wsc,
                &mut failures,
            );
        }
        report.push(format!(
            "p={p}: swap [{}]  rigid [{}]  scale [{}]",
            ws.show(),
            wr.show(),
            wsc.show()
        ));
    }
    eprintln!("invariances (worst):\n  {}", report.join("\n  "));
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// The separation scaling again with step_tol = 1e-9: the Newton iterations then run into
/// rounding, and X and n agree as well as double precision determines them: n to 1e-12, X to
/// 1e-11 ℓ (near-flat p = 4 faces leave the point less determined: up to ~4e-12 seen).
#[test]
fn scaling_with_tight_steps() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x71E);
    let set = SolverSettings {
        step_tol: 1e-9,
        ..Default::default()
    };
    let mut failures = Vec::new();
    let mut report = Vec::new();
    for &p in &PS {
        let mut w = Worst::default();
        for case in 0..150 {
            let eta = rng.random_range(0.3..2.0);
            let pair = random_pair(&mut rng, p, 8.0, eta);
            let ell = pair.scale();
            let c = pair.solve(&set);
            let s = rng.random_range(0.3..3.0);
            let cj = pair.pj.center;
            let sp = Pair {
                pi: Pose::new(cj + (pair.pi.center - cj) * s, pair.pi.orientation),
                ..pair
            };
            let cs = sp.solve(&set);
            let slack = certified(&c, &pair) + certified(&cs, &sp);
            let xs = cj + (c.point - cj) * s;
            let tag = format!("p={p} case {case} tight scale");
            agree(
                &tag,
                &cs,
                c.eta * s,
                slack,
                xs,
                c.normal,
                ell * s.max(1.0),
                1e-11,
                1e-12,
                &mut w,
                &mut failures,
            );
        }
        report.push(format!("p={p}: [{}]", w.show()));
    }
    eprintln!(
        "scaling with step_tol 1e-9 (worst):\n  {}",
        report.join("\n  ")
    );
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

// ---------------------------------------------------------------------------------------------
// p = 1 against an independent Perram–Wertheim evaluation
// ---------------------------------------------------------------------------------------------

/// P = R D² Rᵀ from the pose's quaternion (nalgebra's rotation, not the crate's cache).
fn pw_matrix(s: &Shape, pose: &Pose) -> Matrix3<f64> {
    let r = pose.orientation.to_rotation_matrix().into_inner();
    let d = s.axes();
    r * Matrix3::from_diagonal(&d.component_mul(&d)) * r.transpose()
}

/// Independent PW: S(λ) = λ(1 − λ) rᵀ C(λ)⁻¹ r, C = (1 − λ) P_i + λ P_j, concave on [0, 1];
/// η² = max S by golden-section search until the bracket is below 1e-14. (The maximum value is
/// insensitive to λ: S(λ* + δ) − S(λ*) ~ S″δ²/2, so η is good to rounding even though rounding
/// limits where a comparison-based search can place λ to ~1e-8.) For the point and normal, λ* is
/// then located by bisection on the sign of S′(λ) = (1 − 2λ) rᵀu − λ(1 − λ) uᵀ(P_j − P_i)u,
/// u = C⁻¹ r, which is well-conditioned; X = r_j + λ P_j u, n = u/|u|.
fn pw_reference(pair: &Pair) -> (f64, f64, Vector3<f64>, Vector3<f64>) {
    let pi = pw_matrix(&pair.si, &pair.pi);
    let pj = pw_matrix(&pair.sj, &pair.pj);
    let r = pair.pi.center - pair.pj.center;
    let u_at = |l: f64| ((pi * (1.0 - l) + pj * l).cholesky().unwrap()).solve(&r);
    let s_at = |l: f64| l * (1.0 - l) * r.dot(&u_at(l));
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = (0.0, 1.0);
    let (mut x1, mut x2) = (b - g * (b - a), a + g * (b - a));
    let (mut f1, mut f2) = (s_at(x1), s_at(x2));
    while b - a > 1e-14 {
        if f1 < f2 {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + g * (b - a);
            f2 = s_at(x2);
        } else {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - g * (b - a);
            f1 = s_at(x1);
        }
    }
    let smax = f1.max(f2).max(s_at(0.5 * (a + b)));
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..200 {
        let l = 0.5 * (lo + hi);
        if l <= lo || l >= hi {
            break;
        }
        let u = u_at(l);
        let ds = (1.0 - 2.0 * l) * r.dot(&u) - l * (1.0 - l) * u.dot(&((pj - pi) * u));
        if ds > 0.0 {
            lo = l;
        } else {
            hi = l;
        }
    }
    let lam = 0.5 * (lo + hi);
    let u = u_at(lam);
    (
        smax.sqrt(),
        lam,
        pair.pj.center + pj * u * lam,
        u.normalize(),
    )
}

/// Random ellipsoid pairs (aspect ratios to 8, different axes half the time, η ∈ [0.3, 3]): the
/// crate's η, with the PW special case and with the general solvers, to 1e-12 relative of the
/// independent PW (whose error is ~1e-15), and within each solve's own certificate. Point and
/// normal to XN_TOL, λ to 1e-9 (see the invariances).
#[test]
fn ellipsoids_match_independent_perram_wertheim() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x9E11);
    let general = SolverSettings {
        special_cases: false,
        ..Default::default()
    };
    let (mut wpw, mut wgen) = (Worst::default(), Worst::default());
    let mut failures = Vec::new();
    for case in 0..300 {
        let eta = rng.random_range(0.3..3.0);
        let pair = random_pair(&mut rng, 1.0, 8.0, eta);
        let ell = pair.scale();
        let (eta_ref, lam_ref, x_ref, n_ref) = pw_reference(&pair);
        for (settings, w, name) in [
            (SolverSettings::default(), &mut wpw, "PW"),
            (general, &mut wgen, "general"),
        ] {
            let c = pair.solve(&settings);
            let method_ok = if settings.special_cases {
                c.diagnostics.method == Method::PerramWertheim
            } else {
                matches!(c.diagnostics.method, Method::Primal | Method::Support)
            };
            assert!(method_ok, "{name}: method {:?}", c.diagnostics.method);
            let tol = 1e-12f64.min(certified(&c, &pair) + 1e-14);
            agree(
                &format!("case {case} {name}"),
                &c,
                eta_ref,
                tol,
                x_ref,
                n_ref,
                ell,
                XN_TOL,
                XN_TOL,
                w,
                &mut failures,
            );
            if c.diagnostics.method == Method::PerramWertheim
                && !within((c.lambda - lam_ref).abs(), 1e-9)
            {
                failures.push(format!("case {case}: λ {} vs {lam_ref}", c.lambda));
            }
        }
    }
    eprintln!(
        "ellipsoids vs independent PW: PW [{}]  general [{}]",
        wpw.show(),
        wgen.show()
    );
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// Spheres of different radii: the closed form (default) and the general solvers
/// (special_cases: false) give η = |r|/(R_i + R_j), n = r̂ and X on the centre line.
#[test]
fn spheres_general_solvers_match_closed_form() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x5FE);
    let general = SolverSettings {
        special_cases: false,
        ..Default::default()
    };
    let mut failures = Vec::new();
    let (mut w0, mut w1) = (Worst::default(), Worst::default());
    for case in 0..200 {
        let (ri, rj) = (rng.random_range(0.2..2.0), rng.random_range(0.2..2.0));
        let (si, sj) = (Shape::sphere(ri).unwrap(), Shape::sphere(rj).unwrap());
        let cj = random_unit(&mut rng) * rng.random_range(0.0..5.0);
        let u = random_unit(&mut rng);
        let d = (ri + rj) * rng.random_range(0.2..3.0);
        let pair = Pair {
            si,
            sj,
            pi: Pose::new(cj + u * d, random_rotation(&mut rng)),
            pj: Pose::new(cj, random_rotation(&mut rng)),
        };
        let r = pair.pi.center - pair.pj.center;
        let eta = r.norm() / (ri + rj);
        let (x, n) = (cj + r.normalize() * (rj * eta), r.normalize());
        let ell = pair.scale();
        let c = pair.solve(&SolverSettings::default());
        assert_eq!(c.diagnostics.method, Method::Sphere);
        agree(
            &format!("case {case} closed form"),
            &c,
            eta,
            4.0 * f64::EPSILON,
            x,
            n,
            ell,
            1e-14,
            1e-14,
            &mut w0,
            &mut failures,
        );
        let g = pair.solve(&general);
        assert!(matches!(
            g.diagnostics.method,
            Method::Primal | Method::Support
        ));
        let tol = 1e-12f64.min(certified(&g, &pair) + 1e-14);
        agree(
            &format!("case {case} general"),
            &g,
            eta,
            tol,
            x,
            n,
            ell,
            XN_TOL,
            XN_TOL,
            &mut w1,
            &mut failures,
        );
    }
    eprintln!(
        "spheres: closed form [{}]  general [{}]",
        w0.show(),
        w1.show()
    );
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

// ---------------------------------------------------------------------------------------------
// Warm start
// ---------------------------------------------------------------------------------------------

/// Solve, perturb (translate each particle by 1e-3 and rotate each by 1e-3 rad, random
/// directions), solve cold and warm from the first solution: same η (within the certificates),
/// point and normal to XN_TOL (different Newton paths, see the invariances), and the warm solve
/// takes no more iterations than the cold one. A stale warm start (from an unrelated pair) must
/// still give the right answer.
#[test]
fn warm_start_agrees_and_is_no_slower() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x3A53);
    let set = SolverSettings::default();
    let mut failures = Vec::new();
    let mut report = Vec::new();
    for &p in &PS {
        let mut w = Worst::default();
        let (mut cold_its, mut warm_its, mut n) = (0u32, 0u32, 0u32);
        let mut stale: Option<WarmStart> = None;
        let mut stale_slot: Option<WarmStart> = None;
        for case in 0..60 {
            let eta = rng.random_range(0.5..1.5);
            let pair = random_pair(&mut rng, p, 8.0, eta);
            let ell = pair.scale();
            let c0 = pair.solve(&set);
            let ws = c0.warm_start(&pair.pj.center);
            let moved = Pair {
                pi: pair
                    .pi
                    .translated(&(random_unit(&mut rng) * 1e-3))
                    .rotated(&(random_unit(&mut rng) * 1e-3)),
                pj: pair
                    .pj
                    .translated(&(random_unit(&mut rng) * 1e-3))
                    .rotated(&(random_unit(&mut rng) * 1e-3)),
                ..pair
            };
            let cold = moved.solve(&set);
            // a warm solution against the cold one, within both certificates
            let against_cold =
                |tag: &str, c: &Contact, w: &mut Worst, failures: &mut Vec<String>| {
                    let slack = certified(&cold, &moved) + certified(c, &moved);
                    agree(
                        tag,
                        c,
                        cold.eta,
                        slack,
                        cold.point,
                        cold.normal,
                        ell,
                        XN_TOL,
                        XN_TOL,
                        w,
                        failures,
                    );
                };
            let warm = solve(&moved.si, &moved.pi, &moved.sj, &moved.pj, &set, Some(&ws)).unwrap();
            let tag = format!("p={p} case {case} warm");
            against_cold(&tag, &warm, &mut w, &mut failures);
            // Iteration counts compare within one method (a fallback may have solved one of
            // them by another).
            let cold_same = superjam::contact::contact_with(
                warm.diagnostics.method,
                &moved.si,
                &moved.pi,
                &moved.sj,
                &moved.pj,
                &set,
                None,
            )
            .unwrap();
            if warm.diagnostics.iterations > cold_same.diagnostics.iterations {
                failures.push(format!(
                    "{tag}: {} warm iterations > {} cold ({:?} vs {:?})",
                    warm.diagnostics.iterations,
                    cold_same.diagnostics.iterations,
                    warm.diagnostics,
                    cold_same.diagnostics
                ));
            }
            cold_its += cold.diagnostics.iterations;
            warm_its += warm.diagnostics.iterations;
            n += 1;
            if let Some(st) = &stale {
                let sw = solve(&moved.si, &moved.pi, &moved.sj, &moved.pj, &set, Some(st))
                    .unwrap_or_else(|e| panic!("p={p} case {case}: stale warm start: {e}"));
                let tag = format!("p={p} case {case} stale");
                against_cold(&tag, &sw, &mut Worst::default(), &mut failures);
            }
            stale = Some(ws);
            // The packings' path: `contact_update` keeps the anchors of the powers and roots in
            // the warm start. From this pair's (solved cold, then moved) and from a stale pair's,
            // the same answer, and the slot left holding it.
            let mut slot = None;
            contact_update(&pair.si, &pair.pi, &pair.sj, &pair.pj, &set, &mut slot).unwrap();
            let fresh = slot;
            for (what, mut s) in [("anchored", fresh), ("stale anchored", stale_slot)] {
                if s.is_none() {
                    continue;
                }
                let c = contact_update(&moved.si, &moved.pi, &moved.sj, &moved.pj, &set, &mut s)
                    .unwrap_or_else(|e| panic!("p={p} case {case}: {what}: {e}"));
                let tag = format!("p={p} case {case} {what}");
                against_cold(&tag, &c, &mut Worst::default(), &mut failures);
                let left = s.expect("a solved pair keeps its warm start");
                assert_eq!(left.eta, c.eta, "{what}");
                assert_eq!(left.normal, c.normal, "{what}");
            }
            stale_slot = fresh;
        }
        report.push(format!(
            "p={p}: mean iterations cold {:.1}, warm {:.1}; worst [{}]",
            cold_its as f64 / n as f64,
            warm_its as f64 / n as f64,
            w.show()
        ));
    }
    eprintln!("warm start:\n  {}", report.join("\n  "));
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

// ---------------------------------------------------------------------------------------------
// Errors and edge cases
// ---------------------------------------------------------------------------------------------

#[test]
fn mixed_p_is_rejected() {
    let set = SolverSettings::default();
    let a = Shape::new(1.0, [1.0, 1.0, 1.0]).unwrap();
    let b = Shape::new(1.5, [1.0, 0.5, 2.0]).unwrap();
    let (pa, pb) = (
        Pose::at(Vector3::zeros()),
        Pose::at(Vector3::new(3.0, 0.0, 0.0)),
    );
    let e = solve(&a, &pa, &b, &pb, &set, None).unwrap_err();
    assert_eq!(e, ContactError::MixedP { p_i: 1.0, p_j: 1.5 });
    assert!(!e.to_string().is_empty());
    let e = solve(&b, &pb, &a, &pa, &set, None).unwrap_err();
    assert_eq!(e, ContactError::MixedP { p_i: 1.5, p_j: 1.0 });
    // nearly equal p is still mixed; and the general solvers reject it too
    let c = Shape::new(1.0 + 1e-12, [1.0; 3]).unwrap();
    let general = SolverSettings {
        special_cases: false,
        ..Default::default()
    };
    assert!(matches!(
        solve(&a, &pa, &c, &pb, &general, None),
        Err(ContactError::MixedP { .. })
    ));
}

#[test]
fn coincident_and_non_finite_centres_are_errors() {
    let set = SolverSettings::default();
    let general = SolverSettings {
        special_cases: false,
        ..Default::default()
    };
    let mut rng = ChaCha8Rng::seed_from_u64(0xC0);
    for &p in &PS {
        let si = random_shape(&mut rng, p, 8.0);
        let sj = random_shape(&mut rng, p, 8.0);
        let c = Vector3::new(1.5, -2.0, 0.25);
        let (pi, pj) = (
            Pose::new(c, random_rotation(&mut rng)),
            Pose::new(c, random_rotation(&mut rng)),
        );
        for s in [&set, &general] {
            let e = solve(&si, &pi, &sj, &pj, s, None).unwrap_err();
            assert_eq!(e, ContactError::CoincidentCentres, "p={p}");
            assert!(!e.to_string().is_empty());
            let bad = Pose::new(Vector3::new(f64::NAN, 0.0, 0.0), pi.orientation);
            assert!(
                matches!(
                    solve(&si, &bad, &sj, &pj, s, None),
                    Err(ContactError::NonFinite)
                ),
                "p={p}"
            );
            let bad = Pose::new(Vector3::new(0.0, f64::INFINITY, 0.0), pi.orientation);
            assert!(
                matches!(
                    solve(&si, &pj, &sj, &bad, s, None),
                    Err(ContactError::NonFinite)
                ),
                "p={p}"
            );
        }
    }
    let s = Shape::sphere(1.0).unwrap();
    let e = solve(
        &s,
        &Pose::at(Vector3::zeros()),
        &s,
        &Pose::at(Vector3::zeros()),
        &set,
        None,
    )
    .unwrap_err();
    assert_eq!(e, ContactError::CoincidentCentres);
}

/// Solves the pair with its separation r_ij scaled by each factor in `scales` (j at the origin, so
/// that the scaled separation is exact to one rounding) and checks η(s r) = s η(r) within the two
/// certificates. Returns the failures and how many solves needed the certificate's rounding floor
/// (gap above gap_tol).
fn check_scaled(
    rng: &mut ChaCha8Rng,
    scales: &[f64],
    failures: &mut Vec<String>,
) -> (usize, usize) {
    let set = SolverSettings::default();
    let (mut n, mut relaxed) = (0, 0);
    for &p in &PS {
        for _ in 0..10 {
            let base = random_pair(rng, p, ASPECT_MAX, 1.0);
            let r = base.pi.center - base.pj.center;
            let pair = Pair {
                pi: Pose::new(r, base.pi.orientation),
                pj: Pose::new(Vector3::zeros(), base.pj.orientation),
                ..base
            };
            let c1 = pair.solve(&set);
            for &s in scales {
                let sp = Pair {
                    pi: Pose::new(r * s, pair.pi.orientation),
                    ..pair
                };
                n += 1;
                match solve(&sp.si, &sp.pi, &sp.sj, &sp.pj, &set, None) {
                    Ok(c) => {
                        relaxed += usize::from(c.diagnostics.gap > set.gap_tol);
                        let slack = certified(&c, &sp) + certified(&c1, &pair);
                        let e = (c.eta - s * c1.eta).abs() / (s * c1.eta);
                        if !within(e, slack) {
                            failures.push(format!("p={p} s={s:e}: η {} vs {} (rel {e:e})", c.eta, s * c1.eta));
                        }
                    }
                    Err(e) => failures.push(format!(
                        "p={p} s={s:e}: expected η = {:.6e}, got error: {e}\n    shape_i {:?}, shape_j {:?}\n    pose_i centre {:?} quat_wxyz {:?}\n    pose_j centre {:?} quat_wxyz {:?}",
                        s * c1.eta,
                        sp.si.spec(),
                        sp.sj.spec(),
                        sp.pi.center.as_slice(),
                        sp.pi.wxyz(),
                        sp.pj.center.as_slice(),
                        sp.pj.wxyz(),
                    )),
                }
            }
        }
    }
    (n, relaxed)
}

/// Extreme but valid separations (η from 1e-6 to 1e2) at the supported extremes of shape
/// (p ∈ [P_MIN, P_MAX], aspect ratios to ASPECT_MAX): every solve returns a certified finite
/// contact (checked in `solve`; the gap against the certificate's rounding floor where that
/// exceeds gap_tol), with η linear in the separation within the two certificates. Never NaN.
#[test]
fn extreme_separations_are_finite_and_certified() {
    let mut rng = ChaCha8Rng::seed_from_u64(0xE7);
    let mut failures = Vec::new();
    let (n, relaxed) = check_scaled(&mut rng, &[1e-6, 1e-3, 1e2], &mut failures);
    eprintln!("extreme separations: {n} solves, {relaxed} with gap above gap_tol (rounding floor)");
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// Far-apart pairs (η = 1e3, 1e4; aspect ratios to ASPECT_MAX) must still be solved: `contact`
/// promises η for any posed pair of common p, and a typed error only when it cannot.
#[test]
fn far_apart_pairs_converge() {
    let mut rng = ChaCha8Rng::seed_from_u64(0xE7);
    let mut failures = Vec::new();
    let (n, relaxed) = check_scaled(&mut rng, &[1e3, 1e4], &mut failures);
    eprintln!("far-apart pairs: {n} solves, {relaxed} with gap above gap_tol (rounding floor)");
    assert!(
        failures.is_empty(),
        "{} failures of {n}:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
