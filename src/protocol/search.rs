//! The search for jamming onset in φ, once Protocol 1 has bracketed it between an unjammed and a
//! jammed packing: which packing fraction to minimise at next.
//!
//! Near onset a jammed packing's energy grows quadratically with the compression,
//! U/N ∝ (φ − φ_J)², for every shape (contact forces are harmonic in the overlap; quartic modes
//! change the moduli, not the pressure's linear growth), so s = √(U/N) is close to linear in φ.
//! The target window U_tol < U/N < 2 U_tol is the interval √U_tol < s < √(2 U_tol) of s.
//!
//! - [`SearchMethod::Bisection`]: the midpoint of the bracket, one bit per minimisation.
//! - [`SearchMethod::Secant`] (default): a secant step on s through the two jammed packings
//!   closest to onset, aimed at the middle of the s window, taken only inside the bracket (and
//!   at least `MARGIN` of its width from either end: an unjammed end met just below the target is
//!   a minimisation that crawled there, and another one beside it would crawl too), and
//!   replaced by a bisection step when it falls outside or when three steps have not halved the
//!   bracket (rearrangements make s(φ) non-linear or discontinuous). The bracket therefore
//!   shrinks at least as fast as a bisection every few steps; when s is linear, the first secant
//!   step lands in the window. Both end on the same criterion, so they find packings of the same
//!   kind; the secant needs far fewer minimisations of jammed states (`tests/protocol.rs` compares
//!   them).
//!
//! The bracket also keeps the two jammed packings closest to onset, so that the protocol can
//! start the next minimisation from the configuration extrapolated along the line through them
//! ([`Bracket::predictor`]) rather than from an affine rescaling of the current one. Near onset
//! the jammed packings of one branch lie on that line to first order in φ − φ_J; an affine
//! decompression instead leaves every non-affine displacement to the minimiser, which near onset
//! relaxes slowly (the softest modes' stiffness vanishes with the pressure).

use serde::{Deserialize, Serialize};

/// How the bracket around jamming onset is narrowed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SearchMethod {
    /// Midpoint of the bracket.
    Bisection,
    /// Safeguarded secant on √(U/N) (module docs).
    #[default]
    Secant,
}

/// Least distance of a secant step from either end of the bracket, as a fraction of its width.
const MARGIN: f64 = 0.05;

/// The bracket [lo, hi] around jamming onset and the packings met inside it, the jammed ones
/// with a payload `T` (the protocol's packing).
///
/// "Unjammed" depends on the target: a packing with U/N < U_tol may still be jammed for a smaller
/// target. So every unjammed packing keeps its U/N, and [`Bracket::retarget`] keeps as lower
/// bound only those below the new target. Without one, the search steps down from `hi` by
/// doubling steps (or by the secant, if it steps down less) until it finds one.
#[derive(Clone, Debug)]
pub struct Bracket<T> {
    method: SearchMethod,
    /// The current energy target per particle.
    u_tol: f64,
    /// Unjammed packings (φ, U/N).
    unjammed: Vec<(f64, f64)>,
    /// The highest unjammed φ below the current target, if any.
    lo: Option<f64>,
    /// The lowest jammed φ.
    hi: f64,
    /// Jammed packings (φ, s = √(U/N), payload), at most two, lowest φ first.
    jammed: Vec<(f64, f64, T)>,
    /// Bracket widths before the last steps, newest last (the safeguard's memory).
    widths: Vec<f64>,
    /// The step down from `hi` while there is no lower bound; doubles after every jammed step.
    down: f64,
}

impl<T> Bracket<T> {
    /// The bracket for target `u_tol` between an unjammed packing at `lo` (U/N = `u_lo` below
    /// the target) and a jammed one at `hi` with s = √(U/N) = `s_hi`.
    pub fn new(
        method: SearchMethod,
        u_tol: f64,
        (lo, u_lo): (f64, f64),
        (hi, s_hi): (f64, f64),
        state: T,
    ) -> Bracket<T> {
        let mut b = Bracket {
            method,
            u_tol,
            unjammed: vec![(lo, u_lo)],
            lo: None,
            hi,
            jammed: vec![(hi, s_hi, state)],
            widths: vec![],
            down: hi - lo,
        };
        b.retarget(u_tol);
        b
    }

