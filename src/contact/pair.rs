//! A posed pair in the frame the solvers use: particle j's body frame, with j at the origin and
//! axis-aligned, and particle i at r = R_jᵀ(r_i − r_j) with relative rotation R = R_jᵀ R_i. Half of
//! every evaluation then needs no rotation, and large box coordinates cost no precision.
//! Evaluations of each particle's implicit and support functions, and the certificate that bounds
//! η from both sides.

use crate::geometry::{Anchor, AnchoredRoot, Pose, Shape, SupportJet};
use nalgebra::{Matrix3, Vector3};
use std::cell::Cell;

/// Two posed particles of the same p, in j's body frame, with the roots and powers its evaluations
/// take anchored at their last exact values (`AnchoredRoot`, `Anchor`): one solve's evaluations lie
/// close together.
#[derive(Clone, Debug)]
pub struct PairFrame<'a> {
    pub shape_i: &'a Shape,
    pub shape_j: &'a Shape,
    /// Rotation of i relative to j: R_jᵀ R_i (i's body → frame).
    pub rot_i: Matrix3<f64>,
    /// r_ij = r_i − r_j in the frame.
    pub r: Vector3<f64>,
    /// |r|.
    pub r_norm: f64,
    /// A length scale of the pair (mean bounding radius) for scale-free step tolerances.
    pub scale: f64,
    /// j's rotation (frame → lab), to report results in the lab frame.
    pub to_lab: Matrix3<f64>,
    /// Support roots of i and j, and the gauge root f^{1/(2p)} (shared: same p).
    root_hi: AnchoredRoot<'a>,
    root_hj: AnchoredRoot<'a>,
    root_g: AnchoredRoot<'a>,
    /// Per-coordinate anchors of each particle's support powers |a_k n_k|^q (i, j; with the
    /// roots', the pair's [`PairAnchors`], kept in its warm start) and implicit powers
    /// |x_k/a_k|^{2p} (this solve's own, anchored at its support points): they serve a solve's
    /// later iterates and its certificate.
    pow_hi: &'a [Cell<Anchor>; 3],
    pow_hj: &'a [Cell<Anchor>; 3],
    pow_fi: [Cell<Anchor>; 3],
    pow_fj: [Cell<Anchor>; 3],
}

/// The anchors of a pair's support powers (i, j), support roots and gauge root (see
/// [`PairFrame`]), kept in its warm start and updated by each solve from it, so that the next
/// solve, a small motion later, finds its first evaluations anchored. They save `powf` calls
/// only: a solve's result does not depend on them beyond rounding. The implicit powers are not
/// kept: each solve anchors them at its own support points.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PairAnchors {
    pow_hi: [Anchor; 3],
    pow_hj: [Anchor; 3],
    root_hi: Anchor,
    root_hj: Anchor,
    root_g: Anchor,
}

impl PairAnchors {
    /// The support functions h_i(n_i) and h_j(n_j) at body directions of i and j, with the
    /// pair's support anchors (as [`PairFrame::supports`] takes them, without a frame).
    pub fn supports(
        &mut self,
        shape_i: &Shape,
        n_i: &Vector3<f64>,
        shape_j: &Shape,
        n_j: &Vector3<f64>,
    ) -> (f64, f64) {
        let h = |shape: &Shape, n, root: &mut Anchor, pow: &mut [Anchor; 3]| {
            let root = AnchoredRoot::new(shape.root_h(), Cell::from_mut(root));
            shape.support_with(n, &root, Cell::from_mut(pow).as_array_of_cells())
        };
        (
            h(shape_i, n_i, &mut self.root_hi, &mut self.pow_hi),
            h(shape_j, n_j, &mut self.root_hj, &mut self.pow_hj),
        )
    }
}

/// A squared gauge ψ = f^{1/p} (degree-2 homogeneous, so Newton behaves as on a quadratic form;
/// ψ is the Perram–Wertheim shape function for p = 1), or f itself, with its frame derivatives.
#[derive(Clone, Copy, Debug)]
pub struct PsiEval {
    pub psi: f64,
    pub grad: Vector3<f64>,
    pub hess: Matrix3<f64>,
}

