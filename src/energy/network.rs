//! The contact network of a packing: contacts (η < 1), rattlers (fewer than 4 contacts, removed
//! iteratively, since removing one can make a neighbour a rattler), the coordination number
//! z = 2N_c/N′ over non-rattlers, the isostatic count N_c^iso = d_f N′ − 2, and the force-balance
//! measure ⟨|Σ_j f_ij|⟩ / ⟨|f_ij|⟩ of Protocol 1.

use super::system::PairContact;
use nalgebra::{UnitQuaternion, Vector3};
use serde::Serialize;

/// Minimum number of contacts of a non-rattler (the paper's rule, d + 1 in 3D).
pub const MIN_CONTACTS: usize = 4;

/// Summary of a contact network.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Network {
    /// Contacts between non-rattlers.
    pub n_contacts: usize,
    /// All contacts (η < 1), rattlers included.
    pub n_contacts_all: usize,
    pub n_rattlers: usize,
    /// z = 2 N_c / N′ (0 if every particle is a rattler).
    pub z: f64,
    /// N_c^iso = d_f N′ − 2 (periodic box).
    pub n_contacts_iso: usize,
    /// `true` for each rattler.
    #[serde(skip)]
    pub rattler: Vec<bool>,
}

/// Builds the network of `n` particles with `dof` degrees of freedom each from their contacts.
pub fn network(n: usize, dof: usize, contacts: &[PairContact]) -> Network {
    let mut rattler = vec![false; n];
    loop {
        let mut count = vec![0usize; n];
        for c in contacts {
            let (i, j) = (c.pair.i as usize, c.pair.j as usize);
            if !rattler[i] && !rattler[j] && i != j {
                count[i] += 1;
                count[j] += 1;
            }
        }
        let mut changed = false;
        for k in 0..n {
            if !rattler[k] && count[k] < MIN_CONTACTS {
                rattler[k] = true;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    let n_contacts = contacts
        .iter()
        .filter(|c| !rattler[c.pair.i as usize] && !rattler[c.pair.j as usize])
        .count();
    let n_rattlers = rattler.iter().filter(|&&r| r).count();
    let np = n - n_rattlers;
    Network {
        n_contacts,
        n_contacts_all: contacts.len(),
        n_rattlers,
        z: if np > 0 {
            2.0 * n_contacts as f64 / np as f64
        } else {
            0.0
        },
        n_contacts_iso: (dof * np).saturating_sub(2),
        rattler,
    }
}

/// Force balance ⟨|Σ_j f_ij|⟩ / ⟨|f_ij|⟩: the mean net generalised force on the particles that
/// have contacts (translational part, and the torque divided by ℓ when rotations count), over the
/// mean contact force. `grad` is the energy gradient with `k` coordinates per particle.
pub fn force_balance(grad: &[f64], k: usize, contacts: &[PairContact]) -> f64 {
    mean_net(grad, k, k, contacts)
}

/// The paper's force balance as written (section 2.2): ⟨|Σ_j f_ij|⟩ / ⟨|f_ij|⟩ over the net
/// forces alone, torques left out. Equal to [`force_balance`] for spheres.
pub fn translational_balance(grad: &[f64], k: usize, contacts: &[PairContact]) -> f64 {
    mean_net(grad, k, 3, contacts)
}

/// Mean norm of the first `parts` of each particle's `k` gradient coordinates over the
/// particles with contacts, over the mean contact force.
fn mean_net(grad: &[f64], k: usize, parts: usize, contacts: &[PairContact]) -> f64 {
    if contacts.is_empty() {
        return 0.0;
    }
    let n = grad.len() / k;
    let mut touched = vec![false; n];
    for c in contacts {
        touched[c.pair.i as usize] = true;
        touched[c.pair.j as usize] = true;
    }
    let (mut net, mut m) = (0.0, 0usize);
    for (i, g) in grad.chunks_exact(k).enumerate() {
        if touched[i] {
            net += g[..parts].iter().map(|x| x * x).sum::<f64>().sqrt();
            m += 1;
        }
    }
    let mean_f = contacts
        .iter()
        .map(|c| c.interaction.force_i.norm())
        .sum::<f64>()
        / contacts.len() as f64;
    (net / m as f64) / mean_f
}

/// Contacts whose two faces are aligned: the body axes of i and j nearest the contact normal are
/// parallel to within `tilt` radians. Aligned faces of superellipsoids with p > 1 make the pair
/// energy a cusp |θ|^q in their relative tilt θ, q = 2p/(2p − 1) < 2 (docs/physics.md), and a
/// minimiser drives θ there to rounding; two random orientations are aligned to 1e-6 rad with
/// probability ~1e-12.
pub fn aligned_faces(orient: &[UnitQuaternion<f64>], contacts: &[PairContact], tilt: f64) -> usize {
    let face = |q: &UnitQuaternion<f64>, n: &Vector3<f64>| {
        let body = q.inverse_transform_vector(n);
        let k = body.iamax();
        q.transform_vector(&Vector3::ith(k, 1.0))
    };
    contacts
        .iter()
        .filter(|c| {
            let (i, j) = (c.pair.i as usize, c.pair.j as usize);
            let (a, b) = (face(&orient[i], &c.normal), face(&orient[j], &c.normal));
            a.cross(&b).norm() < tilt
        })
        .count()
}
