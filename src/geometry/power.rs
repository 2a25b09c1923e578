//! Fast evaluation of t^e for t ≥ 0 and a fixed exponent e.
//!
//! The contact solvers raise every coordinate to the shape exponent 2p (implicit form) or the dual
//! exponent q = 2p/(2p − 1) (support form) several times per iteration. `powf` costs ~20 ns; the
//! exponents of the paper (p = 0.75, 1.25, 1.5, 2, …) are often integers, half-integers or
//! quarters, for which products and square roots are exact to rounding and several times faster.

use std::cell::Cell;

/// A fixed exponent, classified once so that `eval` takes the cheapest exact path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Power {
    /// t^n for a small positive integer n.
    Int(i32),
    /// t^n · √t (exponent n + 1/2).
    HalfInt(i32),
    /// (∜t)^k (exponent k/4, k odd).
    Quarter(i32),
    /// Any other exponent, by `powf`.
    General(f64),
}

impl Power {
    /// Classifies exponent `e` (> 0).
    pub fn new(e: f64) -> Power {
        let near = |m: f64| {
            let r = (m * e).round();
            ((m * e - r).abs() < 1e-12 && (1.0..=32.0).contains(&r)).then_some(r as i32)
        };
        if let Some(r) = near(2.0) {
            if r % 2 == 0 {
                Power::Int(r / 2)
            } else {
                Power::HalfInt(r / 2)
            }
        } else if let Some(r) = near(4.0) {
            Power::Quarter(r)
        } else {
            Power::General(e)
        }
    }

    /// The exponent as a number.
    pub fn exponent(self) -> f64 {
        match self {
            Power::Int(n) => n as f64,
            Power::HalfInt(n) => n as f64 + 0.5,
            Power::Quarter(k) => k as f64 / 4.0,
            Power::General(e) => e,
        }
    }

    /// t^e for t ≥ 0.
    #[inline(always)]
    pub fn eval(self, t: f64) -> f64 {
        match self {
            Power::Int(n) => small_powi(t, n),
            Power::HalfInt(0) => t.sqrt(),
            Power::HalfInt(n) => small_powi(t, n) * t.sqrt(),
            Power::Quarter(k) => small_powi(t.sqrt().sqrt(), k),
            Power::General(e) => {
                if t > 0.0 {
                    t.powf(e)
                } else {
                    0.0
                }
            }
        }
    }

    /// (t^e, t^{e−1}, t^{e−2}) by products (and one square root) when e is an integer or
    /// half-integer ≥ 2, as a support Hessian needs them; `None` otherwise (the caller divides).
    #[inline(always)]
    pub fn eval_down2(self, t: f64) -> Option<(f64, f64, f64)> {
        let low = match self {
            Power::Int(n) if n >= 2 => small_powi(t, n - 2),
            Power::HalfInt(n) if n >= 2 => small_powi(t, n - 2) * t.sqrt(),
            _ => return None,
        };
        let mid = low * t;
        Some((mid * t, mid, low))
    }
}

/// A root v ↦ v^a (0 < a < 1) that remembers its last exact evaluation (v₀, v₀^a) and serves
/// values within 2⁻¹⁰ of v₀ from the binomial series v₀^a (1 + x)^a, x = (v − v₀)/v₀, to x⁴:
/// the truncation, |C(a, 5)| x⁵ < 3e-17 relative, is below rounding, at a few products instead
/// of a `powf`. A contact solve evaluates the same particle's support function (and the common
/// gauge) at nearby arguments several times: Newton iterates from a warm start, then the
/// certificate. Roots that `Power` takes exactly (square roots, quarters) skip the memory.
#[derive(Clone, Debug)]
pub struct AnchoredRoot {
    power: Power,
    /// The inverse power (exponent 1/a), when it needs no `powf`: then [`AnchoredRoot::seed`]
    /// anchors without one.
    inverse: Option<Power>,
    c: [f64; 4],
    /// (v₀, 1/v₀, v₀^a); v₀ = NaN before the first evaluation.
    anchor: Cell<(f64, f64, f64)>,
}

