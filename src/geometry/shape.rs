//! The superellipsoid shape: |x/a|^{2p} + |y/b|^{2p} + |z/c|^{2p} ≤ 1 in its body frame (eq. 1).
//!
//! `Shape` holds (p, a, b, c) with a, b, c the semi-axes along body x, y, z (any order), validated
//! against the range the contact solvers are tested on. It provides the closed-form volume, the
//! surface area by quadrature, the paper's shape descriptors (𝒜 eq. 2, β, d_f), the implicit
//! function f with its gradient and (diagonal) Hessian, and the support function
//! h(n) = ‖D n‖_q, q = 2p/(2p − 1), with its gradient (the support point) and Hessian.

use super::power::{Anchor, AnchoredRoot, Power, Root, SeriesPower};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use std::cell::Cell;
use std::f64::consts::PI;

/// Smallest supported p. The stability sweep (`superjam contact-stability`) converges on every
/// case for p ∈ [0.6, 4] and aspect ratios up to 20; at p = 0.52–0.55 tip-to-tip contacts start
/// to fail (loudly), the tips being too sharp for the normal to be determined.
pub const P_MIN: f64 = 0.6;
/// Largest supported p (the sweep also converges at p = 5–8 except for rare face-to-face cases).
pub const P_MAX: f64 = 4.0;
/// Largest supported ratio of longest to shortest semi-axis of one particle. The sweep covers
/// aspect ratios to 20; the paper's 𝒜 ≤ 0.35 needs prolate w ≈ 7.3 and oblate w ≈ 0.22.
pub const ASPECT_MAX: f64 = 20.0;

/// Supported magnitudes of a semi-axis: volumes (up to 1e300) and the squared and fourth-power
/// lengths inside the contact solvers stay within f64's range of about 1e±308.
pub const AXIS_MIN: f64 = 1e-75;
pub const AXIS_MAX: f64 = 1e75;

/// Why a shape was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ShapeError {
    #[error("shape parameter p = {0} is not a finite number")]
    NonFiniteP(f64),
    #[error("shape parameter p = {p} is outside the supported range [{min}, {max}]")]
    POutOfRange { p: f64, min: f64, max: f64 },
    #[error("semi-axes {0:?} must be finite and positive")]
    BadAxes([f64; 3]),
    #[error(
        "semi-axes {axes:?} lie outside the supported magnitudes [{min:e}, {max:e}], where \
         volumes and areas (cubes and squares of lengths) stay representable"
    )]
    AxisMagnitude { axes: [f64; 3], min: f64, max: f64 },
    #[error(
        "aspect ratio {ratio:.4} (longest/shortest semi-axis) exceeds the supported maximum {max}"
    )]
    AspectOutOfRange { ratio: f64, max: f64 },
    #[error("paper parameters need 0 < w1 ≤ 1 ≤ w2 (a ≤ b ≤ c), got w1 = {w1}, w2 = {w2}")]
    BadPaperParameters { w1: f64, w2: f64 },
}

/// A validated superellipsoid. Immutable; cheap to copy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shape {
    p: f64,
    axes: Vector3<f64>,
    inv_axes: Vector3<f64>,
    /// t^{2p}: the implicit function's exponent.
    pow_f: SeriesPower,
    /// t^{2p−2} for p > 1 (the Hessian's exponent; f's derivatives then need no division).
    pow_f2: Option<Power>,
    /// t^q: the support function's exponent, q = 2p/(2p − 1).
    pow_h: SeriesPower,
    /// t^{1/(2p)}, for the gauge.
    root_f: Root,
    /// t^{1/q}, for the support function.
    root_h: Root,
    /// t^{1/p}, for the squared gauge ψ = f^{1/p} of the contact solvers.
    root_psi: Power,
    /// Cached `bounding_radius()`.
    radius: f64,
}

/// Serialised form of a shape, as in the CLI and files: `{"p": 1.5, "axes": [a, b, c]}`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShapeSpec {
    pub p: f64,
    pub axes: [f64; 3],
}

