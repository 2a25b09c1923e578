//! The dynamical matrix M = ∂²U/∂ξ∂ξ (eq. 5) over the non-rattlers' d_f N′ coordinates, and the
//! contact Jacobian J = ∂η/∂ξ (N_c × d_f N′).
//!
//! M is built by central differences of the analytic gradient (the paper's method, section 2.3).
//! U is a sum over contacts, so M is the sum of the pair blocks: each contact's 2d_f × 2d_f block
//! is the central difference of that pair's gradient (−F, −τ/ℓ for both particles) along the
//! basis directions of its two particles, the pair re-solved from its own solution with a tight
//! solver. This is the same number as differencing the whole system's gradient one coordinate at
//! a time ([`dynamical_matrix_global`], kept for tests) for N_c · 4 d_f pair solves instead of
//! 2 d_f N′ whole-system evaluations. The result is symmetrised; its antisymmetric part (rounding,
//! and the rotation vectors' non-commutation times the residual torque) is reported.
//!
//! The step must be far below the overlaps at jamming onset (physics.md): a contact whose overlap
//! 1 − η is smaller than the step times |∇η| switches off within the stencil and its block is
//! wrong. [`min_overlap`] gives the scale to compare against; the step study in `report` shows
//! the eigenvalues do not depend on the step in the range used.
//!
//! J is analytic: ∂η/∂r_i = η n/(r_ij·n), ∂η/∂θ_i = η (l_i × n)/(r_ij·n) and the opposite for j
//! with l_j (energy::pair), ∂η/∂ξ = ∂η/∂θ / ℓ.

use super::state::{State, TangentBasis};
use super::AnalysisError;
use crate::contact::{contact, SolverSettings};
use crate::energy::{interaction, PairContact, System};
use crate::geometry::{Pose, Shape};
use faer::Mat;
use nalgebra::{DMatrix, UnitQuaternion, Vector3, Vector6};
use rayon::prelude::*;

/// Solver settings for the finite-difference stencil: the certificate gap at its rounding floor,
/// so that solver noise in the gradient (≈ gap · |∂g/∂η|) stays far below step · |M|.
pub fn tight_settings() -> SolverSettings {
    SolverSettings {
        gap_tol: 1e-15,
        step_tol: 1e-8,
        max_iter: 400,
        ..SolverSettings::default()
    }
}

/// The smallest overlap 1 − η among `contacts` (∞ without contacts).
pub fn min_overlap(contacts: &[PairContact]) -> f64 {
    contacts
        .iter()
        .map(|c| 1.0 - c.eta)
        .fold(f64::INFINITY, f64::min)
}

/// A warm start for re-solving the contact `c` of `sys` near its solved state (j at its
/// interacting image, centre r_i − r).
pub(crate) fn warm_start_of(sys: &System, c: &PairContact) -> crate::contact::WarmStart {
    crate::contact::WarmStart {
        point_rel_j: c.point - (sys.centers[c.pair.i as usize] - c.r),
        normal: c.normal,
        lambda: 0.5,
        eta: c.eta,
        anchors: Default::default(),
    }
}

/// Poses of the two particles of `c` in `sys`, j at its interacting image.
fn pair_poses(sys: &System, c: &PairContact) -> (Pose, Pose) {
    let (i, j) = (c.pair.i as usize, c.pair.j as usize);
    let pi = Pose::new(sys.centers[i], sys.orientations[i]);
    let pj = Pose::new(sys.centers[i] - c.r, sys.orientations[j]);
    (pi, pj)
}

/// A pose moved along a system-coordinate direction `d` (k = 3 or 6 entries) by `h`, as
/// [`System::retract`] does: centre + h d[0..3], q ← exp(h d[3..6]/ℓ) q.
fn moved(p: &Pose, d: &Vector6<f64>, k: usize, h: f64, rot_length: f64) -> Pose {
    let center = p.center + h * Vector3::new(d[0], d[1], d[2]);
    if k == 3 {
        return p.with_center(center);
    }
    let theta = Vector3::new(d[3], d[4], d[5]) * (h / rot_length);
    let mut q = UnitQuaternion::from_scaled_axis(theta) * p.orientation;
    q.renormalize();
    Pose::new(center, q)
}