impl<'a> PairFrame<'a> {
    pub fn new(
        shape_i: &'a Shape,
        pose_i: &'a Pose,
        shape_j: &'a Shape,
        pose_j: &'a Pose,
        anchors: &'a mut PairAnchors,
    ) -> Self {
        let PairAnchors {
            pow_hi,
            pow_hj,
            root_hi,
            root_hj,
            root_g,
        } = anchors;
        let rj = pose_j.rotation();
        let r = rj.tr_mul(&(pose_i.center - pose_j.center));
        PairFrame {
            shape_i,
            shape_j,
            rot_i: rj.tr_mul(pose_i.rotation()),
            r,
            r_norm: r.norm(),
            scale: 0.5 * (shape_i.bounding_radius() + shape_j.bounding_radius()),
            to_lab: *rj,
            root_hi: AnchoredRoot::new(shape_i.root_h(), Cell::from_mut(root_hi)),
            root_hj: AnchoredRoot::new(shape_j.root_h(), Cell::from_mut(root_hj)),
            root_g: AnchoredRoot::new(shape_i.root_f(), Cell::from_mut(root_g)),
            pow_hi: Cell::from_mut(pow_hi).as_array_of_cells(),
            pow_hj: Cell::from_mut(pow_hj).as_array_of_cells(),
            pow_fi: Default::default(),
            pow_fj: Default::default(),
        }
    }

    /// Scales r by 1/κ (the solvers work where η ≈ 1).
    pub fn scale_by(&mut self, kappa: f64) {
        let inv = 1.0 / kappa;
        self.r *= inv;
        self.r_norm *= inv;
    }

    /// Anchors the roots at a (near-)solution: η, tangency point x and a normal n (frame; h is
    /// 1-homogeneous, so any length) predict the gauge at x (η) and the supports
    /// h_j(n) = n·x/η, h_i(−n) = n·(r − x)/η, so that the certificate and the Newton iterates near
    /// it take their roots by series (`AnchoredRoot::seed`). A poor prediction costs nothing: a
    /// value outside the series' range is computed by `powf`.
    pub fn anchor_roots(&self, eta: f64, x: &Vector3<f64>, n: &Vector3<f64>) {
        self.anchor_gauge(eta);
        // same p: both support roots are seedable or neither
        if self.root_hj.seedable() {
            let inv_eta = 1.0 / eta;
            self.root_hj.seed(n.dot(x) * inv_eta);
            self.root_hi.seed(n.dot(&(self.r - x)) * inv_eta);
        }
    }

    /// Anchors the gauge root at a predicted η (the gauge at the tangency point). It does
    /// something only where the root's inverse power, 2p, needs no `powf`; for a general 2p the
    /// support form's certificate takes the root near 1 instead ([`PairFrame::upper_bound`]).
    #[inline]
    pub fn anchor_gauge(&self, eta: f64) {
        self.root_g.seed(eta);
    }

    /// The gauge f^{1/(2p)} from a value of f (either particle: same p).
    #[inline]
    pub fn gauge_from_f(&self, f: f64) -> f64 {
        self.root_g.eval(f)
    }

    /// Frame vector → lab (rotation only).
    #[inline]
    pub fn lab(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.to_lab * v
    }
    /// Lab vector → frame (rotation only).
    #[inline]
    pub fn frame(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.to_lab.tr_mul(v)
    }

    /// Body coordinates in particle i of the frame point x.
    #[inline]
    pub fn body_i(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.rot_i.tr_mul(&(x - self.r))
    }

    /// Support functions h_i(−n) and h_j(n) for a frame direction n.
    #[inline]
    pub fn supports(&self, n: &Vector3<f64>) -> (f64, f64) {
        (
            self.shape_i
                .support_with(&self.rot_i.tr_mul(&-n), &self.root_hi, self.pow_hi),
            self.shape_j.support_with(n, &self.root_hj, self.pow_hj),
        )
    }

