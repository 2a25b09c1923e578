//! The compression's policies: small decisions the phases of [`super::compress`] take, one
//! function each. Why each exists, and what it was measured to do, is in `docs/protocol.md`.

use super::params::Criterion;
use super::search::s_target;
use crate::energy::Network;

/// Searches started again from the last unjammed packing (a bracket that closed on a jammed
/// end outside the window) before the search settles for the closest jammed packing it has.
pub const MAX_RESTARTS: usize = 4;

/// The sphere count certificate: for d_f = 3 (no quartic modes) a rigid network has
/// N_c ≥ N_c^iso = 3N′ − 2, so a balanced sphere state with fewer contacts is a stalled minimum
/// and counts as unjammed. Other shapes may be hypostatic by their quartic modes and pass.
pub fn rigid_by_count(net: &Network, dof: usize) -> bool {
    dof != 3 || net.n_contacts >= net.n_contacts_iso
}

/// A certified sphere network with exactly N_c^iso contacts is the onset network: its unique
/// state of self-stress is positive, so no contact opens before φ_J and the search can stop.
pub fn onset_network_by_count(net: &Network, dof: usize) -> bool {
    dof == 3 && net.n_contacts == net.n_contacts_iso
}

/// Whether the search goes on from the paper's packing (U_tol) towards `onset_u_tol`: for
/// spheres (whose contact network at U_tol carries a few contacts above isostatic), or every
/// shape if asked, unless the packing already has the onset network.
pub fn descends(
    u_tol: f64,
    onset_u_tol: f64,
    dof: usize,
    all_shapes: bool,
    onset_network: bool,
) -> bool {
    u_tol > onset_u_tol && (dof == 3 || all_shapes) && !onset_network
}

/// The s = √(U/N) the next search step aims at: the middle of the target window, except in the
/// sphere descent, which goes down by factors of 100 in U/N at most, because a deep jump lands
/// on marginal, stalled states whose minimisations are the most expensive of all.
pub fn aim(u_target: f64, sphere_descent: bool, lowest_s: f64) -> f64 {
    if sphere_descent {
        s_target(u_target).max(0.1 * lowest_s)
    } else {
        s_target(u_target)
    }
}

/// The bracket is resolved to rounding: narrower than 1e-12 φ.
pub fn bracket_closed(width: f64, phi: f64) -> bool {
    width < 1e-12 * phi
}

/// Whether a closed bracket whose lowest jammed packing has U/N = `lowest_u` starts the search
/// again: its jammed end lies outside the window (that branch unjams discontinuously, or
/// belongs to another history), and fewer than [`MAX_RESTARTS`] restarts were made.
pub fn restarts(lowest_u: f64, u_target: f64, restarts_so_far: usize) -> bool {
    lowest_u >= 2.0 * u_target && restarts_so_far < MAX_RESTARTS
}

/// Whether a walk step from the packing at `c` (the one before at `a`) is one Δφ step of the
/// walk, so that the two can be extrapolated (the walk's predictor).
pub fn one_step_apart(a: f64, c: f64, step: f64) -> bool {
    ((c - a) - step).abs() < 1e-6 * step
}

/// Tilt below which two contacting faces count as aligned ([`crate::energy::aligned_faces`]).
pub const ALIGNED_TILT: f64 = 1e-6;

/// How far above Δ the force balance of a cusp-limited state may stay.
pub const CUSP_BALANCE_FACTOR: f64 = 10.0;

/// Largest relative drop of U over the second half of the rounds of a cusp-limited state.
pub const CUSP_STATIONARY: f64 = 1e-4;

/// Where a minimisation stood after all its rounds, for [`cusp_limited`].
#[derive(Clone, Copy, Debug)]
pub struct RoundsEnd {
    pub u_per_particle: f64,
    /// Relative drop of U over the later half of the rounds.
    pub drop: f64,
    pub balance: f64,
    /// Contacts with aligned faces ([`ALIGNED_TILT`]).
    pub aligned: usize,
}