impl TryFrom<ShapeSpec> for Shape {
    type Error = ShapeError;
    fn try_from(s: ShapeSpec) -> Result<Shape, ShapeError> {
        Shape::new(s.p, s.axes)
    }
}

impl From<Shape> for ShapeSpec {
    fn from(s: Shape) -> ShapeSpec {
        ShapeSpec {
            p: s.p,
            axes: s.axes.into(),
        }
    }
}

impl Shape {
    /// A shape from p and semi-axes [a, b, c] along body x, y, z.
    pub fn new(p: f64, axes: [f64; 3]) -> Result<Shape, ShapeError> {
        if !p.is_finite() {
            return Err(ShapeError::NonFiniteP(p));
        }
        if !(P_MIN..=P_MAX).contains(&p) {
            return Err(ShapeError::POutOfRange {
                p,
                min: P_MIN,
                max: P_MAX,
            });
        }
        if axes.iter().any(|&x| !(x.is_finite() && x > 0.0)) {
            return Err(ShapeError::BadAxes(axes));
        }
        let (lo, hi) = axes
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(l, h), &x| (l.min(x), h.max(x)));
        if lo < AXIS_MIN || hi > AXIS_MAX {
            return Err(ShapeError::AxisMagnitude {
                axes,
                min: AXIS_MIN,
                max: AXIS_MAX,
            });
        }
        let ratio = hi / lo;
        if ratio > ASPECT_MAX * (1.0 + 1e-12) {
            return Err(ShapeError::AspectOutOfRange {
                ratio,
                max: ASPECT_MAX,
            });
        }
        let axes = Vector3::from(axes);
        Ok(Shape {
            p,
            axes,
            inv_axes: axes.map(|x| 1.0 / x),
            pow_f: SeriesPower::new(Power::new(2.0 * p)),
            pow_f2: (p > 1.0).then(|| Power::new(2.0 * p - 2.0)),
            pow_h: SeriesPower::new(Power::new(2.0 * p / (2.0 * p - 1.0))),
            root_f: Root::new(Power::new(1.0 / (2.0 * p)), Power::new(2.0 * p)),
            root_h: Root::new(
                Power::new((2.0 * p - 1.0) / (2.0 * p)),
                Power::new(2.0 * p / (2.0 * p - 1.0)),
            ),
            root_psi: Power::new(1.0 / p),
            radius: bounding_radius(p, &axes),
        })
    }

    /// A shape from the paper's parameters (p, w1 = a/b, w2 = c/b) with b = 1, a ≤ b ≤ c.
    pub fn from_paper(p: f64, w1: f64, w2: f64) -> Result<Shape, ShapeError> {
        if !(w1.is_finite() && w2.is_finite() && w1 > 0.0 && w1 <= 1.0 && w2 >= 1.0) {
            return Err(ShapeError::BadPaperParameters { w1, w2 });
        }
        Shape::new(p, [w1, 1.0, w2])
    }

    /// A sphere of radius r (p = 1).
    pub fn sphere(r: f64) -> Result<Shape, ShapeError> {
        Shape::new(1.0, [r, r, r])
    }

    pub fn p(&self) -> f64 {
        self.p
    }
    /// Semi-axes [a, b, c] along body x, y, z.
    pub fn axes(&self) -> Vector3<f64> {
        self.axes
    }
    pub fn inv_axes(&self) -> Vector3<f64> {
        self.inv_axes
    }
    pub fn spec(&self) -> ShapeSpec {
        (*self).into()
    }
    /// The exponent 2p of the implicit function.
    pub fn pow_f(&self) -> SeriesPower {
        self.pow_f
    }
    /// The dual exponent q = 2p/(2p − 1) of the support function.
    pub fn pow_h(&self) -> SeriesPower {
        self.pow_h
    }
    /// The gauge root f ↦ f^{1/(2p)}.
    pub fn root_f(&self) -> &Root {
        &self.root_f
    }
    /// The support root Σ|a_k n_k|^q ↦ h = (Σ…)^{1/q}.
    pub fn root_h(&self) -> &Root {
        &self.root_h
    }

    /// True for p = 1 with three equal semi-axes.
    pub fn is_sphere(&self) -> bool {
        self.p == 1.0 && self.axes.x == self.axes.y && self.axes.y == self.axes.z
    }
    /// True for p = 1 (an ellipsoid, spheres included).
    pub fn is_ellipsoid(&self) -> bool {
        self.p == 1.0
    }
    /// Semi-axes sorted ascending.
    pub fn sorted_axes(&self) -> [f64; 3] {
        let mut s: [f64; 3] = self.axes.into();
        s.sort_by(f64::total_cmp);
        s
    }

    /// Degrees of freedom per particle: 3 for spheres, 5 for spheroids (p = 1 with two equal
    /// axes; p ≠ 1 with two equal axes is not axisymmetric), 6 otherwise.
    pub fn dof(&self) -> usize {
        let [a, b, c] = self.sorted_axes();
        if self.is_sphere() {
            3
        } else if self.p == 1.0 && (a == b || b == c) {
            5
        } else {
            6
        }
    }

    /// Volume V = 8abc Γ(1 + 1/(2p))³ / Γ(1 + 3/(2p)).
    pub fn volume(&self) -> f64 {
        let e = 1.0 / (2.0 * self.p);
        let lg = 3.0 * ln_gamma(1.0 + e) - ln_gamma(1.0 + 3.0 * e);
        8.0 * self.axes.x * self.axes.y * self.axes.z * lg.exp()
    }

    /// Surface area, by tanh–sinh quadrature of the superquadric parametrisation (8 octants),
    /// refined until two levels agree to 1e-13 relative (accurate to better than 1e-10).
    pub fn surface_area(&self) -> f64 {
        // far from unit size the quadrature runs on the shape rescaled by a power of two (exact
        // in floating point), S(2^k x) = 4^k S(x), where its absolute floors are meaningful
        let k = self.axes.max().log2().round();
        if k.abs() > 16.0 {
            let unit = Shape::new(self.p, (self.axes * (-k).exp2()).into())
                .expect("a rescaled valid shape is valid");
            return unit.surface_area() * (2.0 * k).exp2();
        }
        super::area::surface_area(self)
    }

    /// Asphericity 𝒜 = 1 − (4π)^{1/3} (3V)^{2/3} / S (eq. 2); 0 for a sphere.
    pub fn asphericity(&self) -> f64 {
        if self.is_sphere() {
            return 0.0;
        }
        let v = self.volume();
        1.0 - (4.0 * PI).cbrt() * (3.0 * v).powf(2.0 / 3.0) / self.surface_area()
    }

    /// Reduced aspect ratio β = ac/b² with a ≤ b ≤ c (β < 1 flattened, > 1 elongated).
    pub fn beta(&self) -> f64 {
        let [a, b, c] = self.sorted_axes();
        a * c / (b * b)
    }

    /// Radius of the smallest sphere about the centre that contains the particle (cached).
    #[inline]
    pub fn bounding_radius(&self) -> f64 {
        self.radius
    }

    /// Implicit function f(x) in the body frame.
    #[inline]
    pub fn f(&self, x: &Vector3<f64>) -> f64 {
        self.f_by(x, |_, t| self.pow_f.exact(t))
    }

    /// f(x) with each coordinate's power served by its anchor ([`SeriesPower`]): the same value
    /// to rounding, without `powf` near the anchors.
    #[inline]
    pub fn f_with(&self, x: &Vector3<f64>, anchors: &[Cell<Anchor>; 3]) -> f64 {
        self.f_by(x, |k, t| self.pow_f.eval(&anchors[k], t))
    }

    /// Σ_k pow(k, |x_k/a_k|).
    #[inline(always)]
    fn f_by(&self, x: &Vector3<f64>, pow: impl Fn(usize, f64) -> f64) -> f64 {
        (0..3)
            .map(|k| pow(k, (x[k] * self.inv_axes[k]).abs()))
            .sum()
    }

    /// f, ∇f and the diagonal of ∇²f (f is separable) in the body frame. The Hessian diagonal is
    /// infinite on a coordinate plane when p < 1 (the ridges).
    #[inline]
    pub fn f_grad_hess(&self, x: &Vector3<f64>) -> (f64, Vector3<f64>, Vector3<f64>) {
        let tp = 2.0 * self.p;
        if self.p >= 1.0 {
            // p ≥ 1: u = t^{2p−2} (1 for p = 1), then t^{2p−1} = u t and t^{2p} = u t², all
            // finite at t = 0, without divisions.
            let mut f = 0.0;
            let mut g = Vector3::zeros();
            let mut h = Vector3::zeros();
            let c2 = tp * (tp - 1.0);
            for k in 0..3 {
                let ia = self.inv_axes[k];
                let s = x[k] * ia;
                let t = s.abs();
                let u = self.pow_f2.map_or(1.0, |pw| pw.eval(t));
                f += u * t * t;
                g[k] = tp * u * s * ia;
                h[k] = c2 * u * ia * ia;
            }
            return (f, g, h);
        }
        let mut f = 0.0;
        let mut g = Vector3::zeros();
        let mut h = Vector3::zeros();
        for k in 0..3 {
            let ia = self.inv_axes[k];
            let t = (x[k] * ia).abs();
            let tt = self.pow_f.exact(t); // t^{2p}
            f += tt;
            if t > 0.0 {
                let d1 = tp * tt / t; // 2p t^{2p−1}
                g[k] = d1 * ia * x[k].signum();
                h[k] = (tp - 1.0) * d1 / t * ia * ia;
            } else {
                h[k] = if self.p > 1.0 {
                    0.0
                } else if self.p == 1.0 {
                    2.0 * ia * ia
                } else {
                    f64::INFINITY
                };
            }
        }
        (f, g, h)
    }

    /// Gauge (Minkowski functional) g(x) = f(x)^{1/(2p)}: the factor by which the particle must be
    /// scaled to reach body point x.
    #[inline]
    pub fn gauge(&self, x: &Vector3<f64>) -> f64 {
        self.root_f.series().exact(self.f(x))
    }

    /// The gauge from a value of f: f^{1/(2p)}.
    #[inline]
    pub fn gauge_from_f(&self, f: f64) -> f64 {
        self.root_f.series().exact(f)
    }

    /// The squared gauge from a value of f: f^{1/p}.
    #[inline]
    pub fn psi_from_f(&self, f: f64) -> f64 {
        self.root_psi.eval(f)
    }

    /// Support function h(n) = max_{x in body} n·x = ‖D n‖_q for a body-frame direction n.
    #[inline]
    pub fn support(&self, n: &Vector3<f64>) -> f64 {
        self.support_by(
            n,
            |v| self.root_h.series().exact(v),
            |_, t| self.pow_h.exact(t),
        )
    }

    /// h(n) with its root taken by `root` (built on [`Shape::root_h`]) and each coordinate's
    /// power |a_k n_k|^q served by its anchor.
    #[inline]
    pub fn support_with(
        &self,
        n: &Vector3<f64>,
        root: &AnchoredRoot,
        anchors: &[Cell<Anchor>; 3],
    ) -> f64 {
        self.support_by(n, |v| root.eval(v), |k, t| self.pow_h.eval(&anchors[k], t))
    }

    /// root(Σ_k pow(k, |a_k n_k|)).
    #[inline(always)]
    fn support_by(
        &self,
        n: &Vector3<f64>,
        root: impl Fn(f64) -> f64,
        pow: impl Fn(usize, f64) -> f64,
    ) -> f64 {
        root((0..3).map(|k| pow(k, (self.axes[k] * n[k]).abs())).sum())
    }

    /// h(n), ∇h(n) (the support point, body frame) and ∇²h(n), for a body-frame direction n ≠ 0.
    #[inline]
    pub fn support_grad_hess(&self, n: &Vector3<f64>) -> (f64, Vector3<f64>, Matrix3<f64>) {
        let jet = self.support_jet(n);
        (jet.h, jet.point, jet.hess())
    }

    /// h(n) and ∇h(n) with ∇²h(n) in factored form, for solvers that need only a few
    /// projections of the Hessian (see [`SupportJet`]). Body frame, n ≠ 0.
    /// With m = D n: ∇_m h = (|m_k|/h)^{q−1} sgn m_k and ∇²_m h = (q−1)/h [diag((|m_k|/h)^{q−2}) − g gᵀ].
    #[inline]
    pub fn support_jet(&self, n: &Vector3<f64>) -> SupportJet {
        self.support_jet_by(
            n,
            |v| self.root_h.series().exact(v),
            |_, t| self.pow_h.exact(t),
        )
    }

    /// [`Shape::support_jet`] with its root taken by `root` (built on [`Shape::root_h`]) and each
    /// coordinate's power |m_k|^q by its anchor in `anchors`.
    #[inline]
    pub fn support_jet_with(
        &self,
        n: &Vector3<f64>,
        root: &AnchoredRoot,
        anchors: &[Cell<Anchor>; 3],
    ) -> SupportJet {
        self.support_jet_by(n, |v| root.eval(v), |k, t| self.pow_h.eval(&anchors[k], t))
    }

    /// Anchors f's powers at the support point of `jet`: its coordinates s_k/a_k = ±(|m_k|/h)^{q−1}
    /// and their powers (|m_k|/h)^q (as (q − 1)·2p = q) come with the jet, so no `powf` is
    /// needed. A contact's certificate evaluates f near the support points.
    #[inline]
    pub fn anchor_implicit(&self, jet: &SupportJet, anchors: &[Cell<Anchor>; 3]) {
        if self.pow_f.general() {
            for ((cell, g), y) in anchors.iter().zip(jet.gm.iter()).zip(jet.fpow.iter()) {
                Anchor::set(cell, g.abs(), *y);
            }
        }
    }

    #[inline(always)]
    fn support_jet_by(
        &self,
        n: &Vector3<f64>,
        root: impl Fn(f64) -> f64,
        pow: impl Fn(usize, f64) -> f64,
    ) -> SupportJet {
        let q = self.pow_h.power().exponent();
        let m = self.axes.component_mul(n);
        // With N = Σ|m_k|^q = h^q: (|m_k|/h)^{q−1} = |m_k|^{q−1} h/N, (|m_k|/h)^{q−2} = |m_k|^{q−2} h²/N.
        let exact = |k: usize| self.pow_h.power().eval_with_two_lower(m[k].abs());
        let mut gm = Vector3::zeros();
        let mut dm = Vector3::zeros();
        let fpow;
        let (h, c) = if let (Some(e0), Some(e1), Some(e2)) = (exact(0), exact(1), exact(2)) {
            // integer or half-integer q ≥ 2: the lower powers by products, and one division
            // for h/N and (q − 1)/h, by 1/(h N)
            let big_n = e0.0 + e1.0 + e2.0;
            let h = root(big_n);
            let inv = 1.0 / (h * big_n);
            let hn = h * h * inv;
            for (k, e) in [e0, e1, e2].into_iter().enumerate() {
                gm[k] = e.1.copysign(m[k]) * hn;
                dm[k] = e.2 * hn * h;
            }
            // 1/N = h/(h N)
            fpow = Vector3::new(e0.0, e1.0, e2.0) * (h * inv);
            (h, (q - 1.0) * big_n * inv)
        } else {
            // otherwise |m_k|^q once, and |m_k|^{q−1} = |m_k|^q/|m_k|, |m_k|^{q−2} = |m_k|^q/m_k²
            let mq = Vector3::from_fn(|k, _| pow(k, m[k].abs()));
            let big_n = mq.sum();
            let h = root(big_n);
            let inv_n = 1.0 / big_n;
            let hn = h * inv_n;
            fpow = mq * inv_n;
            for k in 0..3 {
                if m[k] != 0.0 {
                    let inv = 1.0 / m[k];
                    let g = mq[k] * inv * hn; // signed: sgn m_k (|m_k|/h)^{q−1}
                    gm[k] = g;
                    dm[k] = g * inv * h;
                } else {
                    dm[k] = if q > 2.0 {
                        0.0
                    } else if q == 2.0 {
                        1.0
                    } else {
                        f64::INFINITY
                    };
                }
            }
            (h, (q - 1.0) / h)
        };
        SupportJet {
            h,
            point: self.axes.component_mul(&gm),
            c,
            dm,
            gm,
            fpow,
            axes: self.axes,
        }
    }

    /// The surface point whose outward normal is the body direction n (the support point).
    pub fn support_point(&self, n: &Vector3<f64>) -> Vector3<f64> {
        self.support_jet(n).point
    }
}