/// The pair's gradient (∂U/∂ for particle i's then j's k system coordinates: −F, −τ/ℓ).
fn pair_gradient(
    shape: &Shape,
    pi: &Pose,
    pj: &Pose,
    k: usize,
    rot_length: f64,
    settings: &SolverSettings,
    warm: &crate::contact::WarmStart,
) -> Result<[f64; 12], AnalysisError> {
    let c = contact(shape, pi, shape, pj, settings, Some(warm))?;
    let it = interaction(&c, &pi.center, &pj.center);
    let mut g = [0.0; 12];
    for a in 0..3 {
        g[a] = -it.force_i[a];
        g[k + a] = -it.force_j[a];
        if k == 6 {
            g[3 + a] = -it.torque_i[a] / rot_length;
            g[9 + a] = -it.torque_j[a] / rot_length;
        }
    }
    Ok(g)
}

/// One contact's block of M in the reduced coordinates of its two particles (2d_f × 2d_f, rows
/// and columns: i's d_f, then j's d_f), by central differences with step `h`.
pub fn pair_block(
    sys: &System,
    basis: &TangentBasis,
    c: &PairContact,
    h: f64,
    settings: &SolverSettings,
) -> Result<DMatrix<f64>, AnalysisError> {
    let (k, df) = (basis.k, basis.dof);
    let (i, j) = (c.pair.i as usize, c.pair.j as usize);
    let (pi, pj) = pair_poses(sys, c);
    let warm = warm_start_of(sys, c);
    let mut raw = DMatrix::zeros(2 * k, 2 * df);
    for side in 0..2 {
        let p = if side == 0 { i } else { j };
        for col in 0..df {
            let d = basis.direction(p, col);
            let mut diff = [0.0; 12];
            for (sign, s) in [(1.0, 1.0), (-1.0, -1.0)] {
                let (qi, qj) = if side == 0 {
                    (moved(&pi, &d, k, s * h, sys.rot_length), pj)
                } else {
                    (pi, moved(&pj, &d, k, s * h, sys.rot_length))
                };
                let g = pair_gradient(&sys.shape, &qi, &qj, k, sys.rot_length, settings, &warm)?;
                for (x, y) in diff.iter_mut().zip(g) {
                    *x += sign * y;
                }
            }
            for r in 0..2 * k {
                raw[(r, side * df + col)] = diff[r] / (2.0 * h);
            }
        }
    }
    // project the rows onto the reduced basis: Bᵀ raw
    let mut block = DMatrix::zeros(2 * df, 2 * df);
    for side in 0..2 {
        let b = &basis.columns[if side == 0 { i } else { j }];
        for r in 0..df {
            for col in 0..2 * df {
                block[(side * df + r, col)] =
                    (0..k).map(|a| b[(a, r)] * raw[(side * k + a, col)]).sum();
            }
        }
    }
    Ok(block)
}

/// The assembled dynamical matrix with its symmetry diagnostic.
pub struct DynamicalMatrix {
    /// M, symmetrised, d_f N′ × d_f N′.
    pub m: Mat<f64>,
    /// ‖M − Mᵀ‖_F / ‖M + Mᵀ‖_F before symmetrisation.
    pub asymmetry: f64,
    /// The finite-difference step (length units; rotations as ξ = ℓθ).
    pub step: f64,
}

/// M (eq. 5) of the state's non-rattlers by per-contact central differences with step `h`.
pub fn dynamical_matrix(state: &State, h: f64) -> Result<DynamicalMatrix, AnalysisError> {
    if !(h.is_finite() && h > 0.0) {
        return Err(AnalysisError::Input(format!(
            "finite-difference step must be positive, got {h}"
        )));
    }
    let settings = tight_settings();
    let blocks: Vec<DMatrix<f64>> = state
        .sub_contacts
        .par_iter()
        .map(|c| pair_block(&state.sub, &state.basis, c, h, &settings))
        .collect::<Result<_, _>>()?;
    let n = state.basis.dim();
    let df = state.basis.dof;
    let mut m = Mat::<f64>::zeros(n, n);
    for (c, b) in state.sub_contacts.iter().zip(&blocks) {
        let idx = [c.pair.i as usize, c.pair.j as usize];
        for (si, &pi) in idx.iter().enumerate() {
            for (sj, &pj) in idx.iter().enumerate() {
                for r in 0..df {
                    for s in 0..df {
                        m[(pi * df + r, pj * df + s)] += b[(si * df + r, sj * df + s)];
                    }
                }
            }
        }
    }
    Ok(symmetrised(m, h))
}

fn symmetrised(mut m: Mat<f64>, step: f64) -> DynamicalMatrix {
    let n = m.nrows();
    let (mut anti, mut sym) = (0.0, 0.0);
    for c in 0..n {
        for r in 0..n {
            let (a, b) = (m[(r, c)], m[(c, r)]);
            anti += (a - b) * (a - b);
            sym += (a + b) * (a + b);
        }
    }
    for c in 0..n {
        for r in c + 1..n {
            let v = 0.5 * (m[(r, c)] + m[(c, r)]);
            m[(r, c)] = v;
            m[(c, r)] = v;
        }
    }
    DynamicalMatrix {
        m,
        asymmetry: if sym > 0.0 { (anti / sym).sqrt() } else { 0.0 },
        step,
    }
}

