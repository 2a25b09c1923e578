//! The Gauss–Newton part of the energy's Hessian, as an incomplete Cholesky factor: the
//! preconditioner of L-BFGS near jamming onset.
//!
//! U = Σ_c u(η_c) over the contacts, so ∇²U = Σ_c u″(η_c) ∇η_c ∇η_cᵀ + Σ_c u′(η_c) ∇²η_c. Near
//! onset the first sum (each contact's stiffness, u″ ≈ 4 at η ≈ 1) exceeds the second (the stress
//! term, ∝ the overlaps 1 − η ~ 1e-5) by the inverse overlap, and the Hessian's spectrum spans
//! that ratio: L-BFGS started from γI needs thousands of iterations to reach force balance there.
//! Started from M⁻¹ with
//!
//!   M = Σ_c u″(η_c) ∇η_c ∇η_cᵀ + μ I,   μ = `shift` × (mean diagonal of the sum),
//!
//! the stiff contact directions are taken care of and the quasi-Newton updates are left with the
//! soft ones (the stress term: floppy and quartic modes, rattlers). μ keeps M positive definite
//! where the network is floppy, and bounds the step along directions that M does not know (contacts
//! about to form). ∇η_c is exact: the pair's gradient G_c (−F, −τ/ℓ on both particles,
//! `System::pair_gradient`) is u′(η_c) ∇η_c, so the contact's term is (u″/u′²) G_c G_cᵀ.
//!
//! M has a k×k block (k = 6, or 3 for spheres) per particle and per pair in contact. Its exact
//! Cholesky factor fills in to about half of a dense one at N = 400 (a small 3D network), and a
//! solve with it costs more than an energy evaluation; the block incomplete factor IC(0) keeps
//! L to M's own block pattern (block row I of L has the blocks of M's lower triangle), so a
//! solve costs a fraction of an evaluation and a build a few. The timings that chose IC(0) and
//! its shift are in docs/decisions/0006-evidence-from-the-source.md.
//!
//! The factor is the same bits on every run: blocks are accumulated in contact order, and the
//! factorisation and solves are sequential in particle order. IC(0) can break down (a pivot
//! block that is not positive definite) where M is far from diagonally dominant; the caller then
//! keeps γI (counted in `Counters::preconditioner_failures`).

use super::pair::energy_derivatives;
use super::system::{PairContact, System};
use serde::{Deserialize, Serialize};

/// Settings of the Gauss–Newton preconditioner.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GaussNewtonParams {
    /// μ relative to the mean diagonal of the contact sum. Dimensionless. Default 0.1 (chosen by
    /// the timings in docs/decisions/0006-evidence-from-the-source.md).
    pub shift: f64,
    /// L-BFGS directions between rebuilds from the current contacts (the network and its
    /// stiffnesses change as the minimiser moves). Default 20.
    pub refresh: usize,
}

impl Default for GaussNewtonParams {
    fn default() -> Self {
        GaussNewtonParams {
            shift: 0.1,
            refresh: 20,
        }
    }
}

/// A k×k block, row-major, k ≤ 6.
type Block = [f64; 36];

/// M ≈ L Lᵀ by block IC(0), for one packing state.
#[derive(Clone, Debug)]
pub struct GaussNewton {
    k: usize,
    /// Block row I of L: (K, L_IK) for the particles K < I in contact with I, by increasing K.
    rows: Vec<Vec<(usize, Block)>>,
    /// L_II, lower triangular.
    diag: Vec<Block>,
}

impl GaussNewton {
    /// M from `contacts` (those of `system`'s last evaluation). `None` without contacts, or if
    /// IC(0) breaks down.
    pub fn new(system: &System, contacts: &[PairContact], shift: f64) -> Option<GaussNewton> {
        // the block size as a constant, as in `solve_in_place`
        match system.coords_per_particle() {
            6 => Self::build::<6>(system, contacts, shift),
            3 => Self::build::<3>(system, contacts, shift),
            k => unreachable!("coordinates per particle are 3 or 6, not {k}"),
        }
    }

