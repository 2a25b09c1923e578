//! The shape catalogue: every family the paper names (section 2.1, Fig. 4's legend), as the
//! paper's (p, w1 = a/b, w2 = c/b) with a ≤ b ≤ c.
//!
//! At paper scale the catalogue holds more than 200 shapes spanning 𝒜 from 0 to about 0.35
//! between the oblate and prolate bounds of Fig. 12; `quick` and `smoke` take subsets that
//! still show every family.

use super::scale::Scale;
use crate::geometry::{Shape, ShapeError};
use serde::{Deserialize, Serialize};
use std::sync::OnceLock;

/// Largest asphericity in the catalogue (the paper studies 𝒜 up to about 0.35).
pub const A_MAX: f64 = 0.36;

/// The paper's shape families, with the symbols of its Fig. 4.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Family {
    Sphere,
    Oblate,
    Prolate,
    SelfDual,
    GeneralEllipsoid,
    Superball,
    NearSphere,
    P075,
    P085,
    P15,
    P20,
}

impl Family {
    pub const ALL: [Family; 11] = [
        Family::Sphere,
        Family::Oblate,
        Family::Prolate,
        Family::SelfDual,
        Family::GeneralEllipsoid,
        Family::Superball,
        Family::NearSphere,
        Family::P075,
        Family::P085,
        Family::P15,
        Family::P20,
    ];

    /// Legend label.
    pub fn label(self) -> &'static str {
        match self {
            Family::Sphere => "spheres",
            Family::Oblate => "oblate ellipsoids",
            Family::Prolate => "prolate ellipsoids",
            Family::SelfDual => "self-dual ellipsoids",
            Family::GeneralEllipsoid => "general ellipsoids",
            Family::Superball => "superballs",
            Family::NearSphere => "p ~ 1, w ~ 1",
            Family::P075 => "p = 0.75",
            Family::P085 => "p = 0.85",
            Family::P15 => "p = 1.5",
            Family::P20 => "p = 2",
        }
    }

    /// Name used in tables.
    pub fn key(self) -> &'static str {
        match self {
            Family::Sphere => "sphere",
            Family::Oblate => "oblate",
            Family::Prolate => "prolate",
            Family::SelfDual => "self_dual",
            Family::GeneralEllipsoid => "general_ellipsoid",
            Family::Superball => "superball",
            Family::NearSphere => "near_sphere",
            Family::P075 => "p075",
            Family::P085 => "p085",
            Family::P15 => "p15",
            Family::P20 => "p20",
        }
    }

    pub fn from_key(s: &str) -> Option<Family> {
        Family::ALL.into_iter().find(|f| f.key() == s)
    }

    /// Spheroids (one symmetry axis, d_f = 5) and spheres: panel (a) of Fig. 6.
    pub fn is_spheroidal(self) -> bool {
        matches!(self, Family::Sphere | Family::Oblate | Family::Prolate)
    }

    /// The family of the superellipsoid (p, w1, w2).
    pub fn classify(p: f64, w1: f64, w2: f64) -> Family {
        let one = |x: f64| (x - 1.0).abs() < 1e-12;
        let near = |x: f64| (x - 1.0).abs() <= 0.05 + 1e-12;
        if one(p) {
            return match (one(w1), one(w2)) {
                (true, true) => Family::Sphere,
                (true, false) => Family::Prolate,
                (false, true) => Family::Oblate,
                // β = w1 w2 = 1, to the 3 digits the catalogue gives w2 = 1/w1 with
                _ if (w1 * w2 - 1.0).abs() < 2e-3 => Family::SelfDual,
                _ => Family::GeneralEllipsoid,
            };
        }
        if one(w1) && one(w2) {
            return Family::Superball;
        }
        if near(p) && near(w1) && near(w2) {
            return Family::NearSphere;
        }
        match p {
            p if (p - 0.75).abs() < 1e-12 => Family::P075,
            p if (p - 0.85).abs() < 1e-12 => Family::P085,
            p if (p - 1.5).abs() < 1e-12 => Family::P15,
            p if (p - 2.0).abs() < 1e-12 => Family::P20,
            _ => Family::NearSphere,
        }
    }
}

/// One catalogue entry.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    pub family: Family,
    pub p: f64,
    pub w1: f64,
    pub w2: f64,
}

impl Entry {
    pub fn new(p: f64, w1: f64, w2: f64) -> Entry {
        Entry {
            family: Family::classify(p, w1, w2),
            p,
            w1,
            w2,
        }
    }

    pub fn shape(&self) -> Result<Shape, ShapeError> {
        Shape::from_paper(self.p, self.w1, self.w2)
    }