impl AnchoredRoot {
    /// The root `power` (exponent a) and its inverse (exponent 1/a).
    #[inline]
    pub fn new(power: Power, inverse: Power) -> AnchoredRoot {
        let a = power.exponent();
        let general = matches!(power, Power::General(_));
        // binomial coefficients C(a, k), k = 1…4 (products only: built per pair frame)
        let c2 = a * (a - 1.0) * 0.5;
        let c3 = c2 * (a - 2.0) * (1.0 / 3.0);
        let c4 = c3 * (a - 3.0) * 0.25;
        AnchoredRoot {
            power,
            inverse: (general && !matches!(inverse, Power::General(_))).then_some(inverse),
            c: [a, c2, c3, c4],
            anchor: Cell::new((f64::NAN, f64::NAN, f64::NAN)),
        }
    }

    /// True when [`AnchoredRoot::seed`] does something (the root needs `powf`, its inverse not).
    #[inline]
    pub fn seedable(&self) -> bool {
        self.inverse.is_some()
    }

    /// Anchors at an estimate y₀ of a coming value: (y₀^{1/a}, y₀) is an exact pair when the
    /// inverse power is one `Power` takes by products and square roots, so no `powf` is needed at
    /// all (a contact's η, or its support values from the tangency point, predict the
    /// certificate's roots). Otherwise nothing changes.
    ///
    /// An anchor already serving y₀ (|y₀ − y₀'| ≤ a 2⁻¹¹ y₀', so that v lies within 2⁻¹⁰ of v₀ to
    /// first order) is kept: a solve's second prediction (the certificate's, from its own
    /// candidate) then costs a comparison, not an inversion and a division.
    #[inline(always)]
    pub fn seed(&self, y0: f64) {
        if let Some(inverse) = self.inverse {
            let kept = self.anchor.get().2;
            // false for a NaN anchor (before the first evaluation), which is then replaced
            let served = (y0 - kept).abs() <= self.c[0] * (1.0 / 2048.0) * kept;
            if !served {
                self.reseed(inverse, y0);
            }
        }
    }

    /// Anchors at (y₀^{1/a}, y₀) by the inverse power.
    #[inline(never)]
    fn reseed(&self, inverse: Power, y0: f64) {
        if y0 > 0.0 && y0.is_finite() {
            let v0 = inverse.eval(y0);
            if v0 > 0.0 && v0.is_finite() {
                self.anchor.set((v0, 1.0 / v0, y0));
            }
        }
    }

    /// v^a for v ≥ 0.
    #[inline(always)]
    pub fn eval(&self, v: f64) -> f64 {
        let Power::General(a) = self.power else {
            return self.power.eval(v);
        };
        let (v0, inv0, y0) = self.anchor.get();
        let x = (v - v0) * inv0;
        if x.abs() <= 1.0 / 1024.0 {
            let [c1, c2, c3, c4] = self.c;
            return y0 + y0 * (x * (c1 + x * (c2 + x * (c3 + x * c4))));
        }
        self.eval_exact(v, a)
    }

    /// v^a by `powf`, anchoring there (outside the series' range).
    #[cold]
    #[inline(never)]
    fn eval_exact(&self, v: f64, a: f64) -> f64 {
        if !(v > 0.0 && v.is_finite()) {
            return self.power.eval(v);
        }
        let y = v.powf(a);
        self.anchor.set((v, 1.0 / v, y));
        y
    }
}

