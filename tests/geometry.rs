//! One superellipsoid: shape descriptors (V, S, 𝒜, β, d_f), bounding radius, curvature and
//! validation, against independent values (tests/fixtures) and closed forms.

mod support;
use support::{random_unit, within};

use nalgebra::{UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;
use std::f64::consts::PI;
use superjam::geometry::{
    gaussian_curvature_at_normal, gaussian_curvature_at_point, Pose, PoseError, Shape, ShapeError,
    ShapeSpec, ASPECT_MAX, P_MAX, P_MIN,
};

/// The p values the solvers are exercised on (the paper's, plus both ends of the range).
const PS: [f64; 9] = [0.6, 0.75, 0.85, 1.0, 1.25, 1.5, 2.0, 3.0, 4.0];

fn rel_err(got: f64, want: f64) -> f64 {
    (got - want).abs() / want.abs()
}

// ---------------------------------------------------------------------------------------------
// V, S, 𝒜, β
// ---------------------------------------------------------------------------------------------

#[derive(Deserialize)]
struct ShapeRow {
    p: f64,
    a: f64,
    b: f64,
    c: f64,
    #[serde(rename = "V")]
    v: f64,
    #[serde(rename = "S")]
    s: f64,
    #[serde(rename = "A")]
    asph: f64,
    beta: f64,
}

/// tests/fixtures/shapes.csv (independent implementation, V and S to ~1e-12 relative): V and S
/// to 1e-10 relative, 𝒜 and β to 1e-10 absolute (consistent with S: δ𝒜 = (1 − 𝒜) δS/S, and
/// δ𝒜 = (2/3)(1 − 𝒜) δV/V). The area quadrature claims 1e-13, so all of this is margin for
/// the reference.
#[test]
fn shapes_fixture() {
    let mut rd = csv::Reader::from_path("tests/fixtures/shapes.csv").unwrap();
    let mut n = 0;
    let mut bad = Vec::new();
    for row in rd.deserialize() {
        let r: ShapeRow = row.unwrap();
        let s = Shape::new(r.p, [r.a, r.b, r.c]).unwrap();
        let (v, sa, asph, beta) = (s.volume(), s.surface_area(), s.asphericity(), s.beta());
        let errs = [
            ("V", rel_err(v, r.v), 1e-10),
            ("S", rel_err(sa, r.s), 1e-10),
            ("A", (asph - r.asph).abs(), 1e-10),
            ("beta", (beta - r.beta).abs(), 1e-10),
        ];
        for (what, e, tol) in errs {
            if !within(e, tol) {
                bad.push(format!(
                    "p={} axes=({}, {}, {}): {what} err {e:e} > {tol:e}",
                    r.p, r.a, r.b, r.c
                ));
            }
        }
        n += 1;
    }
    assert_eq!(n, 12, "shapes.csv should hold 12 shapes");
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// The Fig. 2 values pinned in physics.md, given to 6 digits (so to ±5e-7; tolerance 1e-6).
#[test]
fn paper_fig2_asphericity() {
    for (p, w1, w2, want) in [
        (1.0, 0.3, 1.0, 0.238366),
        (1.0, 1.0, 3.0, 0.153902),
        (2.0, 1.0, 1.0, 0.044069),
    ] {
        let s = Shape::from_paper(p, w1, w2).unwrap();
        let got = s.asphericity();
        assert!(
            (got - want).abs() < 1e-6,
            "(p, w1, w2) = ({p}, {w1}, {w2}): 𝒜 = {got}, want {want}"
        );
        assert_eq!(s.sorted_axes(), [w1, 1.0, w2]);
        assert_eq!(s.axes(), Vector3::new(w1, 1.0, w2));
    }
    // the sphere has 𝒜 = 0 and β = 1 exactly
    let s = Shape::sphere(1.7).unwrap();
    assert_eq!(s.asphericity(), 0.0);
    assert_eq!(s.beta(), 1.0);
}

/// Spheroid with two equal semi-axes `eq` and the third `c`: the closed-form surface area.
/// Prolate (c > eq): S = 2π a² (1 + (c/(a e)) asin e), e² = 1 − a²/c².
/// Oblate (c < eq): S = 2π a² (1 + ((1 − e²)/e) atanh e), e² = 1 − c²/a², with 1 − e² = c²/a²
/// taken exactly.
fn spheroid_area(eq: f64, c: f64) -> f64 {
    let a = eq;
    if c > a {
        let e = (1.0 - (a / c).powi(2)).sqrt();
        2.0 * PI * a * a * (1.0 + c / (a * e) * e.asin())
    } else if c < a {
        let e = (1.0 - (c / a).powi(2)).sqrt();
        2.0 * PI * a * a * (1.0 + (c / a).powi(2) / e * e.atanh())
    } else {
        4.0 * PI * a * a
    }
}

/// p = 1 spheroids, prolate and oblate, over the whole supported aspect range up to ASPECT_MAX
/// (a geometric grid that includes ASPECT_MAX itself and near-spheres), with the distinct axis
/// along each of body x, y, z and a random overall size: S to 1e-10 relative.
#[test]
fn spheroid_surface_area_closed_forms() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x5EED_0001);
    let mut ws = vec![1.0001, 1.001];
    let m = 24;
    for k in 0..=m {
        ws.push(1.01 * (ASPECT_MAX / 1.01).powf(k as f64 / m as f64));
    }
    *ws.last_mut().unwrap() = ASPECT_MAX;
    let mut bad = Vec::new();
    let mut worst = 0.0f64;
    for &w in &ws {
        for oblate in [false, true] {
            let size = rng.random_range(0.3..3.0);
            let (eq, c) = if oblate {
                (size, size / w)
            } else {
                (size, size * w)
            };
            let axis = rng.random_range(0..3usize);
            let mut axes = [eq; 3];
            axes[axis] = c;
            let s = Shape::new(1.0, axes).unwrap();
            let want = spheroid_area(eq, c);
            let e = rel_err(s.surface_area(), want);
            worst = worst.max(e);
            if !within(e, 1e-10) {
                bad.push(format!(
                    "axes {axes:?} (w = {w}, oblate {oblate}): rel err {e:e}"
                ));
            }
            assert_eq!(s.dof(), 5, "p = 1 spheroid {axes:?}");
        }
    }
    eprintln!(
        "spheroid areas: {} shapes, worst rel err {worst:e}",
        2 * ws.len()
    );
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// Every supported magnitude gets the right 𝒜 (issue 23: axes of 1e77 gave 𝒜 = −0.42), and
/// axes beyond it are refused by name: 𝒜 depends on ratios only, so it must equal the unit
/// shape's to rounding at 1e±70, and V and S keep their homogeneity there.
#[test]
fn extreme_magnitudes_answer_or_are_refused() {
    for &p in &PS {
        let s = Shape::new(p, [0.7, 1.0, 2.3]).unwrap();
        for scale in [1e-70, 1e-20, 1e20, 1e70] {
            let t = Shape::new(p, [0.7 * scale, scale, 2.3 * scale]).unwrap();
            assert!(
                (t.asphericity() - s.asphericity()).abs() < 1e-12,
                "p={p} {scale:e}"
            );
            assert!(rel_err(t.volume(), scale.powi(3) * s.volume()) < 1e-12);
            assert!(rel_err(t.surface_area(), scale.powi(2) * s.surface_area()) < 1e-11);
        }
        for axes in [
            [1e77, 1e77, 1e77],
            [1e-77, 1e-77, 1e-77],
            [1e300, 1e300, 1e300],
        ] {
            let e = Shape::new(p, axes).unwrap_err();
            assert!(e.to_string().contains("supported magnitudes"), "{e}");
        }
    }
}

/// Homogeneity V(s·axes) = s³ V, S(s·axes) = s² S (𝒜 scale-free) and invariance under axis
/// permutations, for every p; and the sphere's V and S.
#[test]
fn volume_and_area_scale_homogeneously() {
    for &p in &PS {
        let s = Shape::new(p, [0.7, 1.0, 2.3]).unwrap();
        let t = Shape::new(p, [0.7 * 3.0, 3.0, 2.3 * 3.0]).unwrap();
        assert!(rel_err(t.volume(), 27.0 * s.volume()) < 1e-13, "p={p}");
        assert!(
            rel_err(t.surface_area(), 9.0 * s.surface_area()) < 1e-12,
            "p={p}"
        );
        assert!((t.asphericity() - s.asphericity()).abs() < 1e-12, "p={p}");
        // axis permutations are the same body
        let u = Shape::new(p, [2.3, 0.7, 1.0]).unwrap();
        assert!(rel_err(u.surface_area(), s.surface_area()) < 1e-12, "p={p}");
    }
    let s = Shape::sphere(1.3).unwrap();
    assert!(rel_err(s.volume(), 4.0 / 3.0 * PI * 1.3f64.powi(3)) < 1e-14);
    assert!(rel_err(s.surface_area(), 4.0 * PI * 1.3 * 1.3) < 1e-12);
}

// ---------------------------------------------------------------------------------------------
// Curvature
// ---------------------------------------------------------------------------------------------

#[derive(Deserialize)]
struct CurvaturePoint {
    p: f64,
    semi_axes: [f64; 3],
    point_body: [f64; 3],
    outward_normal_body: [f64; 3],
    kg: Option<f64>,
}

#[derive(Deserialize)]
struct Body {
    semi_axes: [f64; 3],
    center: [f64; 3],
    quat_wxyz: [f64; 4],
}

#[derive(Deserialize)]
struct PairRecord {
    p: f64,
    #[serde(rename = "A")]
    a: Body,
    #[serde(rename = "B")]
    b: Body,
    normal: [f64; 3],
    #[serde(rename = "kg_A")]
    kg_a: Option<f64>,
    #[serde(rename = "kg_B")]
    kg_b: Option<f64>,
}

#[derive(Deserialize)]
struct Fixture {
    pairs: Vec<PairRecord>,
    curvature_points: Vec<CurvaturePoint>,
}

fn fixture() -> Fixture {
    let text = std::fs::read_to_string("tests/fixtures/contact_vectors.json").unwrap();
    serde_json::from_str(&text).unwrap()
}

/// Relative tolerance for K against the reference. The reference's own two forms (implicit and
/// support) agree to 2.9e-11 (`worst_check_errors.kg_support`), so its error may be that large;
/// ours is a few products and one ratio of well-conditioned quantities (~1e-14 from rounding;
/// the worst seen is ~1e-13). 1e-10 leaves a factor 3 over the reference's self-agreement and
/// still catches any wrong term (those are O(1) errors).
const KG_TOL: f64 = 1e-10;

/// `curvature_points` of the reference: K at the normal (support form for p < 1, implicit form at
/// the support point for p ≥ 1) and, for p ≥ 1, at the given point.
#[test]
fn curvature_points_fixture() {
    let fx = fixture();
    let total = fx.curvature_points.len();
    let (mut checked, mut skipped) = (0, 0);
    let mut bad = Vec::new();
    let mut worst = 0.0f64;
    for (k, r) in fx.curvature_points.iter().enumerate() {
        let (Some(kg), Ok(s)) = (r.kg, Shape::new(r.p, r.semi_axes)) else {
            skipped += 1;
            continue;
        };
        let n = Vector3::from(r.outward_normal_body);
        let x = Vector3::from(r.point_body);
        let mut check = |what: &str, got: Option<f64>| match got {
            Some(v) => {
                let e = rel_err(v, kg);
                worst = worst.max(e);
                if !within(e, KG_TOL) {
                    bad.push(format!(
                        "#{k} p={} axes={:?} {what}: {v} vs {kg} (rel {e:e})",
                        r.p, r.semi_axes
                    ));
                }
            }
            None => bad.push(format!("#{k} p={} {what}: None, want {kg}", r.p)),
        };
        check("at_normal", gaussian_curvature_at_normal(&s, &n));
        if r.p >= 1.0 {
            check("at_point", gaussian_curvature_at_point(&s, &x));
        }
        checked += 1;
    }
    eprintln!("curvature points: {checked} checked, {skipped} skipped of {total}; worst rel err {worst:e}");
    assert!(bad.is_empty(), "{}", bad.join("\n"));
    assert!(
        checked * 5 >= total * 4,
        "only {checked} of {total} curvature points checked"
    );
}

/// The per-contact curvatures kg_A, kg_B of the reference pairs, at the contact normal (−n for A,
/// n for B, taken to each body frame), to KG_TOL plus the change of K that the rounding of the
/// normal can cause (large near flat faces of p > 1 shapes and near ridges of p < 1 shapes).
#[test]
fn pair_curvatures_fixture() {
    let fx = fixture();
    let (mut checked, mut total) = (0, 0);
    let mut bad = Vec::new();
    let mut worst = 0.0f64;
    for (k, r) in fx.pairs.iter().enumerate() {
        let n = Vector3::from(r.normal);
        for (body, kg, sign) in [(&r.a, r.kg_a, -1.0), (&r.b, r.kg_b, 1.0)] {
            total += 1;
            let (Some(kg), Ok(s)) = (kg, Shape::new(r.p, body.semi_axes)) else {
                continue;
            };
            let pose = Pose::from_wxyz(body.center, body.quat_wxyz).unwrap();
            let nb = pose.to_body(&(n * sign));
            // Sensitivity of K to the normal's rounding. The lab normal is given to ~1e-16 and
            // our rotation to the body frame adds a few 1e-16 per component; near a flat face of a
            // p > 1 shape a body component can be ~1e-10, and K depends on it through the power
            // |n_k|^{1/(2p−1)}, so such a rounding changes K far more than KG_TOL. Measure it
            // directly: the largest change of K when one body component moves by 1e-15.
            // relative to |K|, floored at 1e-12 of the shape's curvature scale (abc)^{-2/3} (K = 0
            // exactly at the centre of a p > 1 face)
            let ax = s.axes();
            let kref = kg.abs().max(1e-12 / (ax.x * ax.y * ax.z).powf(2.0 / 3.0));
            let k0 = gaussian_curvature_at_normal(&s, &nb);
            let sens = (0..6)
                .map(|i| {
                    let mut e = Vector3::zeros();
                    e[i % 3] = if i < 3 { 1e-15 } else { -1e-15 };
                    match (gaussian_curvature_at_normal(&s, &(nb + e)), k0) {
                        (Some(a), Some(b)) => (a - b).abs() / kref,
                        _ => f64::INFINITY,
                    }
                })
                .fold(0.0f64, f64::max);
            let tol = KG_TOL + sens;
            if !tol.is_finite() {
                continue;
            }
            checked += 1;
            match k0 {
                Some(v) => {
                    let e = (v - kg).abs() / kref;
                    worst = worst.max(e);
                    if !within(e, tol) {
                        bad.push(format!(
                            "pair #{k} p={} axes={:?}: {v} vs {kg} (rel {e:e}, tol {tol:e})",
                            r.p, body.semi_axes
                        ));
                    }
                }
                None => bad.push(format!("pair #{k} p={}: None, want {kg}", r.p)),
            }
        }
    }
    eprintln!("pair curvatures: {checked} checked of {total}; worst rel err {worst:e}");
    assert!(bad.is_empty(), "{}", bad.join("\n"));
    assert!(checked >= 100, "only {checked} pair curvatures checked");
}

// ---------------------------------------------------------------------------------------------
// dof, bounding radius
// ---------------------------------------------------------------------------------------------

#[test]
fn degrees_of_freedom() {
    let cases: [(f64, [f64; 3], usize); 12] = [
        (1.0, [1.0, 1.0, 1.0], 3),
        (1.0, [2.5, 2.5, 2.5], 3),
        (1.0, [1.0, 1.0, 3.0], 5),
        (1.0, [3.0, 1.0, 1.0], 5),
        (1.0, [1.0, 0.3, 1.0], 5),
        (1.0, [0.3, 1.0, 1.0], 5),
        (1.0, [0.8, 1.0, 1.25], 6),
        // p ≠ 1 with equal axes is not axisymmetric (superellipse cross-sections), nor is a superball
        (2.0, [1.0, 1.0, 1.0], 6),
        (0.75, [1.0, 1.0, 1.0], 6),
        (1.5, [1.0, 1.0, 3.0], 6),
        (0.85, [0.4, 1.0, 1.0], 6),
        (1.25, [0.5, 1.0, 1.5], 6),
    ];
    for (p, axes, want) in cases {
        assert_eq!(
            Shape::new(p, axes).unwrap().dof(),
            want,
            "p={p} axes={axes:?}"
        );
    }
    assert_eq!(Shape::from_paper(1.0, 0.3, 1.0).unwrap().dof(), 5);
    assert_eq!(Shape::from_paper(1.0, 1.0, 3.0).unwrap().dof(), 5);
    assert_eq!(Shape::from_paper(2.0, 1.0, 1.0).unwrap().dof(), 6);
}

/// R bounds every surface point (support points of 20 000 random normals, plus the axis
/// directions) to rounding, and is attained: the farthest sampled point is within 1e-3 of R
/// (the deficit is quadratic in the angular distance of the nearest sampled normal to the
/// normal of the farthest point, ~1e-2 rad for 20 000 samples).
#[test]
fn bounding_radius_bounds_and_is_attained() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x5EED_0002);
    let mut shapes = Vec::new();
    for &p in &PS {
        shapes.push(Shape::new(p, [1.0, 1.0, 1.0]).unwrap());
        shapes.push(Shape::new(p, [0.5, 1.0, 4.0]).unwrap());
        shapes.push(Shape::new(p, [1.0, ASPECT_MAX, 1.0]).unwrap());
        for _ in 0..3 {
            let ax = [0; 3].map(|_| rng.random_range(0.0..ASPECT_MAX.ln()).exp() * 0.3);
            shapes.push(Shape::new(p, ax).unwrap());
        }
    }
    for s in &shapes {
        let r = s.bounding_radius();
        let mut dirs: Vec<Vector3<f64>> = (0..20_000).map(|_| random_unit(&mut rng)).collect();
        for k in 0..3 {
            let mut e = Vector3::zeros();
            e[k] = 1.0;
            dirs.push(e);
            dirs.push(-e);
        }
        let mut max = 0.0f64;
        for n in &dirs {
            let x = s.support_point(n);
            assert!(
                (s.f(&x) - 1.0).abs() < 1e-12,
                "support point off the surface"
            );
            let d = x.norm();
            assert!(
                d <= r * (1.0 + 1e-12),
                "p={} axes={:?}: |x| = {d} > R = {r}",
                s.p(),
                s.axes()
            );
            max = max.max(d);
        }
        assert!(
            max >= r * (1.0 - 1e-3),
            "p={} axes={:?}: max |x| = {max}, R = {r}",
            s.p(),
            s.axes()
        );
        // R ≥ the longest semi-axis, with equality for p ≤ 1
        let amax = s.axes().max();
        assert!(r >= amax * (1.0 - 1e-15));
        if s.p() <= 1.0 {
            assert_eq!(r, amax);
        }
    }
    // the superball's corner: R = 3^{1/2 − 1/(2p)}
    for &p in &[1.5, 2.0, 4.0] {
        let s = Shape::new(p, [1.0; 3]).unwrap();
        assert!(rel_err(s.bounding_radius(), 3f64.powf(0.5 - 0.5 / p)) < 1e-14);
    }
}

