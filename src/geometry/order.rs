//! Orientational order of a configuration's orientations (section 2.4, Appendix B): nematic S2 (eq. 6), cubatic C4 (eq. 7) in
//! the standard normalised form and the paper's literal wording, and their local versions over
//! contacting neighbours (eqs. 11, 12).
//!
//! - S2: largest eigenvalue of Q = (1/N) Σ_i (3/2 ŝ_i ŝ_iᵀ − I/2), the per-particle Q-tensor
//!   (physics.md: the paper's "average over all pairs" would be a different, polar quantity).
//!   ŝ_i is the shortest body axis if β < 1, else the longest ([`nematic_axis`]).
//! - C4 (standard, the hard-polyhedra form): max over the 3N particle axes t̂ of
//!   (1/14N) Σ_i Σ_k (35 (t̂·û_ik)⁴ − 30 (t̂·û_ik)² + 3); 0 on average for random orientations
//!   (≈ 0.05 at N = 400 from the maximum; physics.md's 0.03 is not reproduced), 1 for perfect
//!   cubatic order.
//! - C4 literal (the paper's text): max over t̂ of (1/N) Σ_i max_k P4(t̂·û_ik), P4 the Legendre
//!   polynomial of eq. 7; ≈ 0.29 for random orientations at N = 400.
//!
//! Local versions for particle i: the same sums over the particles j in contact with i, with t̂
//! restricted to i's own three axes (Appendix B: "the maximum over the three orientations").

use nalgebra::{Matrix3, SymmetricEigen, UnitQuaternion, Vector3};

use super::Shape;

/// The three body axes of each particle in the lab frame (columns of R).
pub fn lab_axes(orient: &[UnitQuaternion<f64>]) -> Vec<[Vector3<f64>; 3]> {
    orient
        .iter()
        .map(|q| {
            let r = q.to_rotation_matrix().into_inner();
            [r.column(0).into(), r.column(1).into(), r.column(2).into()]
        })
        .collect()
}

/// The body axis that characterises a particle for S2: the shortest if β < 1 (flattened), else
/// the longest (elongated; for β = 1 too). Ties between equal axes go to the last body axis.
pub fn nematic_axis(shape: &Shape) -> usize {
    let a = shape.axes();
    let flattened = shape.beta() < 1.0;
    let mut best = 0;
    for k in 1..3 {
        if (flattened && a[k] <= a[best]) || (!flattened && a[k] >= a[best]) {
            best = k;
        }
    }
    best
}

/// Largest eigenvalue of Q = mean(3/2 ŝŝᵀ − I/2) and its eigenvector (the director).
/// `(0, x̂)` for no particles.
pub fn s2(dirs: &[Vector3<f64>]) -> (f64, Vector3<f64>) {
    if dirs.is_empty() {
        return (0.0, Vector3::x());
    }
    let mut q = Matrix3::zeros();
    for s in dirs {
        q += s * s.transpose();
    }
    q = q * (1.5 / dirs.len() as f64) - Matrix3::identity() * 0.5;
    let e = SymmetricEigen::new(q);
    let k = e.eigenvalues.imax();
    (e.eigenvalues[k], e.eigenvectors.column(k).into())
}

/// Legendre P4(x) = (35x⁴ − 30x² + 3)/8 (eq. 7).
pub fn p4(x: f64) -> f64 {
    let x2 = x * x;
    (35.0 * x2 * x2 - 30.0 * x2 + 3.0) / 8.0
}

/// Standard cubatic sum of one particle's axes against t̂: Σ_k (35c⁴ − 30c² + 3)/14 (1 when
/// aligned).
fn cubatic_term(t: &Vector3<f64>, axes: &[Vector3<f64>; 3]) -> f64 {
    axes.iter().map(|u| p4(t.dot(u))).sum::<f64>() * (8.0 / 14.0)
}

/// Literal term: the best-aligned axis's P4.
fn literal_term(t: &Vector3<f64>, axes: &[Vector3<f64>; 3]) -> f64 {
    axes.iter()
        .map(|u| p4(t.dot(u)))
        .fold(f64::NEG_INFINITY, f64::max)
}