/// The cusp-limited verdict, for a minimisation that met neither U_tol nor Δ in all its rounds:
/// jammed if the shape has faces (p > 1), U/N stays above U_tol, the energy is stationary (it
/// fell by less than [`CUSP_STATIONARY`] over the later half of the rounds, both minimisers
/// having run), the balance is within [`CUSP_BALANCE_FACTOR`] of Δ, and some contacting faces are
/// aligned, whose |θ|^q cusp (q = 2p/(2p − 1)) bounds the attainable torque balance in double
/// precision. Each condition alone is met by some unjammed or stalled state; an unjammed state
/// sheds its energy, a stalled one far from balance fails the balance bound.
pub fn cusp_limited(p: f64, criterion: &Criterion, end: &RoundsEnd) -> bool {
    p > 1.0
        && end.u_per_particle > criterion.u_tol
        && end.drop < CUSP_STATIONARY
        && end.balance < CUSP_BALANCE_FACTOR * criterion.force_balance_tol
        && end.aligned > 0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn net(n_contacts: usize, n_contacts_iso: usize) -> Network {
        Network {
            n_contacts,
            n_contacts_iso,
            ..Network::default()
        }
    }

    #[test]
    fn sphere_certificates_count_contacts() {
        assert!(!rigid_by_count(&net(1195, 1196), 3));
        assert!(rigid_by_count(&net(1196, 1196), 3));
        assert!(
            rigid_by_count(&net(1500, 2398), 6),
            "quartic modes may stand for contacts"
        );
        assert!(onset_network_by_count(&net(1196, 1196), 3));
        assert!(!onset_network_by_count(&net(1198, 1196), 3));
        assert!(!onset_network_by_count(&net(2398, 2398), 6));
    }

    #[test]
    fn only_spheres_descend_by_default() {
        assert!(descends(1e-10, 1e-16, 3, false, false));
        assert!(
            !descends(1e-10, 1e-16, 3, false, true),
            "already the onset network"
        );
        assert!(!descends(1e-10, 1e-16, 6, false, false));
        assert!(descends(1e-10, 1e-16, 5, true, false));
        assert!(!descends(1e-10, 1e-10, 3, false, false), "no lower target");
    }

    #[test]
    fn the_sphere_descent_steps_down_by_at_most_100_in_energy() {
        let s = 1e-6; // U/N = 1e-12
        assert_eq!(aim(1e-16, true, s), 1e-7);
        assert_eq!(aim(1e-16, false, s), s_target(1e-16));
        assert_eq!(aim(1e-16, true, 1e-8), s_target(1e-16));
    }

    #[test]
    fn restarts_are_bounded_and_only_outside_the_window() {
        assert!(restarts(3e-10, 1e-10, 0));
        assert!(!restarts(1.5e-10, 1e-10, 0));
        assert!(!restarts(3e-10, 1e-10, MAX_RESTARTS));
        assert!(bracket_closed(1e-13, 0.7) && !bracket_closed(1e-11, 0.7));
        assert!(one_step_apart(0.700, 0.701, 1e-3) && !one_step_apart(0.69, 0.701, 1e-3));
    }

    /// The cusp-limited verdict needs every one of its conditions.
    #[test]
    fn cusp_limited_needs_faces_energy_stationarity_balance_and_alignment() {
        let c = Criterion::default();
        let ok = |p, u_per_particle, drop, balance, aligned| {
            let end = RoundsEnd {
                u_per_particle,
                drop,
                balance,
                aligned,
            };
            cusp_limited(p, &c, &end)
        };
        assert!(ok(4.0, 1.5e-10, 1e-5, 4e-4, 12));
        assert!(!ok(1.0, 1.5e-10, 1e-5, 4e-4, 12), "no faces at p = 1");
        assert!(!ok(4.0, 0.5e-10, 1e-5, 4e-4, 12), "below U_tol: unjammed");
        assert!(!ok(4.0, 1.5e-10, 1e-2, 4e-4, 12), "energy still falling");
        assert!(!ok(4.0, 1.5e-10, 1e-5, 2e-3, 12), "far from balance");
        assert!(
            !ok(4.0, 1.5e-10, 1e-5, 4e-4, 0),
            "no aligned faces: no cusp"
        );
    }
}