    /// A spheroid's aspect ratio as in Fig. 3(a): w = c/a (> 1) for prolate, a/c (< 1) for
    /// oblate, 1 for the sphere; `None` for other shapes.
    pub fn spheroid_w(&self) -> Option<f64> {
        match self.family {
            Family::Sphere => Some(1.0),
            Family::Prolate => Some(self.w2),
            Family::Oblate => Some(self.w1),
            _ => None,
        }
    }

    /// Short name, e.g. `(1.5, 0.5, 1.5)`.
    pub fn name(&self) -> String {
        format!("({}, {}, {})", self.p, self.w1, self.w2)
    }

    /// "superballs (1.5, 1, 1)": the family's legend label and the name.
    pub fn label(&self) -> String {
        format!("{} {}", self.family.label(), self.name())
    }
}

fn entries(p: f64, pairs: &[(f64, f64)]) -> impl Iterator<Item = Entry> + '_ {
    pairs.iter().map(move |&(w1, w2)| Entry::new(p, w1, w2))
}

/// Keeps the valid shapes with 𝒜 ≤ [`A_MAX`], without duplicates, in a stable order.
fn finish(list: impl IntoIterator<Item = Entry>) -> Vec<Entry> {
    let mut out: Vec<Entry> = Vec::new();
    for e in list {
        let ok = e.shape().map(|s| s.asphericity() <= A_MAX).unwrap_or(false);
        if ok
            && !out
                .iter()
                .any(|o| o.p == e.p && o.w1 == e.w1 && o.w2 == e.w2)
        {
            out.push(e);
        }
    }
    out
}

/// The full catalogue (paper scale): more than 200 shapes.
pub fn paper() -> Vec<Entry> {
    let mut v = vec![Entry::new(1.0, 1.0, 1.0)];
    // spheroids: oblate (w, 1, 1) and prolate (1, 1, w), 20 each
    for k in 0..20 {
        let w = 0.98 - 0.04 * k as f64; // 0.98 … 0.22
        v.push(Entry::new(1.0, round3(w), 1.0));
    }
    for k in 0..20 {
        let w = 1.02f64 * (7.3f64 / 1.02).powf(k as f64 / 19.0); // 1.02 … 7.3, geometric
        v.push(Entry::new(1.0, 1.0, round3(w)));
    }
    // self-dual ellipsoids (w1, 1, 1/w1)
    for k in 0..15 {
        let w1 = 0.98 - 0.04 * k as f64;
        v.push(Entry::new(1.0, round3(w1), round3(1.0 / round3(w1))));
    }
    // general ellipsoids on a grid off β = 1
    let w1s = [0.4, 0.5, 0.6, 0.7, 0.8, 0.9];
    let w2s = [1.15, 1.3, 1.6, 2.0, 2.36, 3.0, 4.0];
    for &w1 in &w1s {
        for &w2 in &w2s {
            if (w1 * w2 - 1.0_f64).abs() > 0.05 {
                v.push(Entry::new(1.0, w1, w2));
            }
        }
    }
    // superballs, including p near 1
    for p in [
        0.6, 0.75, 0.8, 0.85, 0.9, 0.95, 0.98, 1.02, 1.05, 1.1, 1.15, 1.25, 1.5, 1.75, 2.0, 2.5,
        3.0, 3.5, 4.0,
    ] {
        v.push(Entry::new(p, 1.0, 1.0));
    }
    // nearly spherical: p ≈ 1 and w ≈ 1
    for p in [0.95, 0.98, 1.02, 1.05] {
        v.extend(entries(p, &[(0.95, 1.0), (1.0, 1.05), (0.95, 1.05)]));
    }
    // superellipsoids with p = 0.75, 0.85, 1.5, 2 on a (w1, w2) grid
    let grid: Vec<(f64, f64)> = [0.3, 0.4, 0.5, 0.7, 0.85, 1.0]
        .iter()
        .flat_map(|&w1| [1.0, 1.25, 1.5, 2.0, 3.0, 4.0].map(|w2| (w1, w2)))
        .filter(|&(w1, w2)| !(w1 == 1.0 && w2 == 1.0))
        .collect();
    for p in [0.75, 0.85, 1.5, 2.0] {
        v.extend(entries(p, &grid));
    }
    // Fig. 7(a)'s shapes at fixed asphericity across β
    v.extend(
        fig7_curves(FIG7_POINTS_PAPER)
            .into_iter()
            .flat_map(|c| c.entries),
    );
    finish(v)
}

/// Values of β per Fig. 7(a) curve at paper scale (quick scale: [`FIG7_POINTS_QUICK`]).
pub const FIG7_POINTS_PAPER: usize = 9;
pub const FIG7_POINTS_QUICK: usize = 5;

/// Asphericities of Fig. 7(a)'s ellipsoid curves.
pub const FIG7_ASPHERICITIES: [f64; 4] = [0.10, 0.15, 0.20, 0.25];