    /// Changes the energy target: only unjammed packings below it bound onset from below.
    pub fn retarget(&mut self, u_tol: f64) {
        self.u_tol = u_tol;
        self.lo = self
            .unjammed
            .iter()
            .filter(|(phi, u)| *u < u_tol && *phi < self.hi)
            .map(|(phi, _)| *phi)
            .reduce(f64::max);
        self.widths.clear();
    }

    /// hi − lo (infinite without a lower bound).
    pub fn width(&self) -> f64 {
        self.lo.map_or(f64::INFINITY, |lo| self.hi - lo)
    }

    /// Records a jammed packing at φ with s = √(U/N).
    pub fn record_jammed(&mut self, phi: f64, s: f64, state: T) {
        self.widths.push(self.width());
        if self.lo.is_none() && phi < self.hi {
            self.down *= 2.0;
        }
        self.hi = self.hi.min(phi);
        // keep the two jammed packings lowest in φ (closest to onset)
        let at = self.jammed.partition_point(|j| j.0 <= phi);
        self.jammed.insert(at, (phi, s, state));
        self.jammed.truncate(2);
    }

    /// Records an unjammed packing at φ with energy U/N = `u` (below the current target).
    pub fn record_unjammed(&mut self, phi: f64, u: f64) {
        self.widths.push(self.width());
        self.unjammed.push((phi, u));
        if u < self.u_tol && phi < self.hi {
            self.lo = Some(self.lo.map_or(phi, |lo| lo.max(phi)));
        }
    }

    /// The jammed packing lowest in φ (closest to onset from above).
    pub fn lowest_jammed(&self) -> &T {
        &self.jammed[0].2
    }

    /// s = √(U/N) of the jammed packing lowest in φ.
    pub fn lowest_s(&self) -> f64 {
        self.jammed[0].1
    }

    /// The two jammed packings closest to onset and the fraction t of the way from the first
    /// (lowest φ) to the second at which φ lies, if |t| ≤ 2 (a short extrapolation).
    pub fn predictor(&self, phi: f64) -> Option<(&T, &T, f64)> {
        let [(p0, _, a), (p1, _, b)] = self.jammed.as_slice() else {
            return None;
        };
        let t = (phi - p0) / (p1 - p0);
        (t.is_finite() && t.abs() <= 2.0).then_some((a, b, t))
    }

    /// The next φ to minimise at, aiming at s = `s_target`; always strictly inside the bracket.
    pub fn next(&self, s_target: f64) -> f64 {
        let secant = (self.method == SearchMethod::Secant)
            .then(|| self.secant(s_target))
            .flatten();
        match self.lo {
            None => {
                let floor = self.hi - self.down;
                secant.filter(|&phi| phi > floor).unwrap_or(floor)
            }
            Some(lo) => {
                let mid = 0.5 * (lo + self.hi);
                if self.stagnant() {
                    return mid;
                }
                // a secant step lands at least MARGIN of the width inside the bracket: onset
                // within a hair of the unjammed end means that end crawled to just below the
                // target, and a second minimisation there would only do the same
                let m = MARGIN * (self.hi - lo);
                secant
                    .filter(|&phi| phi > lo)
                    .map_or(mid, |phi| phi.clamp(lo + m, self.hi - m))
            }
        }
    }

    /// True when the last three steps have not halved the bracket.
    fn stagnant(&self) -> bool {
        let k = self.widths.len();
        k >= 3 && self.width() > 0.5 * self.widths[k - 3]
    }

    /// The secant estimate through the two lowest jammed packings, if it lies below `hi`.
    fn secant(&self, s_target: f64) -> Option<f64> {
        let [(p0, s0, _), (p1, s1, _)] = self.jammed.as_slice() else {
            return None;
        };
        let slope = (s1 - s0) / (p1 - p0);
        if !(slope.is_finite() && slope > 0.0) {
            return None;
        }
        let phi = p0 - (s0 - s_target) / slope;
        (phi < self.hi).then_some(phi)
    }
}

