//! Two spheres: η = |r| / (R_i + R_j), n = r̂, tangency point on the centre line.

use super::pair::PairFrame;
use super::{Contact, ContactError, Diagnostics, Method};
use nalgebra::Vector3;

/// The closed form for radii `ri`, `rj` and separation r = r_i − r_j (|r| > 0); the point is
/// relative to j's centre.
#[inline]
fn closed_form(ri: f64, rj: f64, r: &Vector3<f64>) -> Contact {
    let d = r.norm();
    let eta = d / (ri + rj);
    let normal = r / d;
    Contact {
        eta,
        point: normal * (rj * eta),
        normal,
        r_dot_n: d,
        lambda: ri / (ri + rj),
        diagnostics: Diagnostics {
            method: Method::Sphere,
            iterations: 0,
            gap: 0.0,
            tolerance: 0.0,
            fallbacks: 0,
        },
    }
}

/// Two spheres of radii `ri`, `rj` at lab centres `ci`, `cj`, straight in the lab frame.
#[inline]
pub(crate) fn solve_lab(
    ri: f64,
    ci: &Vector3<f64>,
    rj: f64,
    cj: &Vector3<f64>,
) -> Result<Contact, ContactError> {
    let r = ci - cj;
    let d = r.norm();
    if !d.is_finite() {
        return Err(super::unrepresentable(&r));
    }
    if d <= 1e-14 * (ri + rj) {
        return Err(ContactError::CoincidentCentres);
    }
    let mut c = closed_form(ri, rj, &r);
    c.point += cj;
    Ok(c)
}

/// Two spheres in the pair frame (centres checked by the caller).
pub(crate) fn solve(frame: &PairFrame) -> Contact {
    closed_form(frame.shape_i.axes().x, frame.shape_j.axes().x, &frame.r)
}