    /// The centre-line estimate of η: each particle's extent ρ = 1/g along r gives
    /// η₀ = |r|/(ρ_i + ρ_j), an upper bound of η, attained at the centre-line point x₀ = ρ_j η₀ r̂
    /// where both gauges equal η₀. Returns (η₀, x₀).
    pub fn centre_line(&self) -> (f64, Vector3<f64>) {
        let d = self.r_norm;
        let rhat = self.r * (1.0 / d);
        let rho_i = 1.0
            / self.gauge_from_f(
                self.shape_i
                    .f_with(&self.rot_i.tr_mul(&-rhat), &self.pow_fi),
            );
        let rho_j = 1.0 / self.gauge_from_f(self.f_j_value(&rhat));
        let eta0 = d / (rho_i + rho_j);
        (eta0, rhat * (rho_j * eta0))
    }

    /// The tolerance of the relative certificate gap: `gap_tol`, or its rounding floor
    /// 64 ε |r| / a_min when that is larger, with a_min the smallest semi-axis of the pair (see
    /// `Diagnostics::tolerance`). Compared by products: the floor's division only where it rules.
    pub fn gap_tolerance(&self, gap_tol: f64) -> f64 {
        let amin = self.shape_i.axes().min().min(self.shape_j.axes().min());
        let floor = 64.0 * f64::EPSILON * self.r_norm;
        if floor <= gap_tol * amin {
            gap_tol
        } else {
            floor / amin
        }
    }

    /// The certificate's upper bound at point x: η ≤ max(g_i, g_j)(x), each gauge evaluated at
    /// scale s as g(y) = s · g(y/s), y the offset of x from that particle's centre (gauges are
    /// homogeneous of degree one about their centres). The support form passes its η: its
    /// tangency point is η times each particle's unit-scale support point, where
    /// `anchor_implicit` anchored f's powers, so the offsets divided by η lie beside those
    /// anchors and the powers need no `powf` however far η is from 1 (taken at scale 1, every
    /// power missed its series wherever |η − 1| exceeded its window, 2⁻¹⁰: deep overlaps and
    /// separated pairs). The root is then taken near 1, where its anchor stays from one solve to
    /// the next. Other methods pass s = 1.
    #[inline]
    pub fn upper_bound(&self, x: &Vector3<f64>, s: f64) -> f64 {
        // max(g_i, g_j) = max(f_i, f_j)^{1/(2p)}: one root instead of two (same p)
        // s = 1 (every method but the support form with a general exponent) gives the same bits
        // by either path; this one spares the hot solve loop a division and seven products
        if s == 1.0 {
            let fi = self.f_i_value(x);
            let fj = self.f_j_value(x);
            return self.gauge_from_f(fi.max(fj));
        }
        let inv = 1.0 / s;
        let fi = self.shape_i.f_with(&(self.body_i(x) * inv), &self.pow_fi);
        let fj = self.f_j_value(&(x * inv));
        s * self.gauge_from_f(fi.max(fj))
    }

    /// The certificate's lower bound at direction n: η ≥ r·n / (h_i(−n) + h_j(n)) (0 unless
    /// r·n > 0).
    #[inline]
    pub fn lower_bound(&self, n: &Vector3<f64>) -> f64 {
        let (hi, hj) = self.supports(n);
        let rn = self.r.dot(n);
        if rn > 0.0 {
            rn / (hi + hj)
        } else {
            0.0
        }
    }

    /// ψ_i at frame point x.
    #[inline]
    pub fn psi_i(&self, x: &Vector3<f64>) -> PsiEval {
        let e = psi_body(self.shape_i, &self.body_i(x));
        PsiEval {
            psi: e.psi,
            grad: self.rot_i * e.grad,
            hess: rotate_sym(&self.rot_i, &e.hess),
        }
    }
    /// ψ_j at frame point x (j is axis-aligned: no rotation).
    #[inline]
    pub fn psi_j(&self, x: &Vector3<f64>) -> PsiEval {
        psi_body(self.shape_j, x)
    }
    /// f_i at frame point x with frame derivatives (no fractional power).
    #[inline]
    pub fn f_i(&self, x: &Vector3<f64>) -> PsiEval {
        let (f, g, hd) = self.shape_i.f_grad_hess(&self.body_i(x));
        let hess = rotate_diag(&self.rot_i, &hd);
        PsiEval {
            psi: f,
            grad: self.rot_i * g,
            hess,
        }
    }
    /// f_j at frame point x.
    #[inline]
    pub fn f_j(&self, x: &Vector3<f64>) -> PsiEval {
        let (f, g, hd) = self.shape_j.f_grad_hess(x);
        PsiEval {
            psi: f,
            grad: g,
            hess: Matrix3::from_diagonal(&hd),
        }
    }
    /// f_i alone.
    #[inline]
    pub fn f_i_value(&self, x: &Vector3<f64>) -> f64 {
        self.shape_i.f_with(&self.body_i(x), &self.pow_fi)
    }
    /// f_j alone.
    #[inline]
    pub fn f_j_value(&self, x: &Vector3<f64>) -> f64 {
        self.shape_j.f_with(x, &self.pow_fj)
    }