fn max_over_axes(
    candidates: &[[Vector3<f64>; 3]],
    members: &[[Vector3<f64>; 3]],
    term: fn(&Vector3<f64>, &[Vector3<f64>; 3]) -> f64,
) -> f64 {
    if members.is_empty() {
        return 0.0;
    }
    let mut best = f64::NEG_INFINITY;
    for axes in candidates {
        for t in axes {
            let s: f64 = members.iter().map(|m| term(t, m)).sum();
            best = best.max(s / members.len() as f64);
        }
    }
    best
}

/// Standard cubatic C4 (normalised to 1 for perfect order).
pub fn c4(axes: &[[Vector3<f64>; 3]]) -> f64 {
    max_over_axes(axes, axes, cubatic_term)
}

/// The paper's literal C4 (eq. 7 as worded).
pub fn c4_literal(axes: &[[Vector3<f64>; 3]]) -> f64 {
    max_over_axes(axes, axes, literal_term)
}

/// Per-particle local order; `None` for a particle without contacts.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LocalOrder {
    pub s2: Vec<Option<f64>>,
    pub c4: Vec<Option<f64>>,
    pub c4_literal: Vec<Option<f64>>,
}

/// Local S2 (eq. 11), C4 and literal C4 (eq. 12) of each particle over its contacting neighbours
/// `neighbors[i]`. `dirs[i]` is ŝ_i, `axes[i]` the three lab axes.
pub fn local_order(
    dirs: &[Vector3<f64>],
    axes: &[[Vector3<f64>; 3]],
    neighbors: &[Vec<usize>],
) -> LocalOrder {
    let mut out = LocalOrder::default();
    for (i, nb) in neighbors.iter().enumerate() {
        if nb.is_empty() {
            out.s2.push(None);
            out.c4.push(None);
            out.c4_literal.push(None);
            continue;
        }
        let d: Vec<Vector3<f64>> = nb.iter().map(|&j| dirs[j]).collect();
        let m: Vec<[Vector3<f64>; 3]> = nb.iter().map(|&j| axes[j]).collect();
        out.s2.push(Some(s2(&d).0));
        out.c4
            .push(Some(max_over_axes(&[axes[i]], &m, cubatic_term)));
        out.c4_literal
            .push(Some(max_over_axes(&[axes[i]], &m, literal_term)));
    }
    out
}

/// Global order parameters of a packing and the means of the local ones over the particles
/// that have contacts.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Order {
    pub s2: f64,
    pub c4: f64,
    pub c4_literal: f64,
    pub s2_local_mean: f64,
    pub c4_local_mean: f64,
    pub c4_literal_local_mean: f64,
    /// Per-particle local values (`None` without contacts).
    #[serde(skip)]
    pub local: LocalOrder,
}

/// [`Order`] of particles of `shape` with orientations `orient`, `neighbors[i]` the particles
/// in contact with i.
pub fn order(shape: &Shape, orient: &[UnitQuaternion<f64>], neighbors: &[Vec<usize>]) -> Order {
    let axes = lab_axes(orient);
    let na = nematic_axis(shape);
    let dirs: Vec<_> = axes.iter().map(|a| a[na]).collect();
    let local = local_order(&dirs, &axes, neighbors);
    let mean = |v: &[Option<f64>]| {
        let x: Vec<f64> = v.iter().flatten().copied().collect();
        if x.is_empty() {
            0.0
        } else {
            x.iter().sum::<f64>() / x.len() as f64
        }
    };
    Order {
        s2: s2(&dirs).0,
        c4: c4(&axes),
        c4_literal: c4_literal(&axes),
        s2_local_mean: mean(&local.s2),
        c4_local_mean: mean(&local.c4),
        c4_literal_local_mean: mean(&local.c4_literal),
        local,
    }
}

/// Global S2 and standard C4 of particles of `shape` with orientations `orient`.
pub fn global_order(shape: &Shape, orient: &[UnitQuaternion<f64>]) -> (f64, f64) {
    let axes = lab_axes(orient);
    let na = nematic_axis(shape);
    let dirs: Vec<_> = axes.iter().map(|a| a[na]).collect();
    (s2(&dirs).0, c4(&axes))
}