// ---------------------------------------------------------------------------------------------
// Validation
// ---------------------------------------------------------------------------------------------

fn assert_message<E: std::fmt::Display>(e: &E) {
    let msg = e.to_string();
    assert!(!msg.trim().is_empty(), "empty error message");
}

#[test]
fn shape_validation_errors_are_typed_with_messages() {
    let ok = [1.0, 1.0, 1.0];
    // p outside [P_MIN, P_MAX], and not a number
    for p in [
        P_MIN - 1e-9,
        P_MIN * 0.5,
        0.5,
        0.0,
        -1.0,
        P_MAX + 1e-9,
        2.0 * P_MAX,
    ] {
        let e = Shape::new(p, ok).unwrap_err();
        assert!(
            matches!(e, ShapeError::POutOfRange { .. }),
            "p = {p}: {e:?}"
        );
        assert_message(&e);
    }
    for p in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let e = Shape::new(p, ok).unwrap_err();
        assert!(
            matches!(
                e,
                ShapeError::NonFiniteP(_) | ShapeError::POutOfRange { .. }
            ),
            "p = {p}: {e:?}"
        );
        assert_message(&e);
    }
    assert!(matches!(
        Shape::new(f64::NAN, ok),
        Err(ShapeError::NonFiniteP(_))
    ));
    // both ends are supported
    assert!(Shape::new(P_MIN, ok).is_ok());
    assert!(Shape::new(P_MAX, ok).is_ok());
    // non-positive or non-finite axes
    for axes in [
        [0.0, 1.0, 1.0],
        [1.0, -1.0, 1.0],
        [1.0, 1.0, f64::NAN],
        [f64::INFINITY, 1.0, 1.0],
        [1.0, -0.0, 1.0],
        [-2.0, -2.0, -2.0],
    ] {
        let e = Shape::new(1.0, axes).unwrap_err();
        assert!(matches!(e, ShapeError::BadAxes(_)), "axes {axes:?}: {e:?}");
        assert_message(&e);
    }
    // aspect ratio (longest/shortest) above ASPECT_MAX, whichever axes carry it
    for axes in [
        [1.0, 1.0, ASPECT_MAX * 1.001],
        [ASPECT_MAX * 1.001, 1.0, 1.0],
        [0.5, 0.5 * ASPECT_MAX * 1.01, 1.0],
        [1.0 / ASPECT_MAX / 1.001, 1.0, 1.0],
        [1.0, 100.0 * ASPECT_MAX, 1.0],
    ] {
        for &p in &[P_MIN, 1.0, P_MAX] {
            let e = Shape::new(p, axes).unwrap_err();
            assert!(
                matches!(e, ShapeError::AspectOutOfRange { .. }),
                "axes {axes:?}: {e:?}"
            );
            assert_message(&e);
        }
    }
    assert!(Shape::new(1.0, [1.0, 1.0, ASPECT_MAX]).is_ok());
    assert!(Shape::new(2.0, [2.0, 2.0 * ASPECT_MAX, 3.0]).is_ok());
    // paper parameters need 0 < w1 ≤ 1 ≤ w2
    for (w1, w2) in [
        (1.2, 2.0),
        (0.0, 2.0),
        (-0.5, 2.0),
        (0.5, 0.9),
        (f64::NAN, 2.0),
        (0.5, f64::NAN),
        (0.5, f64::INFINITY),
    ] {
        let e = Shape::from_paper(1.0, w1, w2).unwrap_err();
        assert!(
            matches!(e, ShapeError::BadPaperParameters { .. }),
            "w1={w1} w2={w2}: {e:?}"
        );
        assert_message(&e);
    }
    // valid paper parameters still go through the shape checks
    assert!(matches!(
        Shape::from_paper(0.4, 0.5, 2.0),
        Err(ShapeError::POutOfRange { .. })
    ));
    assert!(matches!(
        Shape::from_paper(1.0, 0.1, 2.0 * ASPECT_MAX),
        Err(ShapeError::AspectOutOfRange { .. })
    ));
    assert!(Shape::from_paper(1.0, 1.0, 1.0).is_ok());
    // the serialised form validates the same way
    assert!(matches!(
        Shape::try_from(ShapeSpec {
            p: P_MAX + 1.0,
            axes: [1.0; 3]
        }),
        Err(ShapeError::POutOfRange { .. })
    ));
    let s = Shape::new(1.5, [0.5, 1.0, 2.0]).unwrap();
    assert_eq!(Shape::try_from(s.spec()).unwrap(), s);
}