    /// ψ_i alone (no derivatives), for line searches.
    #[inline]
    pub fn psi_i_value(&self, x: &Vector3<f64>) -> f64 {
        self.shape_i.psi_from_f(self.f_i_value(x))
    }
    /// ψ_j alone.
    #[inline]
    pub fn psi_j_value(&self, x: &Vector3<f64>) -> f64 {
        self.shape_j.psi_from_f(self.f_j_value(x))
    }

    /// The support jet of i at −n (body frame of i: the direction is R_iᵀ(−n)).
    #[inline]
    pub fn support_jet_i(&self, n: &Vector3<f64>) -> SupportJet {
        self.shape_i
            .support_jet_with(&self.rot_i.tr_mul(&-n), &self.root_hi, self.pow_hi)
    }
    /// The support jet of j at n.
    #[inline]
    pub fn support_jet_j(&self, n: &Vector3<f64>) -> SupportJet {
        self.shape_j.support_jet_with(n, &self.root_hj, self.pow_hj)
    }

    /// Anchors both particles' implicit powers at the support points of jets `ji` (of i at −n)
    /// and `jj` (of j at n): the certificate's point lies near them.
    #[inline]
    pub fn anchor_implicit(&self, ji: &SupportJet, jj: &SupportJet) {
        self.shape_i.anchor_implicit(ji, &self.pow_fi);
        self.shape_j.anchor_implicit(jj, &self.pow_fj);
    }
}

/// R diag(d) Rᵀ = Σ_k d_k R_k R_kᵀ (R_k the columns): six entries, eighteen products.
#[inline]
fn rotate_diag(rot: &Matrix3<f64>, d: &Vector3<f64>) -> Matrix3<f64> {
    let e = |a: usize, b: usize| {
        d.x * rot[(a, 0)] * rot[(b, 0)]
            + d.y * rot[(a, 1)] * rot[(b, 1)]
            + d.z * rot[(a, 2)] * rot[(b, 2)]
    };
    let (m01, m02, m12) = (e(0, 1), e(0, 2), e(1, 2));
    Matrix3::new(e(0, 0), m01, m02, m01, e(1, 1), m12, m02, m12, e(2, 2))
}

/// R A Rᵀ for symmetric A.
#[inline]
fn rotate_sym(rot: &Matrix3<f64>, a: &Matrix3<f64>) -> Matrix3<f64> {
    let ra = rot * a;
    ra * rot.transpose()
}

/// ψ = f^{1/p} and its body-frame derivatives from body coordinates y:
/// ∇ψ = (ψ/(p f)) ∇f, ∇²ψ = (ψ/(p f)) [∇²f + (1/p − 1) ∇f ∇fᵀ / f].
#[inline]
fn psi_body(shape: &Shape, y: &Vector3<f64>) -> PsiEval {
    let (f, g, hd) = shape.f_grad_hess(y);
    let p = shape.p();
    if p == 1.0 {
        return PsiEval {
            psi: f,
            grad: g,
            hess: Matrix3::from_diagonal(&hd),
        };
    }
    let psi = shape.psi_from_f(f);
    let c = psi / (p * f);
    let k = (1.0 / p - 1.0) / f;
    let gc = g * c;
    let mut hess = gc * (g.transpose() * k);
    for d in 0..3 {
        hess[(d, d)] += hd[d] * c;
    }
    PsiEval {
        psi,
        grad: gc,
        hess,
    }
}

/// A factorised symmetric positive semi-definite 3×3 matrix A, for solves A x = b: by the
/// adjugate when A is well conditioned, otherwise LDLᵀ, regularising A by 1e-13 of its trace
/// (flat faces and sharp tips make it singular to working precision), raised if a pivot is still
/// not positive. Solves come scaled, s x with s = det A for the adjugate (one division, left to
/// the caller so that it can run beside the caller's own) and s = 1 for LDLᵀ.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Spd3 {
    Adjugate(Adjugate3),
    Ldl(Ldl3),
}