/// The support function h at a body direction n with its gradient (the support point) and its
/// Hessian in factored form ∇²h = D [c (diag(dm) − gm gmᵀ)] D (D = diag of the semi-axes): a
/// diagonal plus a rank-one term, so a projection uᵀ∇²h v costs a few products instead of a
/// 3 × 3 matrix and its rotation.
#[derive(Clone, Copy, Debug)]
pub struct SupportJet {
    pub h: f64,
    /// ∇h(n): the support point (body frame, relative to the centre).
    pub point: Vector3<f64>,
    c: f64,
    dm: Vector3<f64>,
    gm: Vector3<f64>,
    /// |s_k/a_k|^{2p} = (|m_k|/h)^q at the support point s (they sum to f(s) = 1).
    fpow: Vector3<f64>,
    axes: Vector3<f64>,
}

impl SupportJet {
    /// uᵀ ∇²h v for body vectors u, v.
    #[inline]
    pub fn hess_form(&self, u: &Vector3<f64>, v: &Vector3<f64>) -> f64 {
        let du = self.axes.component_mul(u);
        let dv = self.axes.component_mul(v);
        let diag = self.dm.x * du.x * dv.x + self.dm.y * du.y * dv.y + self.dm.z * du.z * dv.z;
        self.c * (diag - self.gm.dot(&du) * self.gm.dot(&dv))
    }