/// Asphericity of Fig. 7(a)'s se0.75 and se0.85 curves (the paper does not give it: the middle
/// of the ellipsoids' range, so that the three exponents compare at one 𝒜).
pub const FIG7_SE_ASPHERICITY: f64 = 0.15;

/// One curve of Fig. 7(a): shapes of exponent `p` at asphericity `asphericity` across β.
#[derive(Clone, Debug, PartialEq)]
pub struct FixedAsphericity {
    pub p: f64,
    pub asphericity: f64,
    pub entries: Vec<Entry>,
}

/// Fig. 7(a)'s curves with `points` values of β each: the ellipsoids at
/// [`FIG7_ASPHERICITIES`], then p = 0.75 and 0.85 at [`FIG7_SE_ASPHERICITY`]. Solved once per
/// process for each of the two scales' point counts (about a second of area quadratures).
pub fn fig7_curves(points: usize) -> Vec<FixedAsphericity> {
    static PAPER: OnceLock<Vec<FixedAsphericity>> = OnceLock::new();
    static QUICK: OnceLock<Vec<FixedAsphericity>> = OnceLock::new();
    match points {
        FIG7_POINTS_PAPER => PAPER.get_or_init(|| solve_fig7_curves(points)).clone(),
        FIG7_POINTS_QUICK => QUICK.get_or_init(|| solve_fig7_curves(points)).clone(),
        _ => solve_fig7_curves(points),
    }
}

/// (p, 𝒜) of each Fig. 7(a) curve, in drawing order.
pub fn fig7_targets() -> Vec<(f64, f64)> {
    let mut targets: Vec<(f64, f64)> = FIG7_ASPHERICITIES.iter().map(|&a| (1.0, a)).collect();
    targets.extend([0.75, 0.85].map(|p| (p, FIG7_SE_ASPHERICITY)));
    targets
}

fn solve_fig7_curves(points: usize) -> Vec<FixedAsphericity> {
    fig7_targets()
        .into_iter()
        .map(|(p, a)| FixedAsphericity {
            p,
            asphericity: a,
            entries: at_asphericity(p, a, points),
        })
        .collect()
}

/// `points` shapes of exponent p with 𝒜 = `target` (to 1e-9), at β spaced evenly in ln β over
/// the reachable range: from the flattened end (w1, 1, 1) to the elongated end (1, 1, w2), the
/// two shapes of one symmetry axis with that 𝒜; none if the superball of that p is already more
/// aspherical than `target`, or if `points` < 2. An interior β whose 𝒜 the aspect-ratio limit
/// cannot reach is left out (the tests check every curve of the figure has all its points).
pub fn at_asphericity(p: f64, target: f64, points: usize) -> Vec<Entry> {
    let a = |w1: f64, w2: f64| {
        Shape::from_paper(p, w1, w2).map_or(f64::NAN, |s| s.asphericity()) - target
    };
    if a(1.0, 1.0) >= 0.0 || points < 2 {
        return Vec::new();
    }
    let w_min = 1.0 / crate::geometry::ASPECT_MAX;
    let (Some(beta_lo), Some(beta_hi)) = (
        bisect(|b| -a(b, 1.0), w_min, 1.0),
        bisect(|b| a(1.0, b), 1.0, crate::geometry::ASPECT_MAX),
    ) else {
        return Vec::new();
    };
    (0..points)
        .filter_map(|k| {
            let t = k as f64 / (points - 1) as f64;
            let beta = beta_lo * (beta_hi / beta_lo).powf(t);
            let (w1, w2) = if k == 0 {
                (beta_lo, 1.0)
            } else if k + 1 == points {
                (1.0, beta_hi)
            } else {
                // at fixed β = w1 w2, 𝒜 grows with w2 from the spheroid at w2 = max(1, β)
                let lo = beta.max(1.0);
                let w2 = bisect(
                    |w2| a(beta / w2, w2),
                    lo,
                    (crate::geometry::ASPECT_MAX * beta).sqrt(),
                )?;
                (beta / w2, w2)
            };
            Some(Entry::new(p, w1, w2))
        })
        .collect()
}

