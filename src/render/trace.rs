//! Where a camera ray first meets one posed superellipsoid, and the surface normal there.
//!
//! The ray is x(t) = o + t d in the particle's body frame. For p = 1 the hit is the smaller root
//! of a quadratic (exact). For p ≠ 1 the ray is first clipped to the body's bounding box, then
//! Newton's method runs on g(t) = G(x(t)) − 1, where G = f^{1/(2p)} is the gauge (a norm for
//! p ≥ 1/2, so g is convex along any line). From a start left of the first root with g > 0,
//! Newton's iterates on a convex function increase monotonically and never cross the root; a
//! slope g′ ≥ 0 while g > 0 proves the ray misses. Using the gauge rather than f itself keeps g
//! nearly linear along the ray even at p = 4, where f grows like t⁸.

use nalgebra::Vector3;

/// Newton stops when the gauge is within this of 1: a relative position error of 1e-9 of the
/// particle's size, far below a pixel at any image size this renders.
const GAUGE_TOL: f64 = 1e-9;
/// Newton's iteration cap. Only grazing rays (g′ → 0 at a double root) come near it.
const MAX_NEWTON: usize = 60;
/// A grazing ray that has not converged by the cap counts as a hit when the gauge is this close
/// to 1 (within 1e-4 of the size, far below a pixel), else as a miss; either way it is counted.
const GRAZE_TOL: f64 = 1e-4;

/// One superellipsoid in a form the tracer evaluates quickly.
#[derive(Clone, Copy, Debug)]
pub struct Body {
    /// Exponent 2p of the implicit function f = Σ |x_k / a_k|^{2p}.
    pub two_p: f64,
    /// Semi-axes a, b, c.
    pub axes: Vector3<f64>,
    pub inv_axes: Vector3<f64>,
}

/// Result of one ray test.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Hit {
    /// The surface at parameter t.
    Surface(f64),
    /// The ray is inside the body at the clip start `t`: the visible point is the cut face.
    Cut(f64),
    Miss,
}

/// Counts of ray tests, for the render statistics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TraceCounts {
    /// Ray–particle tests that reached the exact test (after the bounding-sphere and depth culls).
    pub tests: u64,
    /// Newton iterations over all tests.
    pub newton_steps: u64,
    /// Grazing rays that reached the iteration cap.
    pub unconverged: u64,
}

impl Body {
    pub fn new(p: f64, axes: [f64; 3]) -> Body {
        let axes = Vector3::from(axes);
        Body {
            two_p: 2.0 * p,
            axes,
            inv_axes: axes.map(|a| 1.0 / a),
        }
    }

    fn is_ellipsoid(&self) -> bool {
        self.two_p == 2.0
    }

    /// Gauge G(x) and its directional derivative along `d` at x (body frame).
    #[inline]
    fn gauge_slope(&self, x: &Vector3<f64>, d: &Vector3<f64>) -> (f64, f64) {
        let mut f = 0.0;
        let mut df = 0.0; // Σ |u_k|^{2p−1} sign(u_k) d_k / a_k = (d · ∇f) / (2p)
        for k in 0..3 {
            let u = x[k] * self.inv_axes[k];
            let t = u.abs();
            if t > 0.0 {
                let w = t.powf(self.two_p);
                f += w;
                df += w / u * d[k] * self.inv_axes[k];
            }
        }
        if f <= 0.0 {
            return (0.0, 0.0);
        }
        let g = f.powf(1.0 / self.two_p);
        (g, g * df / f)
    }

    /// The gauge G(x).
    #[inline]
    fn gauge(&self, x: &Vector3<f64>) -> f64 {
        let f: f64 = (0..3)
            .map(|k| (x[k] * self.inv_axes[k]).abs().powf(self.two_p))
            .sum();
        f.powf(1.0 / self.two_p)
    }

    /// Outward normal (unnormalised) at body point x: the direction of ∇f.
    pub fn normal(&self, x: &Vector3<f64>) -> Vector3<f64> {
        Vector3::from_fn(|k, _| {
            let u = x[k] * self.inv_axes[k];
            if u == 0.0 {
                0.0
            } else {
                u.signum() * u.abs().powf(self.two_p - 1.0) * self.inv_axes[k]
            }
        })
    }

    /// The parameter range in which the ray is inside the body's bounding box (or, for an
    /// ellipsoid, the body itself), if any.
    fn span(&self, o: &Vector3<f64>, d: &Vector3<f64>) -> Option<(f64, f64, bool)> {
        if self.is_ellipsoid() {
            let u = o.component_mul(&self.inv_axes);
            let v = d.component_mul(&self.inv_axes);
            let a = v.norm_squared();
            let b = u.dot(&v);
            let c = u.norm_squared() - 1.0;
            let disc = b * b - a * c;
            if disc <= 0.0 {
                return None;
            }
            let s = disc.sqrt();
            // The stable form of the two roots.
            let q = -(b + b.signum() * s);
            let (r0, r1) = (q / a, c / q);
            return Some((r0.min(r1), r0.max(r1), true));
        }
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        for k in 0..3 {
            let a = self.axes[k];
            if d[k].abs() < 1e-300 {
                if o[k].abs() > a {
                    return None;
                }
                continue;
            }
            let (t0, t1) = ((-a - o[k]) / d[k], (a - o[k]) / d[k]);
            lo = lo.max(t0.min(t1));
            hi = hi.min(t0.max(t1));
        }
        (lo < hi).then_some((lo, hi, false))
    }

