//! Gaussian curvature at the contacts (Appendix C, Fig. 14): for each contact the curvature of
//! both particles' surfaces where they touch, scaled as K_G = K̄_G (abc)^{2/3} (dimensionless;
//! 1 for a sphere), two values per contact.
//!
//! Particle i touches j where its outward normal is −n (n points from j toward i), particle j
//! where its outward normal is +n; the curvature is that of the unscaled surface at that normal
//! (the tangency point of the pair scaled by η ≈ 1 has the same normal).

use crate::energy::PairContact;
use crate::geometry::{gaussian_curvature_at_normal, scaled_curvature, Shape};
use nalgebra::UnitQuaternion;
use serde::Serialize;

/// Scaled curvatures at one contact; `None` where the curvature is infinite to double precision
/// (p < 1 on an edge or tip).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct ContactCurvature {
    pub i: usize,
    pub j: usize,
    pub k_i: Option<f64>,
    pub k_j: Option<f64>,
}

/// K_G of both particles at each contact. `orient` indexed as the contacts' particles.
pub fn contact_curvatures(
    shape: &Shape,
    orient: &[UnitQuaternion<f64>],
    contacts: &[PairContact],
) -> Vec<ContactCurvature> {
    contacts
        .iter()
        .map(|c| {
            let (i, j) = (c.pair.i as usize, c.pair.j as usize);
            let body = |p: usize, n: nalgebra::Vector3<f64>| {
                let nb = orient[p].inverse_transform_vector(&n);
                gaussian_curvature_at_normal(shape, &nb).map(|k| scaled_curvature(shape, k))
            };
            ContactCurvature {
                i,
                j,
                k_i: body(i, -c.normal),
                k_j: body(j, c.normal),
            }
        })
        .collect()
}

/// Summary of a sample of values.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Stats {
    pub count: usize,
    /// Values that were infinite (ridges, tips), not included in the statistics.
    pub infinite: usize,
    pub mean: f64,
    pub min: f64,
    pub q10: f64,
    pub median: f64,
    pub q90: f64,
    pub max: f64,
}

impl Stats {
    /// Statistics of the finite values; quantiles by nearest rank.
    pub fn of(values: impl IntoIterator<Item = Option<f64>>) -> Stats {
        let mut infinite = 0;
        let mut v: Vec<f64> = vec![];
        for x in values {
            match x {
                Some(x) if x.is_finite() => v.push(x),
                _ => infinite += 1,
            }
        }
        if v.is_empty() {
            return Stats {
                infinite,
                ..Stats::default()
            };
        }
        v.sort_by(f64::total_cmp);
        let q = |f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
        Stats {
            count: v.len(),
            infinite,
            mean: v.iter().sum::<f64>() / v.len() as f64,
            min: v[0],
            q10: q(0.1),
            median: q(0.5),
            q90: q(0.9),
            max: v[v.len() - 1],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::{contact, SolverSettings};
    use crate::energy::interaction;
    use crate::geometry::Pose;
    use nalgebra::Vector3;

    fn pair(
        shape: &Shape,
        qi: UnitQuaternion<f64>,
        qj: UnitQuaternion<f64>,
        r: Vector3<f64>,
    ) -> PairContact {
        let pi = Pose::new(r, qi);
        let pj = Pose::new(Vector3::zeros(), qj);
        let c = contact(shape, &pi, shape, &pj, &SolverSettings::default(), None).unwrap();
        assert!(c.eta < 1.0, "test pair must overlap");
        PairContact {
            pair: crate::contact::broad_phase::PairImage {
                i: 0,
                j: 1,
                shift: [0; 3],
            },
            eta: c.eta,
            r,
            interaction: interaction(&c, &pi.center, &pj.center),
            point: c.point,
            normal: c.normal,
        }
    }

    #[test]
    fn sphere_contacts_have_unit_scaled_curvature() {
        let s = Shape::sphere(1.3).unwrap();
        let q = [UnitQuaternion::identity(); 2];
        let c = pair(&s, q[0], q[1], Vector3::new(1.2, 1.5, -0.9));
        let k = contact_curvatures(&s, &q, &[c]);
        // K = 1/R², (abc)^{2/3} = R²
        assert!((k[0].k_i.unwrap() - 1.0).abs() < 1e-12);
        assert!((k[0].k_j.unwrap() - 1.0).abs() < 1e-12);
    }

    /// Ellipsoid closed form K = 1/(a²b²c² (x²/a⁴ + y²/b⁴ + z²/c⁴)²) at the point of each
    /// particle's surface (body frame) where the pair touches: the scaled tangency point X*/η
    /// relative to each centre lies on the unscaled surface.
    #[test]
    fn ellipsoid_contacts_match_closed_form() {
        let (a, b, c) = (0.7, 1.0, 1.9);
        let s = Shape::new(1.0, [a, b, c]).unwrap();
        let q = [
            UnitQuaternion::from_scaled_axis(Vector3::new(0.3, 0.5, -0.2)),
            UnitQuaternion::from_scaled_axis(Vector3::new(-1.1, 0.2, 0.7)),
        ];
        let r = Vector3::new(1.1, 0.8, 1.3);
        let pc = pair(&s, q[0], q[1], r);
        let k = contact_curvatures(&s, &q, &[pc]);
        let exact = |x: Vector3<f64>| {
            1.0 / (a
                * a
                * b
                * b
                * c
                * c
                * (x.x.powi(2) / a.powi(4) + x.y.powi(2) / b.powi(4) + x.z.powi(2) / c.powi(4))
                    .powi(2))
        };
        let scale = (a * b * c).powf(2.0 / 3.0);
        let xi = q[0].inverse_transform_vector(&((pc.point - r) / pc.eta));
        let xj = q[1].inverse_transform_vector(&(pc.point / pc.eta));
        assert!((s.f(&xi) - 1.0).abs() < 1e-9 && (s.f(&xj) - 1.0).abs() < 1e-9);
        let (ki, kj) = (k[0].k_i.unwrap(), k[0].k_j.unwrap());
        assert!(
            (ki - exact(xi) * scale).abs() < 1e-8 * ki,
            "{ki} vs {}",
            exact(xi) * scale
        );
        assert!(
            (kj - exact(xj) * scale).abs() < 1e-8 * kj,
            "{kj} vs {}",
            exact(xj) * scale
        );
        assert!((ki - kj).abs() > 1e-3, "the two sides differ for this pose");
    }

    #[test]
    fn stats_quantiles() {
        let s = Stats::of((1..=11).map(|x| Some(x as f64)).chain([None]));
        assert_eq!((s.count, s.infinite), (11, 1));
        assert_eq!((s.min, s.median, s.max, s.mean), (1.0, 6.0, 11.0, 6.0));
    }
}