/// x^k for small k ≥ 0 by repeated squaring inline (a few ulps; no call into the runtime).
#[inline(always)]
fn small_powi(x: f64, k: i32) -> f64 {
    let x2 = x * x;
    match k {
        0 => 1.0,
        1 => x,
        2 => x2,
        3 => x2 * x,
        4 => x2 * x2,
        5 => x2 * x2 * x,
        6 => x2 * x2 * x2,
        7 => x2 * x2 * x2 * x,
        8 => {
            let x4 = x2 * x2;
            x4 * x4
        }
        _ => x.powi(k),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classification_and_values_match_powf() {
        for &e in &[
            1.0,
            2.0,
            3.0,
            4.0,
            6.0,
            0.5,
            1.5,
            2.5,
            1.7,
            4.0 / 3.0,
            2.4285714,
        ] {
            let pw = Power::new(e);
            assert!((pw.exponent() - e).abs() < 1e-12, "{e}");
            for &t in &[0.0, 1e-300, 1e-8, 0.3, 1.0, 2.7, 1e5] {
                let exact = if t == 0.0 { 0.0 } else { f64::powf(t, e) };
                let got = pw.eval(t);
                // products of k correctly rounded roots: at most ~k + 1 ulps (k ≤ 4 here)
                assert!(
                    (got - exact).abs() <= 8.0 * f64::EPSILON * exact.abs(),
                    "e={e} t={t}: {got} vs {exact}"
                );
            }
        }
        assert_eq!(Power::new(3.0), Power::Int(3));
        assert_eq!(Power::new(1.5), Power::HalfInt(1));
        assert!(matches!(Power::new(1.7), Power::General(_)));
        // thirds go to powf: glibc's pow is cheaper than the runtime's correctly rounded cbrt
        assert!(matches!(Power::new(2.0 / 3.0), Power::General(_)));
        assert_eq!(Power::new(0.25), Power::Quarter(1));
    }

    #[test]
    fn anchored_root_matches_powf_near_and_far_from_its_anchor() {
        for &a in &[1.0 / 3.0, 2.0 / 3.0, 0.6, 0.85 / 1.7, 0.125] {
            let root = AnchoredRoot::new(Power::new(a), Power::new(1.0 / a));
            // the first value anchors; then values within 2^-10 (series) and beyond (re-anchor)
            for &v in &[
                2.5,
                2.5 * (1.0 + 1e-12),
                2.5 * (1.0 - 9e-4),
                2.5 * (1.0 + 9.7e-4),
                2.5 * (1.0 + 2e-3),
                2.5,
                0.0,
                1e-300,
                7.0,
            ] {
                let exact = if v == 0.0 { 0.0 } else { f64::powf(v, a) };
                let got = root.eval(v);
                // series truncation < 3e-17 relative plus a few roundings of y0 (1 + x(…))
                assert!(
                    (got - exact).abs() <= 4.0 * f64::EPSILON * exact,
                    "a={a} v={v}: {got} vs {exact}"
                );
            }
        }
    }

    #[test]
    fn powers_down_by_products_match_powf() {
        for &e in &[2.0, 3.0, 6.0, 2.5, 3.5] {
            let pw = Power::new(e);
            for &t in &[0.0, 1e-8, 0.3, 1.0, 2.7] {
                let (a, b, c) = pw.eval_down2(t).expect("integer or half-integer");
                for (got, k) in [(a, 0.0), (b, 1.0), (c, 2.0)] {
                    let exact = if t == 0.0 && e - k > 0.0 {
                        0.0
                    } else {
                        f64::powf(t, e - k)
                    };
                    assert!(
                        (got - exact).abs() <= 8.0 * f64::EPSILON * exact,
                        "{e} {t} {k}"
                    );
                }
            }
        }
        assert!(Power::new(1.5).eval_down2(1.0).is_none());
        assert!(Power::new(2.43).eval_down2(1.0).is_none());
    }

    #[test]
    fn seeded_roots_need_no_powf_and_match_it() {
        // p = 1.5: gauge root 1/3 seeded through t^3; support root 2/3 through t^1.5
        for (a, inv) in [(1.0 / 3.0, 3.0), (2.0 / 3.0, 1.5), (1.0 / 3.0, 3.0)] {
            let root = AnchoredRoot::new(Power::new(a), Power::new(inv));
            assert!(root.seedable());
            let y0 = 0.987654321;
            root.seed(y0);
            let (v0, _, _) = root.anchor.get();
            assert!((v0 - f64::powf(y0, inv)).abs() <= 4.0 * f64::EPSILON * v0);
            for &v in &[v0, v0 * (1.0 + 3e-9), v0 * (1.0 - 5e-4)] {
                let exact = f64::powf(v, a);
                let got = root.eval(v);
                assert!((got - exact).abs() <= 4.0 * f64::EPSILON * exact, "{a} {v}");
                // still anchored at the seed: nothing was recomputed
                assert_eq!(root.anchor.get().2, y0);
            }
            // a prediction the anchor serves keeps it; one outside its range replaces it
            root.seed(y0 * (1.0 + 0.5 * a / 2048.0));
            assert_eq!(root.anchor.get().2, y0);
            let far = y0 * (1.0 + 2.0 * a / 2048.0);
            root.seed(far);
            assert_eq!(root.anchor.get().2, far);
        }
        // a general inverse power (p = 1.25's q = 5/3) leaves the root alone
        let root = AnchoredRoot::new(Power::new(0.6), Power::new(5.0 / 3.0));
        assert!(!root.seedable());
        root.seed(1.0);
        assert!(root.anchor.get().0.is_nan());
    }
}
