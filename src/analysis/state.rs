//! The state an analysis works on: a packing rebuilt as a [`System`], its contact network, and
//! the non-rattler subsystem with the tangent basis of its d_f N′ coordinates (physics.md).
//!
//! Coordinates per particle follow [`System::retract`]: the centre, then (non-spheres) the
//! rotation vector ξ = ℓθ in the lab frame. The basis keeps d_f of them: 3 translations for
//! spheres; 3 translations and the 2 rotations perpendicular to the symmetry axis for spheroids
//! (the spin about that axis moves nothing); all 6 otherwise. Translations always come first, so
//! that the translational fraction T_i (eq. 8) is the weight on the first 3 of each particle.

use super::AnalysisError;
use crate::energy::{network, Network, PairContact, System};
use crate::geometry::{PeriodicBox, Shape};
use crate::io::Packing;
use nalgebra::{Matrix6, UnitQuaternion, Vector3, Vector6};

/// A packing rebuilt as a [`System`] (all particles, centres as stored, quaternions normalised).
pub fn system_from_packing(packing: &Packing) -> Result<System, AnalysisError> {
    packing.validate()?;
    let shape = packing.shape()?;
    let pbc = PeriodicBox::new(packing.box_length)
        .map_err(|e| AnalysisError::Input(format!("box: {e}")))?;
    let poses = packing.try_poses()?;
    let centers = poses.iter().map(|p| p.center).collect();
    let orient = poses.iter().map(|p| p.orientation).collect();
    Ok(System::new(shape, pbc, centers, orient))
}

/// For spheroids (d_f = 5) the body axis of rotational symmetry (the one whose semi-axis differs
/// from the other two); `None` for every other shape.
pub fn symmetry_axis(shape: &Shape) -> Option<usize> {
    if shape.dof() != 5 {
        return None;
    }
    let a = shape.axes();
    Some(if a.y == a.z {
        0
    } else if a.x == a.z {
        1
    } else {
        2
    })
}

/// Per-particle orthonormal basis of the kept coordinates, as the first `dof` columns of a
/// k × k matrix (k = 3 or 6 coordinates per particle of the [`System`]).
#[derive(Clone, Debug)]
pub struct TangentBasis {
    /// Coordinates per particle in the system (3 spheres, 6 otherwise).
    pub k: usize,
    /// Kept coordinates per particle, d_f.
    pub dof: usize,
    /// One basis per particle (columns 0..dof used; for k = 3 the top-left 3 × 3 block).
    pub columns: Vec<Matrix6<f64>>,
}

impl TangentBasis {
    /// The basis for `orient` (lab frame, so spheroids' kept rotations depend on orientation).
    pub fn new(shape: &Shape, orient: &[UnitQuaternion<f64>]) -> TangentBasis {
        let k = if shape.is_sphere() { 3 } else { 6 };
        let dof = shape.dof();
        let sym = symmetry_axis(shape);
        let columns = orient
            .iter()
            .map(|q| {
                let mut b = Matrix6::zeros();
                for a in 0..3 {
                    b[(a, a)] = 1.0;
                }
                match sym {
                    None => {
                        for a in 3..6 {
                            b[(a, a)] = 1.0;
                        }
                    }
                    Some(s) => {
                        // the two lab directions of the body axes perpendicular to the symmetry one
                        let r = q.to_rotation_matrix().into_inner();
                        for (c, a) in (3..).zip((0..3).filter(|&a| a != s)) {
                            let u: Vector3<f64> = r.column(a).into();
                            b.fixed_view_mut::<3, 1>(3, c).copy_from(&u);
                        }
                    }
                }
                b
            })
            .collect();
        TangentBasis { k, dof, columns }
    }

    /// Number of particles.
    pub fn n(&self) -> usize {
        self.columns.len()
    }

    /// Dimension d_f N′ of the reduced coordinates.
    pub fn dim(&self) -> usize {
        self.dof * self.n()
    }

    /// System-coordinate direction (length k) of reduced coordinate `c` of particle `i`.
    pub fn direction(&self, i: usize, c: usize) -> Vector6<f64> {
        self.columns[i].column(c).into()
    }