    /// The first point of the ray o + t d (body frame, |d| = 1) on the body with t in
    /// [t_min, t_max], or the cut face at t_min when the ray starts inside the body there.
    pub fn trace(
        &self,
        o: &Vector3<f64>,
        d: &Vector3<f64>,
        t_min: f64,
        t_max: f64,
        counts: &mut TraceCounts,
    ) -> Hit {
        let Some((lo, hi, exact)) = self.span(o, d) else {
            return Hit::Miss;
        };
        if lo > t_max || hi < t_min {
            return Hit::Miss;
        }
        counts.tests += 1;
        if exact {
            // [lo, hi] is the body itself.
            return if lo >= t_min {
                Hit::Surface(lo)
            } else {
                Hit::Cut(t_min)
            };
        }
        let mut t = lo.max(t_min);
        let x = o + t * d;
        if t > lo && self.gauge(&x) <= 1.0 {
            return Hit::Cut(t);
        }
        let end = hi.min(t_max);
        for _ in 0..MAX_NEWTON {
            counts.newton_steps += 1;
            let (g, slope) = self.gauge_slope(&(o + t * d), d);
            let r = g - 1.0;
            if r <= GAUGE_TOL {
                return Hit::Surface(t);
            }
            if slope >= 0.0 {
                return Hit::Miss;
            }
            t -= r / slope;
            if t > end {
                return Hit::Miss;
            }
        }
        counts.unconverged += 1;
        if self.gauge(&(o + t * d)) - 1.0 <= GRAZE_TOL {
            Hit::Surface(t)
        } else {
            Hit::Miss
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn counts() -> TraceCounts {
        TraceCounts::default()
    }

    #[test]
    fn sphere_hit_is_exact() {
        let b = Body::new(1.0, [2.0, 2.0, 2.0]);
        let o = Vector3::new(1.0, 0.0, -10.0);
        let d = Vector3::z();
        // x² + z² = 4 at x = 1: z = −√3, t = 10 − √3.
        let Hit::Surface(t) = b.trace(&o, &d, f64::NEG_INFINITY, f64::INFINITY, &mut counts())
        else {
            panic!("missed");
        };
        assert!((t - (10.0 - 3f64.sqrt())).abs() < 1e-12);
        assert_eq!(
            b.trace(&Vector3::new(2.1, 0.0, -10.0), &d, -1e9, 1e9, &mut counts()),
            Hit::Miss
        );
    }

    #[test]
    fn superball_hits_lie_on_the_surface_and_agree_with_a_fine_scan() {
        for p in [0.6, 0.75, 1.5, 2.5, 4.0] {
            let b = Body::new(p, [1.0, 0.7, 1.6]);
            let d = Vector3::new(0.3, -0.5, 0.8).normalize();
            for (i, off) in [[0.0, 0.0], [0.31, -0.2], [0.55, 0.4], [0.9, 0.0]]
                .iter()
                .enumerate()
            {
                let e1 = d.cross(&Vector3::x()).normalize();
                let e2 = d.cross(&e1);
                let o = e1 * off[0] + e2 * off[1] - 5.0 * d;
                let hit = b.trace(&o, &d, f64::NEG_INFINITY, f64::INFINITY, &mut counts());
                // Brute force: the first t on a 1e-6 grid with G ≤ 1.
                let mut first = None;
                let mut t = 0.0;
                while t < 10.0 {
                    if b.gauge(&(o + t * d)) <= 1.0 {
                        first = Some(t);
                        break;
                    }
                    t += 1e-5;
                }
                match (hit, first) {
                    (Hit::Surface(t), Some(s)) => {
                        assert!((t - s).abs() < 2e-5, "p {p} ray {i}: newton {t}, scan {s}");
                        assert!((b.gauge(&(o + t * d)) - 1.0).abs() < 1e-8);
                    }
                    (Hit::Miss, None) => {}
                    other => panic!("p {p} ray {i}: {other:?}"),
                }
            }
        }
    }

    #[test]
    fn a_ray_starting_inside_sees_the_cut_face() {
        let b = Body::new(2.0, [1.0, 1.0, 1.0]);
        let o = Vector3::new(0.2, 0.1, -5.0);
        let d = Vector3::z();
        assert_eq!(b.trace(&o, &d, 5.0, 9.0, &mut counts()), Hit::Cut(5.0));
        // Clipped beyond the body: nothing.
        assert_eq!(b.trace(&o, &d, 6.5, 9.0, &mut counts()), Hit::Miss);
        // Clipped before the body reaches the surface at t = 4 + (1 − 0.2⁴ − 0.1⁴)^{1/4}.
        let Hit::Surface(t) = b.trace(&o, &d, 0.0, 9.0, &mut counts()) else {
            panic!()
        };
        let z = (1.0f64 - 0.2f64.powi(4) - 0.1f64.powi(4)).powf(0.25);
        assert!((t - (5.0 - z)).abs() < 1e-9, "{t}");
    }

    #[test]
    fn normals_point_along_the_gradient() {
        let b = Body::new(1.0, [1.0, 2.0, 3.0]);
        let n = b.normal(&Vector3::new(0.5, 1.0, 0.0));
        // ∇(x² + y²/4 + z²/9) = (1, 0.5, 0): direction (1, 0.5, 0) as given by u/a.
        assert!((n.normalize() - Vector3::new(1.0, 0.5, 0.0).normalize()).norm() < 1e-12);
    }
}