/// Contacting neighbours of each of `n` particles from pairs (i, j).
pub fn neighbors(n: usize, pairs: impl IntoIterator<Item = (usize, usize)>) -> Vec<Vec<usize>> {
    let mut nb = vec![vec![]; n];
    for (i, j) in pairs {
        if i != j {
            nb[i].push(j);
            nb[j].push(i);
        }
    }
    nb
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::random_orientation;
    use rand::SeedableRng;

    fn random(n: usize, seed: u64) -> Vec<UnitQuaternion<f64>> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        (0..n).map(|_| random_orientation(&mut rng)).collect()
    }

    /// Isotropic baselines at N = 400, averaged over 5 seeds (each is the finite-N bias of a
    /// maximum): S2 ≈ 0.04 and literal C4 ≈ 0.29 as in physics.md. Standard C4 is ≈ 0.05, not
    /// the 0.03 physics.md states: an independent numpy evaluation of the same formula gives
    /// 0.050 ± 0.014 over 20 seeds (literal 0.294, S2 0.038), and this implementation 0.047.
    #[test]
    fn isotropic_baselines_at_n400() {
        let (mut s, mut c, mut l) = (0.0, 0.0, 0.0);
        let seeds = 5;
        for seed in 0..seeds {
            let q = random(400, seed);
            let ax = lab_axes(&q);
            let d: Vec<_> = ax.iter().map(|a| a[2]).collect();
            s += s2(&d).0;
            c += c4(&ax);
            l += c4_literal(&ax);
        }
        let (s, c, l) = (s / seeds as f64, c / seeds as f64, l / seeds as f64);
        assert!((0.025..0.06).contains(&s), "S2 = {s}");
        assert!((0.03..0.07).contains(&c), "C4 = {c}");
        assert!((0.26..0.32).contains(&l), "literal C4 = {l}");
    }

    #[test]
    fn perfect_order_is_one() {
        // every particle in the same orientation, or rotated by a cubic symmetry (axes permuted)
        let base = UnitQuaternion::from_scaled_axis(Vector3::new(0.4, 0.1, -0.3));
        let cube = UnitQuaternion::from_scaled_axis(Vector3::z() * std::f64::consts::FRAC_PI_2);
        let q: Vec<_> = (0..50)
            .map(|i| if i % 2 == 0 { base } else { base * cube })
            .collect();
        let ax = lab_axes(&q);
        assert!((c4(&ax) - 1.0).abs() < 1e-12);
        assert!((c4_literal(&ax) - 1.0).abs() < 1e-12);
        // nematic: same long axis, random spin about it
        let d: Vec<_> = ax.iter().map(|a| a[0].cross(&a[1]).normalize()).collect();
        assert!((s2(&d).0 - 1.0).abs() < 1e-12);
        let nb: Vec<Vec<usize>> = (0..50).map(|i| vec![(i + 1) % 50, (i + 7) % 50]).collect();
        let loc = local_order(&d, &ax, &nb);
        for k in 0..50 {
            assert!((loc.s2[k].unwrap() - 1.0).abs() < 1e-12);
            assert!((loc.c4[k].unwrap() - 1.0).abs() < 1e-12);
            assert!((loc.c4_literal[k].unwrap() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn nematic_axis_by_beta() {
        // prolate (β > 1): the long axis; oblate (β < 1): the short axis
        assert_eq!(nematic_axis(&Shape::new(1.0, [1.0, 1.0, 2.0]).unwrap()), 2);
        assert_eq!(nematic_axis(&Shape::new(1.0, [1.0, 0.3, 1.0]).unwrap()), 1);
        assert_eq!(nematic_axis(&Shape::new(1.0, [2.0, 1.0, 1.0]).unwrap()), 0);
    }

    #[test]
    fn p4_values() {
        assert_eq!(p4(1.0), 1.0);
        assert_eq!(p4(0.0), 3.0 / 8.0);
        assert!((p4(-1.0) - 1.0).abs() < 1e-15);
    }
}
