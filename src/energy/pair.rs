//! Pair energy U_ij = (ε/2)(1 − η²)² for η < 1 (ε = 1), and its exact gradient.
//!
//! With ∂η/∂r_i = η n/(r_ij·n) and ∂η/∂θ_i = η (l_i × n)/(r_ij·n) (envelope theorem on the
//! support form of η), the force and torque on i are
//!   F_i = 2η²(1 − η²) n/(r_ij·n),   τ_i = l_i × F_i,   l_i = X* − r_i,
//! and F_j = −F_i, τ_j = l_j × F_j. The paper's eq. (3) has η where this has η² (physics.md):
//! it is the gradient only to first order in 1 − η.

use crate::contact::Contact;
use nalgebra::Vector3;
use serde::Serialize;

/// Energy and generalised forces of one pair. Torques are −∂U/∂θ for rotations about lab axes
/// through each particle's centre.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Interaction {
    pub energy: f64,
    pub force_i: Vector3<f64>,
    pub torque_i: Vector3<f64>,
    pub force_j: Vector3<f64>,
    pub torque_j: Vector3<f64>,
}

/// U, F, τ of a solved contact between particles centred at `center_i` and `center_j`
/// (the same centres the contact was solved for).
pub fn interaction(c: &Contact, center_i: &Vector3<f64>, center_j: &Vector3<f64>) -> Interaction {
    let mut it = central_interaction(c);
    it.torque_i = (c.point - center_i).cross(&it.force_i);
    it.torque_j = (c.point - center_j).cross(&it.force_j);
    it
}

/// u′(η) and u″(η) of the pair energy u = ½(1 − η²)² (η < 1): −2η(1 − η²) and 6η² − 2.
#[inline]
pub fn energy_derivatives(eta: f64) -> (f64, f64) {
    let e2 = eta * eta;
    (-2.0 * eta * (1.0 - e2), 6.0 * e2 - 2.0)
}

/// U and F of a solved contact whose point lies on the line of centres along n (two spheres),
/// where both torques vanish exactly: l_i and l_j are parallel to F.
pub fn central_interaction(c: &Contact) -> Interaction {
    let z = Vector3::zeros();
    if c.eta >= 1.0 {
        return Interaction {
            energy: 0.0,
            force_i: z,
            torque_i: z,
            force_j: z,
            torque_j: z,
        };
    }
    let e2 = c.eta * c.eta;
    let zeta = 1.0 - e2;
    let force_i = c.normal * (2.0 * e2 * zeta / c.r_dot_n);
    Interaction {
        energy: 0.5 * zeta * zeta,
        force_i,
        torque_i: z,
        force_j: -force_i,
        torque_j: z,
    }
}