    /// [`GaussNewton::new`] for blocks of size `K` (coordinates per particle).
    fn build<const K: usize>(
        system: &System,
        contacts: &[PairContact],
        shift: f64,
    ) -> Option<GaussNewton> {
        let n = system.n();
        let mut diag_m: Vec<Block> = vec![[0.0; 36]; n];
        // (row particle, column particle, block), row > column
        let mut lower: Vec<(usize, usize, Block)> = Vec::new();
        for c in contacts {
            let (u1, u2) = energy_derivatives(c.eta);
            if u1 == 0.0 || !(u1.is_finite() && u2.is_finite()) {
                continue;
            }
            let w = u2 / (u1 * u1);
            let (_, g) = system.pair_gradient(c);
            let (i, j) = (c.pair.i as usize, c.pair.j as usize);
            let outer = |a: usize, b: usize| {
                let mut m = [0.0; 36];
                for r in 0..K {
                    let wr = w * g[a + r];
                    for q in 0..K {
                        m[r * K + q] = wr * g[b + q];
                    }
                }
                m
            };
            add::<K>(&mut diag_m[i], &outer(0, 0));
            add::<K>(&mut diag_m[j], &outer(K, K));
            if i == j {
                // a contact with the particle's own image: both halves act on one particle
                add::<K>(&mut diag_m[i], &outer(0, K));
                add::<K>(&mut diag_m[i], &outer(K, 0));
            } else if i > j {
                lower.push((i, j, outer(0, K)));
            } else {
                lower.push((j, i, outer(K, 0)));
            }
        }
        let trace: f64 = diag_m
            .iter()
            .map(|b| (0..K).map(|r| b[r * K + r]).sum::<f64>())
            .sum();
        let mu = shift * trace / (n * K) as f64;
        if !(mu > 0.0 && mu.is_finite()) {
            return None;
        }
        for b in &mut diag_m {
            (0..K).for_each(|r| b[r * K + r] += mu);
        }
        // block rows by increasing column; several contacts of one pair (images) summed
        lower.sort_by_key(|&(r, c, _)| (r, c));
        let mut rows_m: Vec<Vec<(usize, Block)>> = vec![Vec::new(); n];
        for (r, c, b) in lower {
            match rows_m[r].last_mut() {
                Some((last, acc)) if *last == c => add::<K>(acc, &b),
                _ => rows_m[r].push((c, b)),
            }
        }
        Self::factor::<K>(&rows_m, &diag_m)
    }

    /// IC(0), left-looking by block rows: L_IK = (M_IK − Σ_{J<K} L_IJ L_KJᵀ) L_KK⁻ᵀ over the
    /// J in both rows' patterns, then L_II = chol(M_II − Σ_K L_IK L_IKᵀ).
    fn factor<const K: usize>(
        rows_m: &[Vec<(usize, Block)>],
        diag_m: &[Block],
    ) -> Option<GaussNewton> {
        let n = diag_m.len();
        let mut rows: Vec<Vec<(usize, Block)>> = Vec::with_capacity(n);
        let mut diag: Vec<Block> = Vec::with_capacity(n);
        for (i, row_m) in rows_m.iter().enumerate() {
            let mut row: Vec<(usize, Block)> = Vec::with_capacity(row_m.len());
            for &(kk, ref m_ik) in row_m {
                let mut s = *m_ik;
                let (ri, rk) = (&row, &rows[kk]);
                let (mut p, mut q) = (0, 0);
                while p < ri.len() && q < rk.len() {
                    match ri[p].0.cmp(&rk[q].0) {
                        std::cmp::Ordering::Equal => {
                            sub_abt::<K>(&mut s, &ri[p].1, &rk[q].1);
                            p += 1;
                            q += 1;
                        }
                        std::cmp::Ordering::Less => p += 1,
                        std::cmp::Ordering::Greater => q += 1,
                    }
                }
                // X L_KKᵀ = S, column by column (forward substitution along each row)
                let lkk = &diag[kk];
                let mut x = [0.0; 36];
                for r in 0..K {
                    for c in 0..K {
                        let mut t = s[r * K + c];
                        for m in 0..c {
                            t -= x[r * K + m] * lkk[c * K + m];
                        }
                        x[r * K + c] = t / lkk[c * K + c];
                    }
                }
                row.push((kk, x));
            }
            let mut d = diag_m[i];
            for (_, l) in &row {
                sub_abt::<K>(&mut d, l, l);
            }
            diag.push(cholesky::<K>(&d)?);
            rows.push(row);
        }
        Some(GaussNewton { k: K, rows, diag })
    }