/// M by central differences of the whole system's gradient, one reduced coordinate at a time
/// (2 d_f N′ evaluations): the definition, for checking [`dynamical_matrix`] at small N.
pub fn dynamical_matrix_global(state: &State, h: f64) -> Result<DynamicalMatrix, AnalysisError> {
    let basis = &state.basis;
    let n = basis.dim();
    let mut base = state.sub.clone();
    base.settings = tight_settings();
    let mut m = Mat::<f64>::zeros(n, n);
    let mut g = vec![0.0; basis.k * basis.n()];
    for col in 0..n {
        let mut e = vec![0.0; n];
        let mut diff = vec![0.0; n];
        for s in [1.0, -1.0] {
            e[col] = s * h;
            let mut sys = base.clone();
            sys.retract(&basis.to_system(&e));
            sys.energy_grad(&mut g)?;
            for (d, x) in diff.iter_mut().zip(basis.to_reduced(&g)) {
                *d += s * x;
            }
        }
        for r in 0..n {
            m[(r, col)] = diff[r] / (2.0 * h);
        }
    }
    Ok(symmetrised(m, h))
}

/// The contact Jacobian J = ∂η_c/∂ξ (N_c × d_f N′), analytic.
pub fn contact_jacobian(state: &State) -> Mat<f64> {
    let basis = &state.basis;
    let (k, df) = (basis.k, basis.dof);
    let sys = &state.sub;
    let mut j = Mat::<f64>::zeros(state.sub_contacts.len(), basis.dim());
    for (row, c) in state.sub_contacts.iter().enumerate() {
        for (p, raw) in [c.pair.i as usize, c.pair.j as usize]
            .into_iter()
            .zip(eta_gradient(sys, c))
        {
            let b = &basis.columns[p];
            for col in 0..df {
                j[(row, p * df + col)] += (0..k).map(|a| b[(a, col)] * raw[a]).sum::<f64>();
            }
        }
    }
    j
}

/// ∂η/∂(r, ξ) of particle i, then of particle j (system coordinates, k of them used).
fn eta_gradient(sys: &System, c: &PairContact) -> [Vector6<f64>; 2] {
    let (i, _) = (c.pair.i as usize, c.pair.j as usize);
    let rn = c.r.dot(&c.normal);
    let s = c.eta / rn;
    let ci = sys.centers[i];
    let cj = ci - c.r;
    let li = c.point - ci;
    let lj = c.point - cj;
    let ti = li.cross(&c.normal) * (s / sys.rot_length);
    let tj = -lj.cross(&c.normal) * (s / sys.rot_length);
    let fi = c.normal * s;
    [
        Vector6::new(fi.x, fi.y, fi.z, ti.x, ti.y, ti.z),
        Vector6::new(-fi.x, -fi.y, -fi.z, tj.x, tj.y, tj.z),
    ]
}

/// J by central differences of η along each reduced coordinate (for tests).
pub fn contact_jacobian_fd(state: &State, h: f64) -> Result<Mat<f64>, AnalysisError> {
    let basis = &state.basis;
    let sys = &state.sub;
    let settings = tight_settings();
    let mut j = Mat::<f64>::zeros(state.sub_contacts.len(), basis.dim());
    for (row, c) in state.sub_contacts.iter().enumerate() {
        let (pi, pj) = pair_poses(sys, c);
        let warm = warm_start_of(sys, c);
        for (side, p) in [c.pair.i as usize, c.pair.j as usize]
            .into_iter()
            .enumerate()
        {
            for col in 0..basis.dof {
                let d = basis.direction(p, col);
                let mut eta = [0.0; 2];
                for (e, s) in eta.iter_mut().zip([1.0, -1.0]) {
                    let (qi, qj) = if side == 0 {
                        (moved(&pi, &d, basis.k, s * h, sys.rot_length), pj)
                    } else {
                        (pi, moved(&pj, &d, basis.k, s * h, sys.rot_length))
                    };
                    *e = contact(&sys.shape, &qi, &sys.shape, &qj, &settings, Some(&warm))?.eta;
                }
                j[(row, p * basis.dof + col)] += (eta[0] - eta[1]) / (2.0 * h);
            }
        }
    }
    Ok(j)
}