    /// Reduced vector (length d_f N′) → system tangent vector (length k N′).
    pub fn to_system(&self, x: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.k * self.n()];
        for (i, b) in self.columns.iter().enumerate() {
            for c in 0..self.dof {
                let v = x[i * self.dof + c];
                for a in 0..self.k {
                    out[i * self.k + a] += b[(a, c)] * v;
                }
            }
        }
        out
    }

    /// System gradient or tangent vector (length k N′) → reduced coordinates (Bᵀ v).
    pub fn to_reduced(&self, v: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.dim()];
        for (i, b) in self.columns.iter().enumerate() {
            for c in 0..self.dof {
                out[i * self.dof + c] = (0..self.k).map(|a| b[(a, c)] * v[i * self.k + a]).sum();
            }
        }
        out
    }
}

/// A packing ready for analysis.
#[derive(Clone, Debug)]
pub struct State {
    /// All particles.
    pub full: System,
    /// Contacts (η < 1) of all particles, rattlers included.
    pub contacts: Vec<PairContact>,
    pub network: Network,
    /// The non-rattlers only, renumbered 0..N′ (their mutual contacts are the N_c contacts).
    pub sub: System,
    /// Original index of each particle of `sub`.
    pub sub_index: Vec<usize>,
    /// Contacts of `sub` (indices of `sub`).
    pub sub_contacts: Vec<PairContact>,
    /// Tangent basis of `sub`.
    pub basis: TangentBasis,
}

impl State {
    /// Solves every pair of the packing, finds the rattlers and builds the non-rattler subsystem.
    pub fn new(packing: &Packing) -> Result<State, AnalysisError> {
        let mut full = system_from_packing(packing)?;
        let contacts = full.contacts()?;
        if let Some(c) = contacts.iter().find(|c| c.pair.i == c.pair.j) {
            return Err(AnalysisError::Input(format!(
                "particle {} touches its own periodic image: the box (L = {}) is too small",
                c.pair.i,
                full.pbc.length()
            )));
        }
        let dof = full.shape.dof();
        let net = network(full.n(), dof, &contacts);
        let sub_index: Vec<usize> = (0..full.n()).filter(|&i| !net.rattler[i]).collect();
        let mut sub = System::new(
            full.shape,
            full.pbc,
            sub_index.iter().map(|&i| full.centers[i]).collect(),
            sub_index.iter().map(|&i| full.orientations[i]).collect(),
        );
        sub.rot_length = full.rot_length;
        let sub_contacts = sub.contacts()?;
        if sub_contacts.len() != net.n_contacts {
            return Err(AnalysisError::Inconsistent(format!(
                "the non-rattler subsystem has {} contacts, the network counts {}",
                sub_contacts.len(),
                net.n_contacts
            )));
        }
        let basis = TangentBasis::new(&sub.shape, &sub.orientations);
        Ok(State {
            full,
            contacts,
            network: net,
            sub,
            sub_index,
            sub_contacts,
            basis,
        })
    }

    /// Number of non-rattlers N′.
    pub fn n_prime(&self) -> usize {
        self.sub_index.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spheroid_basis_drops_the_spin_and_is_orthonormal() {
        let shape = Shape::new(1.0, [1.0, 1.0, 1.5]).unwrap();
        assert_eq!(symmetry_axis(&shape), Some(2));
        let q = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.7, 0.2));
        let b = TangentBasis::new(&shape, &[q]);
        let m = b.columns[0].columns(0, 5).into_owned();
        let g = m.transpose() * &m;
        assert!((g - nalgebra::DMatrix::<f64>::identity(5, 5)).norm() < 1e-14);
        // the kept rotations are perpendicular to the lab symmetry axis
        let axis = q * Vector3::z();
        for c in 3..5 {
            assert!(m.column(c).fixed_rows::<3>(3).dot(&axis).abs() < 1e-14);
        }
        let x: Vec<f64> = (0..5).map(|v| v as f64 + 0.5).collect();
        let back = b.to_reduced(&b.to_system(&x));
        assert!(x.iter().zip(&back).all(|(a, b)| (a - b).abs() < 1e-14));
    }

    #[test]
    fn sphere_and_general_bases() {
        let s = Shape::sphere(1.0).unwrap();
        let b = TangentBasis::new(&s, &[UnitQuaternion::identity()]);
        assert_eq!((b.k, b.dof), (3, 3));
        let g = Shape::new(1.5, [1.0, 1.0, 1.0]).unwrap();
        assert_eq!(
            symmetry_axis(&g),
            None,
            "p ≠ 1 superballs are not axisymmetric"
        );
        let b = TangentBasis::new(&g, &[UnitQuaternion::identity()]);
        assert_eq!((b.k, b.dof), (6, 6));
    }
}