#[test]
fn pose_validation_errors_are_typed_with_messages() {
    for c in [[f64::NAN, 0.0, 0.0], [0.0, f64::INFINITY, 0.0]] {
        let e = Pose::from_wxyz(c, [1.0, 0.0, 0.0, 0.0]).unwrap_err();
        assert!(matches!(e, PoseError::NonFiniteCenter(_)), "{e:?}");
        assert_message(&e);
    }
    for q in [
        [0.0; 4],
        [f64::NAN, 0.0, 0.0, 0.0],
        [1.0, f64::INFINITY, 0.0, 0.0],
    ] {
        let e = Pose::from_wxyz([0.0; 3], q).unwrap_err();
        assert!(matches!(e, PoseError::BadQuaternion(_)), "{e:?}");
        assert_message(&e);
    }
    // a non-unit quaternion is normalised; components round-trip in w, x, y, z order
    let p = Pose::from_wxyz([1.0, 2.0, 3.0], [2.0, 0.0, 0.0, 2.0]).unwrap();
    let h = 0.5f64.sqrt();
    let w = p.wxyz();
    for (a, b) in w.iter().zip([h, 0.0, 0.0, h]) {
        assert!((a - b).abs() < 1e-15);
    }
    // a quarter turn about z maps body x to lab y
    assert!((p.to_lab(&Vector3::x()) - Vector3::y()).norm() < 1e-15);
    // rotated() composes a lab rotation on the left: exp(θ/2) ⊗ q
    let theta = Vector3::new(0.3, -0.2, 0.5);
    let r = p.rotated(&theta);
    let want = UnitQuaternion::from_scaled_axis(theta) * p.orientation;
    assert!(r.orientation.angle_to(&want) < 1e-15);
    assert_eq!(r.center, p.center);
}