    /// v ← (L Lᵀ)⁻¹ v.
    pub fn solve_in_place(&self, v: &mut [f64]) {
        // the block size as a constant, so that the block loops unroll (k is 6, or 3 for
        // spheres, which the protocol does not precondition); the same operations either way
        match self.k {
            6 => self.solve_blocks::<6>(v),
            3 => self.solve_blocks::<3>(v),
            k => unreachable!("coordinates per particle are 3 or 6, not {k}"),
        }
    }

    /// [`GaussNewton::solve_in_place`] for blocks of size `K` = `self.k`.
    fn solve_blocks<const K: usize>(&self, v: &mut [f64]) {
        // forward: L y = b
        for (i, (row, d)) in self.rows.iter().zip(&self.diag).enumerate() {
            let mut b = [0.0; K];
            b.copy_from_slice(&v[i * K..i * K + K]);
            for (kk, l) in row {
                let vk = &v[kk * K..kk * K + K];
                for (r, br) in b.iter_mut().enumerate() {
                    *br -= (0..K).map(|c| l[r * K + c] * vk[c]).sum::<f64>();
                }
            }
            for r in 0..K {
                let t = b[r] - (0..r).map(|c| d[r * K + c] * v[i * K + c]).sum::<f64>();
                v[i * K + r] = t / d[r * K + r];
            }
        }
        // backward: Lᵀ x = y, scattering each solved block into the rows above it
        for (i, (row, d)) in self.rows.iter().zip(&self.diag).enumerate().rev() {
            for r in (0..K).rev() {
                let t = v[i * K + r] - (r + 1..K).map(|c| d[c * K + r] * v[i * K + c]).sum::<f64>();
                v[i * K + r] = t / d[r * K + r];
            }
            let mut x = [0.0; K];
            x.copy_from_slice(&v[i * K..i * K + K]);
            for (kk, l) in row {
                for c in 0..K {
                    let t: f64 = (0..K).map(|r| l[r * K + c] * x[r]).sum();
                    v[kk * K + c] -= t;
                }
            }
        }
    }
}

/// a += b.
fn add<const K: usize>(a: &mut Block, b: &Block) {
    a.iter_mut().zip(b).take(K * K).for_each(|(x, y)| *x += y);
}

/// s −= a bᵀ.
fn sub_abt<const K: usize>(s: &mut Block, a: &Block, b: &Block) {
    for r in 0..K {
        for c in 0..K {
            s[r * K + c] -= (0..K).map(|m| a[r * K + m] * b[c * K + m]).sum::<f64>();
        }
    }
}