/// The root of an increasing `f` in [lo, hi] by bisection, to rounding of the argument (so that
/// f, an asphericity difference here, is within about 1e-12 of zero); `None` if f does not
/// change sign there.
fn bisect(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> Option<f64> {
    if !(f(lo) <= 0.0 && f(hi) >= 0.0) {
        return None;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if f(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

/// A subset that shows every family in minutes: the shapes of Figs. 2 and 3, and two or more
/// per family.
pub fn quick() -> Vec<Entry> {
    let mut v = vec![Entry::new(1.0, 1.0, 1.0)];
    v.extend([0.8, 0.65, 0.5, 0.35].map(|w| Entry::new(1.0, w, 1.0)));
    v.extend([1.25, 1.5, 2.0, 3.0, 5.0].map(|w| Entry::new(1.0, 1.0, w)));
    v.extend(entries(1.0, &[(0.9, 1.111), (0.8, 1.25), (0.6, 1.667)]));
    v.extend(entries(1.0, &[(0.6, 2.36), (0.5, 1.3), (0.8, 2.0)]));
    // superballs to the cube-like end of Fig. 3(b), where Jiao et al.'s data lie
    v.extend([0.75, 0.85, 1.25, 1.5, 2.0, 3.0, 3.5, 4.0].map(|p| Entry::new(p, 1.0, 1.0)));
    v.extend([(1.05, 0.95, 1.05), (0.95, 1.0, 1.05)].map(|(p, a, c)| Entry::new(p, a, c)));
    v.extend(entries(0.75, &[(0.4, 1.0), (0.7, 1.5)]));
    v.extend(entries(0.85, &[(0.7, 2.0), (0.5, 1.0)]));
    v.extend(entries(1.5, &[(0.5, 1.5), (1.0, 2.0)]));
    v.extend(entries(2.0, &[(1.0, 1.5), (0.5, 1.0)]));
    finish(v)
}

/// A handful of shapes for tests: a sphere, both spheroids, a self-dual ellipsoid, superballs
/// above and below p = 1.
pub fn smoke() -> Vec<Entry> {
    finish([
        Entry::new(1.0, 1.0, 1.0),
        Entry::new(1.0, 0.65, 1.0),
        Entry::new(1.0, 1.0, 1.5),
        Entry::new(1.0, 0.8, 1.25),
        Entry::new(1.5, 1.0, 1.0),
        Entry::new(0.75, 1.0, 1.0),
    ])
}

/// The catalogue at a scale.
pub fn at(scale: Scale) -> Vec<Entry> {
    match scale {
        Scale::Smoke => smoke(),
        Scale::Quick => quick(),
        Scale::Paper => paper(),
    }
}

fn round3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fig. 7's curves: every shape at its 𝒜 to 1e-9, β rising from the flattened spheroidal
    /// end (w2 = 1) to the elongated one (w1 = 1) through β = 1; no curve for an 𝒜 the superball
    /// of that p already exceeds.
    #[test]
    fn fig7_curves_hold_their_asphericity_across_beta() {
        for c in fig7_curves(FIG7_POINTS_PAPER) {
            assert_eq!(c.entries.len(), FIG7_POINTS_PAPER, "p = {}", c.p);
        }
        let curves = fig7_curves(FIG7_POINTS_QUICK);
        assert_eq!(curves.len(), 6);
        for c in &curves {
            assert_eq!(c.entries.len(), FIG7_POINTS_QUICK, "p = {}", c.p);
            let shapes: Vec<Shape> = c.entries.iter().map(|e| e.shape().unwrap()).collect();
            for s in &shapes {
                assert!((s.asphericity() - c.asphericity).abs() < 1e-9);
            }
            assert!(shapes.windows(2).all(|w| w[0].beta() < w[1].beta()));
            assert!(shapes[0].beta() < 1.0 && shapes[shapes.len() - 1].beta() > 1.0);
            assert_eq!(c.entries[0].w2, 1.0);
            assert_eq!(c.entries[c.entries.len() - 1].w1, 1.0);
        }
        assert!(
            at_asphericity(4.0, 0.05, 5).is_empty(),
            "the p = 4 superball has 𝒜 > 0.1"
        );
    }

    #[test]
    fn paper_catalogue_spans_the_families_and_range() {
        let c = paper();
        assert!(c.len() > 200, "{} shapes", c.len());
        for f in Family::ALL {
            assert!(c.iter().any(|e| e.family == f), "{f:?} missing");
        }
        let a_max = c
            .iter()
            .map(|e| e.shape().unwrap().asphericity())
            .fold(0.0, f64::max);
        assert!(a_max > 0.33 && a_max <= A_MAX, "𝒜 max {a_max}");
        for s in [quick(), smoke()] {
            assert!(s.iter().all(|e| e.shape().is_ok()));
        }
    }

    #[test]
    fn classification() {
        assert_eq!(Family::classify(1.0, 0.8, 1.25), Family::SelfDual);
        assert_eq!(Family::classify(1.0, 0.6, 1.667), Family::SelfDual);
        assert_eq!(Family::classify(1.0, 0.6, 1.6), Family::GeneralEllipsoid);
        assert_eq!(Family::classify(1.0, 0.6, 2.36), Family::GeneralEllipsoid);
        assert_eq!(Family::classify(2.0, 1.0, 1.0), Family::Superball);
        assert_eq!(Family::classify(0.85, 0.7, 2.0), Family::P085);
        assert_eq!(Family::classify(1.02, 0.95, 1.0), Family::NearSphere);
        assert_eq!(Entry::new(1.0, 0.5, 1.0).spheroid_w(), Some(0.5));
    }
}