impl Spd3 {
    /// `None` if A is not finite or not positive semi-definite beyond the regularisation.
    #[inline]
    pub fn new(a: &Matrix3<f64>) -> Option<Spd3> {
        let tr = a.trace();
        if !tr.is_finite() || tr <= 0.0 {
            return None;
        }
        let adj = Adjugate3::new(a);
        if adj.well_conditioned(tr) {
            return Some(Spd3::Adjugate(adj));
        }
        Ldl3::regularised(a, tr).map(Spd3::Ldl)
    }

    /// The scale s > 0 of [`Spd3::solve_scaled`].
    #[inline]
    pub fn scale(&self) -> f64 {
        match self {
            Spd3::Adjugate(adj) => adj.det,
            Spd3::Ldl(_) => 1.0,
        }
    }

    /// s A⁻¹ b.
    #[inline]
    pub fn solve_scaled(&self, b: &Vector3<f64>) -> Vector3<f64> {
        match self {
            Spd3::Adjugate(adj) => adj.apply(b),
            Spd3::Ldl(f) => f.solve(b),
        }
    }
}

/// [`Spd3`] for two right-hand sides at once: (s A⁻¹b, s A⁻¹c, s). Written out rather than
/// through the enum so that the well-conditioned path returns straight from the adjugate (the
/// primal Newton step's critical path, 3% of a warm solve).
#[inline]
pub(crate) fn solve_spd3_scaled(
    a: &Matrix3<f64>,
    b: &Vector3<f64>,
    c: &Vector3<f64>,
) -> Option<(Vector3<f64>, Vector3<f64>, f64)> {
    let tr = a.trace();
    if !tr.is_finite() || tr <= 0.0 {
        return None;
    }
    let adj = Adjugate3::new(a);
    if adj.well_conditioned(tr) {
        return Some((adj.apply(b), adj.apply(c), adj.det));
    }
    Ldl3::regularised(a, tr).map(|f| (f.solve(b), f.solve(c), 1.0))
}

/// The adjugate (cofactors, upper triangle) and determinant of a symmetric 3×3 matrix.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Adjugate3 {
    cof: [f64; 6],
    det: f64,
}

impl Adjugate3 {
    #[inline]
    fn new(a: &Matrix3<f64>) -> Adjugate3 {
        let cof = [
            a[(1, 1)] * a[(2, 2)] - a[(1, 2)] * a[(1, 2)],
            a[(0, 2)] * a[(1, 2)] - a[(0, 1)] * a[(2, 2)],
            a[(0, 1)] * a[(1, 2)] - a[(0, 2)] * a[(1, 1)],
            a[(0, 0)] * a[(2, 2)] - a[(0, 2)] * a[(0, 2)],
            a[(0, 1)] * a[(0, 2)] - a[(0, 0)] * a[(1, 2)],
            a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(0, 1)],
        ];
        let det = a[(0, 0)] * cof[0] + a[(0, 1)] * cof[1] + a[(0, 2)] * cof[2];
        Adjugate3 { cof, det }
    }

    /// det ≥ 1e-6 tr³ bounds κ by 1e6, far above the regularisation: the adjugate is then exact
    /// to κ ε once divided by the determinant.
    #[inline]
    fn well_conditioned(&self, trace: f64) -> bool {
        self.det >= 1e-6 * trace * trace * trace
    }

    /// adj(A) v = det(A) A⁻¹ v.
    #[inline]
    fn apply(&self, v: &Vector3<f64>) -> Vector3<f64> {
        let c = &self.cof;
        Vector3::new(
            c[0] * v.x + c[1] * v.y + c[2] * v.z,
            c[1] * v.x + c[3] * v.y + c[4] * v.z,
            c[2] * v.x + c[4] * v.y + c[5] * v.z,
        )
    }
}

/// LDLᵀ factorisation of a symmetric 3×3 matrix plus μI (unrolled).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Ldl3 {
    l10: f64,
    l20: f64,
    l21: f64,
    inv_d: [f64; 3],
}