/// Lower-triangular Cholesky factor of a symmetric K×K block; `None` if a pivot is not
/// positive (or not finite).
fn cholesky<const K: usize>(a: &Block) -> Option<Block> {
    let mut l = [0.0; 36];
    for r in 0..K {
        for c in 0..=r {
            let s = a[r * K + c] - (0..c).map(|q| l[r * K + q] * l[c * K + q]).sum::<f64>();
            if r == c {
                if !(s > 0.0 && s.is_finite()) {
                    return None;
                }
                l[r * K + r] = s.sqrt();
            } else {
                l[r * K + c] = s / l[c * K + c];
            }
        }
    }
    Some(l)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{PeriodicBox, Shape};
    use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3};

    /// Three prolate spheroids, particle 2 touching 0 and 1 (a star whose hub is eliminated
    /// last), in a box large enough for no image contacts.
    fn star() -> System {
        let shape = Shape::new(1.0, [1.0, 1.0, 1.5]).unwrap();
        let pbc = PeriodicBox::new(10.0).unwrap();
        let centers = vec![
            Vector3::new(2.9, 1.2, 1.1),
            Vector3::new(1.2, 2.8, 1.3),
            Vector3::new(1.0, 1.0, 1.0),
        ];
        let orient = vec![
            UnitQuaternion::from_euler_angles(0.3, 0.2, 0.1),
            UnitQuaternion::from_euler_angles(-0.2, 0.5, 0.3),
            UnitQuaternion::identity(),
        ];
        let mut sys = System::new(shape, pbc, centers, orient);
        sys.energy_grad(&mut [0.0; 18]).unwrap();
        sys
    }

    /// M assembled densely from its definition.
    fn dense_m(sys: &System, shift: f64) -> DMatrix<f64> {
        let mut m = DMatrix::<f64>::zeros(18, 18);
        for c in sys.last_contacts() {
            let (u1, u2) = energy_derivatives(c.eta);
            let (idx, g) = sys.pair_gradient(c);
            for a in 0..12 {
                for b in 0..12 {
                    m[(idx[a], idx[b])] += u2 / (u1 * u1) * g[a] * g[b];
                }
            }
        }
        let mu = shift * m.trace() / 18.0;
        m + DMatrix::<f64>::identity(18, 18) * mu
    }

    #[test]
    fn without_fill_ic0_is_the_exact_inverse() {
        // eliminating the two leaves creates no block outside the pattern, so IC(0) is the
        // complete Cholesky factor and M x = b holds to the rounding of a factorisation,
        // κ(M) ε with κ ≤ (1 + 1/shift)·(largest/mean diagonal)
        let sys = star();
        let pairs: Vec<_> = sys
            .last_contacts()
            .iter()
            .map(|c| (c.pair.i, c.pair.j))
            .collect();
        assert_eq!(pairs, vec![(0, 2), (1, 2)], "the star's two contacts");
        let gn = GaussNewton::new(&sys, sys.last_contacts(), 1e-3).unwrap();
        let m = dense_m(&sys, 1e-3);
        let b = DVector::from_fn(18, |i, _| (i as f64 * 0.7).sin());
        let mut x = b.as_slice().to_vec();
        gn.solve_in_place(&mut x);
        let r = &m * DVector::from_vec(x) - &b;
        assert!(
            r.norm() <= 1e-10 * m.norm() * b.norm(),
            "residual {}",
            r.norm()
        );
    }

    #[test]
    fn ic0_with_dropped_fill_is_symmetric_positive_definite() {
        // 0 as the hub (eliminated first): the fill between the leaves is dropped, so L Lᵀ ≠ M,
        // but (L Lᵀ)⁻¹ is still symmetric positive definite, as L-BFGS needs of its H₀
        let mut sys = star();
        sys.centers.swap(0, 2);
        sys.orientations.swap(0, 2);
        sys.energy_grad(&mut [0.0; 18]).unwrap();
        let gn = GaussNewton::new(&sys, sys.last_contacts(), 0.1).unwrap();
        let u: Vec<f64> = (0..18).map(|i| (i as f64 * 1.3).cos()).collect();
        let v: Vec<f64> = (0..18).map(|i| (i as f64 * 0.4 + 1.0).sin()).collect();
        let (mut hu, mut hv) = (u.clone(), v.clone());
        gn.solve_in_place(&mut hu);
        gn.solve_in_place(&mut hv);
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        let (uhv, vhu) = (dot(&u, &hv), dot(&v, &hu));
        assert!(
            (uhv - vhu).abs() <= 1e-12 * uhv.abs().max(vhu.abs()),
            "{uhv} {vhu}"
        );
        assert!(dot(&u, &hu) > 0.0 && dot(&v, &hv) > 0.0);
        // and it differs from M⁻¹ (fill dropped), which the exact test above would not show
        let m = dense_m(&sys, 0.1);
        let r = &m * DVector::from_vec(hu) - DVector::from_vec(u.clone());
        assert!(r.norm() > 1e-6 * DVector::from_vec(u).norm());
    }

    #[test]
    fn pair_gradient_is_u_prime_times_grad_eta() {
        // u'(η) ∇η = G: the translation part of i against a central difference of η along n
        let sys = star();
        let c = sys.last_contacts()[0];
        let (u1, _) = energy_derivatives(c.eta);
        let (_, g) = sys.pair_gradient(&c);
        let grad_eta = Vector3::new(g[0], g[1], g[2]) / u1;
        let h = 1e-6;
        let eta_at = |dx: f64| {
            let mut s = sys.clone();
            s.centers[c.pair.i as usize] += c.normal * dx;
            s.energy_grad(&mut [0.0; 18]).unwrap();
            s.last_contacts()
                .iter()
                .find(|d| d.pair == c.pair)
                .unwrap()
                .eta
        };
        // central difference: truncation h² η''' ~ 1e-12, rounding ε/h ~ 1e-10
        let fd = (eta_at(h) - eta_at(-h)) / (2.0 * h);
        assert!((fd - grad_eta.dot(&c.normal)).abs() < 1e-8, "{fd}");
    }
}