    /// ∇²h u for a body vector u.
    #[inline]
    pub fn hess_apply(&self, u: &Vector3<f64>) -> Vector3<f64> {
        let du = self.axes.component_mul(u);
        let r = self.dm.component_mul(&du) - self.gm * self.gm.dot(&du);
        self.axes.component_mul(&r) * self.c
    }

    /// ∇²h as a matrix.
    pub fn hess(&self) -> Matrix3<f64> {
        let mut hess = Matrix3::zeros();
        for a in 0..3 {
            for b in 0..3 {
                let diag = if a == b { self.dm[a] } else { 0.0 };
                hess[(a, b)] =
                    self.c * (diag - self.gm[a] * self.gm[b]) * self.axes[a] * self.axes[b];
            }
        }
        hess
    }
}

/// Radius of the smallest centred sphere containing the shape. For p ≤ 1 it is the longest
/// semi-axis; for p > 1 the farthest point follows from a Lagrange condition in closed form:
/// u_k ∝ a_k^{2p/(p−1)}, R² = Σ a_k² u_k^{1/p} with Σ u_k = 1.
fn bounding_radius(p: f64, axes: &Vector3<f64>) -> f64 {
    let amax = axes.max();
    if p <= 1.0 {
        return amax;
    }
    let e = 2.0 * p / (p - 1.0);
    let w = axes.map(|a| (a / amax).powf(e));
    let sum = w.sum();
    let r2: f64 = (0..3)
        .map(|k| axes[k].powi(2) * (w[k] / sum).powf(1.0 / p))
        .sum();
    r2.sqrt()
}