impl Ldl3 {
    /// A + μI with μ = 1e-13 tr(A), raised a hundredfold until every pivot is positive.
    #[inline]
    fn regularised(a: &Matrix3<f64>, trace: f64) -> Option<Ldl3> {
        let mut mu = 1e-13 * trace;
        for _ in 0..8 {
            if let Some(f) = Ldl3::new(a, mu) {
                return Some(f);
            }
            mu *= 100.0;
        }
        None
    }

    #[inline]
    fn new(a: &Matrix3<f64>, mu: f64) -> Option<Ldl3> {
        // three divisions (the pivots' reciprocals), the rest products
        let d0 = a[(0, 0)] + mu;
        if d0.is_nan() || d0 <= 0.0 {
            return None;
        }
        let i0 = 1.0 / d0;
        let l10 = a[(1, 0)] * i0;
        let l20 = a[(2, 0)] * i0;
        let d1 = a[(1, 1)] + mu - l10 * a[(1, 0)];
        if d1.is_nan() || d1 <= 0.0 {
            return None;
        }
        let i1 = 1.0 / d1;
        let l21 = (a[(2, 1)] - l20 * a[(1, 0)]) * i1;
        let d2 = a[(2, 2)] + mu - l20 * a[(2, 0)] - l21 * l21 * d1;
        if d2.is_nan() || d2 <= 0.0 {
            return None;
        }
        Some(Ldl3 {
            l10,
            l20,
            l21,
            inv_d: [i0, i1, 1.0 / d2],
        })
    }