/// The middle of the window U_tol < U/N < 2 U_tol in s = √(U/N): √U_tol (1 + √2)/2.
pub fn s_target(u_tol: f64) -> f64 {
    u_tol.sqrt() * 0.5 * (1.0 + std::f64::consts::SQRT_2)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs a search against a model s(φ) (zero below onset) until U/N lands in the window;
    /// returns the number of minimisations and the final φ.
    fn run(method: SearchMethod, s_of: impl Fn(f64) -> f64, lo: f64, hi: f64) -> (usize, f64) {
        let u_tol = 1e-10;
        let st = s_target(u_tol);
        let mut b = Bracket::new(method, u_tol, (lo, 0.0), (hi, s_of(hi)), ());
        for k in 1..200 {
            let phi = b.next(st);
            assert!(
                phi > b.lo.unwrap() && phi < b.hi,
                "step {k} left the bracket"
            );
            let s = s_of(phi);
            let u = s * s;
            if u > u_tol && u < 2.0 * u_tol {
                return (k, phi);
            }
            // unjammed below U_tol, jammed above
            if u >= u_tol {
                b.record_jammed(phi, s, ());
            } else {
                b.record_unjammed(phi, u);
            }
        }
        panic!("no convergence");
    }

    /// With s linear in φ the secant lands in the window on the step after its second jammed
    /// packing; bisection needs about log2(width / window) ≈ 7 steps for this bracket (width
    /// 1e-3, window in φ ≈ 0.41 √U_tol / 0.6 ≈ 7e-6), give or take one by where the window falls.
    #[test]
    fn secant_beats_bisection_on_linear_s() {
        let phi_j = 0.7105;
        let s = |phi: f64| (0.6 * (phi - phi_j)).max(0.0);
        let (ks, phi) = run(SearchMethod::Secant, s, 0.7101, 0.7111);
        let (kb, _) = run(SearchMethod::Bisection, s, 0.7101, 0.7111);
        assert!(ks <= 3, "secant took {ks} steps");
        assert!(kb >= 2 * ks, "bisection took {kb} steps, secant {ks}");
        assert!(phi > phi_j);
    }

    /// A kinked, curved s (a rearrangement at 0.7107 halves the slope and adds an offset) still
    /// converges: the safeguard falls back to bisection, so no worse than a few times bisection.
    #[test]
    fn secant_survives_a_kink() {
        let phi_j = 0.7103;
        let s = |phi: f64| {
            if phi < phi_j {
                0.0
            } else if phi < 0.7107 {
                3.0 * (phi - phi_j).powf(1.3)
            } else {
                0.1 + 0.2 * (phi - 0.7107)
            }
        };
        let (ks, phi) = run(SearchMethod::Secant, s, 0.7095, 0.7115);
        let (kb, _) = run(SearchMethod::Bisection, s, 0.7095, 0.7115);
        assert!(ks <= 2 * kb, "secant {ks} vs bisection {kb}");
        assert!(phi > phi_j);
    }

    /// A packing unjammed for U_tol may be jammed for a smaller target: after retargeting, the
    /// bracket has no lower bound until it meets a packing below the new target, and it steps
    /// down from hi by doubling steps to find one.
    #[test]
    fn secant_steps_keep_a_margin_from_the_ends() {
        // s linear, reaching the target 1e-7 above the unjammed end at 0.7092: the secant aims
        // at the end, the step lands MARGIN inside
        let st = s_target(1e-10);
        let s = |phi: f64| st + 1.1 * (phi - 0.7092001);
        let mut b = Bracket::new(
            SearchMethod::Secant,
            1e-10,
            (0.7092, 9.99e-11),
            (0.7095, s(0.7095)),
            (),
        );
        b.record_jammed(0.7094, s(0.7094), ());
        let w = b.width();
        let next = b.next(st);
        assert!((next - (0.7092 + MARGIN * w)).abs() < 1e-12, "{next}");
    }

    #[test]
    fn retargeting_drops_lower_bounds_above_the_new_target() {
        let mut b = Bracket::new(SearchMethod::Secant, 1e-10, (0.60, 5e-11), (0.61, 1e-5), ());
        assert!((b.width() - 0.01).abs() < 1e-12);
        b.retarget(1e-16);
        assert_eq!(b.width(), f64::INFINITY);
        let first = b.next(s_target(1e-16));
        assert!((first - 0.60).abs() < 1e-12, "{first}");
        // a flat s (no secant) keeps stepping down, twice as far
        b.record_jammed(first, 1e-5, ());
        assert!((b.next(s_target(1e-16)) - 0.58).abs() < 1e-12);
        b.record_unjammed(0.58, 0.0);
        assert!((b.width() - 0.02).abs() < 1e-12);
    }

    #[test]
    fn target_is_inside_the_window() {
        let st = s_target(1e-10);
        assert!(st * st > 1e-10 && st * st < 2e-10);
    }
}
