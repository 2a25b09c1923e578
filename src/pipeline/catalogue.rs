//! The shape catalogue: every family the paper names (section 2.1, Fig. 4's legend), as the
//! paper's (p, w1 = a/b, w2 = c/b) with a ≤ b ≤ c.
//!
//! At paper scale the catalogue holds more than 200 shapes spanning 𝒜 from 0 to about 0.35
//! between the oblate and prolate bounds of Fig. 12; `quick` and `smoke` take subsets that
//! still show every family.

use super::scale::Scale;
use crate::geometry::{Shape, ShapeError};
use serde::{Deserialize, Serialize};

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
        3.0, 4.0,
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
    finish(v)
}

/// A subset that shows every family in minutes: the shapes of Figs. 2 and 3, and two or more
/// per family.
pub fn quick() -> Vec<Entry> {
    let mut v = vec![Entry::new(1.0, 1.0, 1.0)];
    v.extend([0.8, 0.65, 0.5, 0.35].map(|w| Entry::new(1.0, w, 1.0)));
    v.extend([1.25, 1.5, 2.0, 3.0, 5.0].map(|w| Entry::new(1.0, 1.0, w)));
    v.extend(entries(1.0, &[(0.9, 1.111), (0.8, 1.25), (0.6, 1.667)]));
    v.extend(entries(1.0, &[(0.6, 2.36), (0.5, 1.3), (0.8, 2.0)]));
    v.extend([0.75, 0.85, 1.25, 1.5, 2.0, 3.0].map(|p| Entry::new(p, 1.0, 1.0)));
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