    #[inline]
    fn solve(&self, b: &Vector3<f64>) -> Vector3<f64> {
        let y0 = b.x;
        let y1 = b.y - self.l10 * y0;
        let y2 = b.z - self.l20 * y0 - self.l21 * y1;
        let z2 = y2 * self.inv_d[2];
        let z1 = y1 * self.inv_d[1] - self.l21 * z2;
        let z0 = y0 * self.inv_d[0] - self.l10 * z1 - self.l20 * z2;
        Vector3::new(z0, z1, z2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::SolverSettings;

    /// Both solvers, checked to agree, unscaled.
    fn solve_spd3(
        a: &Matrix3<f64>,
        b: &Vector3<f64>,
        c: &Vector3<f64>,
    ) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let (x, y, s) = solve_spd3_scaled(a, b, c)?;
        let f = Spd3::new(a).expect("same factorisation");
        assert_eq!(f.scale(), s);
        assert_eq!(f.solve_scaled(b), x);
        assert_eq!(f.solve_scaled(c), y);
        Some((x / s, y / s))
    }

    /// The bound evaluated at scale s is max(g_i, g_j)(x) to rounding, whatever s: gauges are
    /// homogeneous of degree one about their centres. Checked against the gauges from exact
    /// powers, for two particles of one p and different axes; 16 ε covers the division by s
    /// (≲ 1 ulp in g), the series powers (≤ 4 ε), the root (≤ 4 ε) and the product by s.
    #[test]
    fn upper_bound_at_any_scale_is_the_gauge_maximum() {
        use nalgebra::UnitQuaternion;
        for (p, axes_i, axes_j) in [
            (0.85, [0.7, 1.0, 2.0], [1.0, 0.8, 1.3]),
            (1.5, [1.0; 3], [0.9, 1.2, 1.0]),
            (1.0, [0.8, 1.0, 1.25], [1.0; 3]),
        ] {
            let (si, sj) = (
                Shape::new(p, axes_i).unwrap(),
                Shape::new(p, axes_j).unwrap(),
            );
            let pi = Pose::new(
                Vector3::new(1.1, -0.4, 0.9),
                UnitQuaternion::from_euler_angles(0.3, -1.2, 2.0),
            );
            let pj = Pose::new(
                Vector3::new(-0.2, 0.3, -0.5),
                UnitQuaternion::from_euler_angles(-0.7, 0.4, 0.1),
            );
            let mut anchors = PairAnchors::default();
            let frame = PairFrame::new(&si, &pi, &sj, &pj, &mut anchors);
            let gauge = |shape: &Shape, y: &Vector3<f64>| shape.f(y).powf(1.0 / (2.0 * p));
            for x in [
                Vector3::new(0.4, -0.1, 0.8),
                Vector3::new(1.3, 0.2, -0.3),
                frame.r * 0.45,
            ] {
                let exact = gauge(&si, &frame.body_i(&x)).max(gauge(&sj, &x));
                // 1 + 1e-9 right after 1 keeps the anchors of the first: the series path
                for s in [1.0, 1.0 + 1e-9, 0.6, 0.97, 1.3, 1.9] {
                    let got = frame.upper_bound(&x, s);
                    assert!(
                        (got - exact).abs() <= 16.0 * f64::EPSILON * exact,
                        "p={p} s={s}: {got} vs {exact}"
                    );
                }
            }
        }
    }

    /// At the support form's solution of a pair with |η − 1| far beyond the series' window,
    /// the bound at scale η is served by the anchors the solve set at the unit-scale support
    /// points (none moves: a `powf` would re-anchor), while the same bound at scale 1 misses.
    #[test]
    fn upper_bound_at_the_solutions_scale_uses_the_solves_anchors() {
        use nalgebra::UnitQuaternion;
        let (si, sj) = (
            Shape::new(0.85, [0.7, 1.0, 2.0]).unwrap(),
            Shape::new(0.85, [1.0, 0.8, 1.3]).unwrap(),
        );
        let q = UnitQuaternion::from_euler_angles(0.3, -1.2, 2.0);
        let pj = Pose::new(
            Vector3::zeros(),
            UnitQuaternion::from_euler_angles(-0.7, 0.4, 0.1),
        );
        for (d, overlapping) in [(1.7, true), (3.4, false)] {
            let pi = Pose::new(Vector3::new(d, 0.3 * d, -0.2 * d), q);
            let mut anchors = PairAnchors::default();
            let frame = PairFrame::new(&si, &pi, &sj, &pj, &mut anchors);
            let c = super::super::support::solve(&frame, &SolverSettings::default(), None)
                .expect("support form converges");
            assert_eq!(c.eta < 1.0, overlapping, "η = {}", c.eta);
            assert!((c.eta - 1.0).abs() > 0.05, "η = {}", c.eta);
            let cells =
                |f: &PairFrame| [&f.pow_fi, &f.pow_fj].map(|a| a.each_ref().map(|c| c.get()));
            let before = cells(&frame);
            frame.upper_bound(&c.point, c.eta);
            assert_eq!(cells(&frame), before, "η = {}: a power re-anchored", c.eta);
            frame.upper_bound(&c.point, 1.0);
            assert_ne!(cells(&frame), before, "η = {}: scale 1 should miss", c.eta);
        }
    }

    #[test]
    fn ldl_solves_spd_and_regularises_singular() {
        let a = Matrix3::new(4.0, 1.0, 0.5, 1.0, 3.0, -0.2, 0.5, -0.2, 2.0);
        let b = Vector3::new(1.0, -2.0, 0.5);
        let (x, y) = solve_spd3(&a, &b, &a.column(0).into()).unwrap();
        // well conditioned (κ ≈ 3): the adjugate, exact to a few κ ε
        assert!((a * x - b).norm() < 1e-14 * b.norm());
        assert!((y - Vector3::x()).norm() < 1e-14);
        // κ = 2e9: LDLᵀ with μ = 1e-13 tr(A) = 3e-13, whose residual μ|x| is the method
        let a = Matrix3::from_diagonal(&Vector3::new(2.0, 1.0, 1e-9));
        let b = Vector3::new(1.0, 1.0, 1e-9);
        let (x, _) = solve_spd3(&a, &b, &b).unwrap();
        assert!((a * x - b).norm() < 1e-12, "{x}");
        assert!((x - Vector3::new(0.5, 1.0, 1.0)).norm() < 1e-3, "{x}");
        // rank one: finite, and exact on its range up to the regularisation
        let v = Vector3::new(1.0, 2.0, 2.0);
        let a = v * v.transpose();
        let (x, _) = solve_spd3(&a, &v, &v).unwrap();
        assert!(x.iter().all(|c| c.is_finite()));
        assert!((a * x - v).norm() < 1e-9 * v.norm());
        assert!(solve_spd3(&Matrix3::from_element(f64::NAN), &v, &v).is_none());
    }
}