/// ln Γ(x) for x > 0 (Lanczos, g = 7, n = 9; relative error below 1e-15 for x ≥ 0.5).
pub fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // reflection
        return (PI / (PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + G + 0.5;
    for (i, &c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_values() {
        assert!((ln_gamma(1.0)).abs() < 1e-15);
        assert!((ln_gamma(0.5) - PI.sqrt().ln()).abs() < 1e-14);
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-14);
        assert!((ln_gamma(1.25) - (-0.098_271_836_421_813_17)).abs() < 1e-14);
    }

    #[test]
    fn sphere_volume_and_bounds() {
        let s = Shape::sphere(2.0).unwrap();
        assert!((s.volume() - 4.0 / 3.0 * PI * 8.0).abs() < 1e-12);
        assert_eq!(s.dof(), 3);
        assert_eq!(s.bounding_radius(), 2.0);
        // cube limit of the superball: corner at 3^{1/2 − 1/(2p)}
        let b = Shape::new(4.0, [1.0; 3]).unwrap();
        assert!((b.bounding_radius() - 3f64.powf(0.5 - 1.0 / 8.0)).abs() < 1e-14);
        // the bounding point lies on the surface
        let t = 3f64.powf(-1.0 / 8.0);
        assert!((b.f(&Vector3::new(t, t, t)) - 1.0).abs() < 1e-14);
    }

    #[test]
    fn rejects_out_of_range() {
        assert!(matches!(
            Shape::new(0.5, [1.0; 3]),
            Err(ShapeError::POutOfRange { .. })
        ));
        assert!(matches!(
            Shape::new(5.0, [1.0; 3]),
            Err(ShapeError::POutOfRange { .. })
        ));
        assert!(matches!(
            Shape::new(f64::NAN, [1.0; 3]),
            Err(ShapeError::NonFiniteP(_))
        ));
        assert!(matches!(
            Shape::new(1.0, [1.0, -1.0, 1.0]),
            Err(ShapeError::BadAxes(_))
        ));
        assert!(matches!(
            Shape::new(1.0, [1.0, 1.0, ASPECT_MAX * 1.01]),
            Err(ShapeError::AspectOutOfRange { .. })
        ));
        assert!(Shape::new(1.0, [1.0, 1.0, ASPECT_MAX]).is_ok());
        assert!(matches!(
            Shape::from_paper(1.0, 1.2, 2.0),
            Err(ShapeError::BadPaperParameters { .. })
        ));
    }

    #[test]
    fn dof_counts() {
        assert_eq!(Shape::new(1.0, [1.0, 1.0, 2.0]).unwrap().dof(), 5);
        assert_eq!(Shape::new(1.0, [0.5, 1.0, 1.0]).unwrap().dof(), 5);
        assert_eq!(Shape::new(1.5, [1.0, 1.0, 1.0]).unwrap().dof(), 6);
        assert_eq!(Shape::new(1.0, [0.8, 1.0, 1.25]).unwrap().dof(), 6);
    }

    /// ∇f, ∇²f, ∇h and ∇²h against central differences (steps 1e-6: truncation ~1e-12,
    /// rounding ~1e-10 relative, so 1e-7 relative is a real check).
    #[test]
    fn derivatives_match_finite_differences() {
        let pts = [Vector3::new(0.3, -0.2, 0.5), Vector3::new(-0.7, 0.1, 0.05)];
        for &p in &[0.6, 0.85, 1.0, 1.5, 2.0, 4.0] {
            let s = Shape::new(p, [0.7, 1.0, 1.6]).unwrap();
            for x in &pts {
                let (_, g, hd) = s.f_grad_hess(x);
                let (_, gh, hh) = s.support_grad_hess(x);
                let e = 1e-6;
                for k in 0..3 {
                    let mut xp = *x;
                    xp[k] += e;
                    let mut xm = *x;
                    xm[k] -= e;
                    let fd = (s.f(&xp) - s.f(&xm)) / (2.0 * e);
                    assert!((fd - g[k]).abs() < 1e-7 * (1.0 + g.norm()), "p={p} df");
                    let fdh = (s.f_grad_hess(&xp).1[k] - s.f_grad_hess(&xm).1[k]) / (2.0 * e);
                    assert!((fdh - hd[k]).abs() < 1e-6 * (1.0 + hd.norm()), "p={p} d2f");
                    let fd = (s.support(&xp) - s.support(&xm)) / (2.0 * e);
                    assert!((fd - gh[k]).abs() < 1e-7 * (1.0 + gh.norm()), "p={p} dh");
                    let col = (s.support_grad_hess(&xp).1 - s.support_grad_hess(&xm).1) / (2.0 * e);
                    for l in 0..3 {
                        assert!(
                            (col[l] - hh[(l, k)]).abs() < 1e-6 * (1.0 + hh.norm()),
                            "p={p} d2h"
                        );
                    }
                }
                // the support point lies on the surface and h(n) = n·x there
                let sp = s.support_point(x);
                assert!((s.f(&sp) - 1.0).abs() < 1e-12, "p={p}");
                assert!((sp.dot(x) - s.support(x)).abs() < 1e-12);
            }
        }
    }

    /// The anchored evaluations agree with the plain ones to a few ulps (the series truncation is
    /// below rounding; an anchor taken from a jet is itself off by a few roundings), and a jet's
    /// support point anchors f so that f near it needs no `powf`: the anchors stay as the jet
    /// left them. p = 0.85 and 0.8 have general q and 2p; p = 0.7 has q = 3.5 (exact) but general
    /// 2p; p = 0.75 is exact throughout.
    #[test]
    fn anchored_support_and_implicit_values_match_plain_ones() {
        for &p in &[0.85, 0.8, 0.7, 0.75] {
            let s = Shape::new(p, [0.7, 1.0, 2.0]).unwrap();
            let root_cell = Cell::new(Anchor::UNSET);
            let root = AnchoredRoot::new(s.root_h(), &root_cell);
            let (h_cells, f_cells): ([Cell<Anchor>; 3], [Cell<Anchor>; 3]) = Default::default();
            for n in [
                Vector3::new(0.3, -0.2, 0.5),
                Vector3::new(0.3001, -0.2, 0.4999),
                Vector3::new(-0.7, 0.1, 0.05),
                Vector3::new(0.0, 1.0, 1e-3),
            ] {
                let jet = s.support_jet_with(&n, &root, &h_cells);
                let plain = s.support_jet(&n);
                let tol = |x: f64| 8.0 * f64::EPSILON * x.abs();
                assert!((jet.h - plain.h).abs() <= tol(plain.h), "p={p} h");
                for k in 0..3 {
                    assert!((jet.point[k] - plain.point[k]).abs() <= tol(plain.point.norm()));
                }
                let h = s.support_with(&n, &root, &h_cells);
                assert!((h - plain.h).abs() <= tol(plain.h), "p={p} support_with");
                s.anchor_implicit(&jet, &f_cells);
                let left = f_cells.each_ref().map(|c| c.get());
                for scale in [1.0, 1.0 + 1e-7, 1.0 - 3e-5] {
                    let x = jet.point * scale;
                    let f = s.f_with(&x, &f_cells);
                    assert!((f - s.f(&x)).abs() <= tol(s.f(&x)), "p={p} f at {scale}");
                }
                assert!(
                    (s.f_with(&jet.point, &f_cells) - 1.0).abs() < 1e-14,
                    "p={p}"
                );
                if s.pow_f().general() {
                    assert_eq!(
                        f_cells.each_ref().map(|c| c.get()),
                        left,
                        "p={p} re-anchored"
                    );
                }
            }
        }
    }
}
