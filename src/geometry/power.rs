//! Fast evaluation of t^e for t ≥ 0 and a fixed exponent e.
//!
//! The contact solvers raise every coordinate to the shape exponent 2p (implicit form) or the dual
//! exponent q = 2p/(2p − 1) (support form) several times per iteration, and `powf` is the dearest
//! operation there. The exponents of the paper (p = 0.75, 1.25, 1.5, 2, …) are often integers, half-integers or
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
    pub fn eval_with_two_lower(self, t: f64) -> Option<(f64, f64, f64)> {
        let low = match self {
            Power::Int(n) if n >= 2 => small_powi(t, n - 2),
            Power::HalfInt(n) if n >= 2 => small_powi(t, n - 2) * t.sqrt(),
            _ => return None,
        };
        let mid = low * t;
        Some((mid * t, mid, low))
    }
}

/// A fixed exponent a with the binomial series that serves v^a near an anchor (v₀, v₀^a):
/// v^a = y₀ (1 + x)^a with x = (v − v₀)/v₀, summed to x⁴, at a few products instead of a `powf`.
/// Within |x| ≤ `window` the truncation |C(a, 5)| |x|⁵ stays below 0.05 · 2⁻⁵⁰ ≈ 4.4e-17
/// relative (below rounding): the window is 2⁻¹⁰ unless |C(a, 5)| > 0.05 (exponents above about
/// 4.3), where it narrows. Exponents that `Power` takes exactly (integers, halves, quarters) skip
/// the series.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeriesPower {
    power: Power,
    /// Binomial coefficients C(a, k), k = 1…4.
    c: [f64; 4],
    window: f64,
}

impl SeriesPower {
    pub fn new(power: Power) -> SeriesPower {
        let a = power.exponent();
        let c2 = a * (a - 1.0) * 0.5;
        let c3 = c2 * (a - 2.0) * (1.0 / 3.0);
        let c4 = c3 * (a - 3.0) * 0.25;
        let c5 = (c4 * (a - 4.0) * 0.2).abs();
        let window = if c5 <= 0.05 {
            1.0 / 1024.0
        } else {
            (0.05 / c5).powf(0.2) / 1024.0
        };
        SeriesPower {
            power,
            c: [a, c2, c3, c4],
            window,
        }
    }

    pub fn power(&self) -> Power {
        self.power
    }

    /// t^a by `Power::eval` (no anchor).
    #[inline(always)]
    pub fn exact(&self, t: f64) -> f64 {
        self.power.eval(t)
    }

    /// True when values need `powf` (a general exponent), so that anchoring pays.
    #[inline]
    pub fn general(&self) -> bool {
        matches!(self.power, Power::General(_))
    }

    /// v^a for v ≥ 0: exactly when `Power` can, else by the series about `anchor` when v lies in
    /// its window, else by `powf`, re-anchoring at v.
    #[inline(always)]
    pub fn eval(&self, anchor: &Cell<Anchor>, v: f64) -> f64 {
        let Power::General(a) = self.power else {
            return self.power.eval(v);
        };
        let Anchor { v0, inv0, y0 } = anchor.get();
        let x = (v - v0) * inv0;
        if x.abs() <= self.window {
            let [c1, c2, c3, c4] = self.c;
            return y0 + y0 * (x * (c1 + x * (c2 + x * (c3 + x * c4))));
        }
        self.eval_exact(anchor, v, a)
    }

    /// v^a by `powf`, anchoring there (outside the series' range).
    #[cold]
    #[inline(never)]
    fn eval_exact(&self, anchor: &Cell<Anchor>, v: f64, a: f64) -> f64 {
        if !(v > 0.0 && v.is_finite()) {
            return self.power.eval(v);
        }
        let y = v.powf(a);
        anchor.set(Anchor {
            v0: v,
            inv0: 1.0 / v,
            y0: y,
        });
        y
    }
}

/// The last exact evaluation (v₀, 1/v₀, v₀^a) of a [`SeriesPower`]; [`Anchor::UNSET`] serves
/// nothing. A contact solve evaluates each particle's functions at nearby arguments several
/// times (Newton iterates from a warm start, then the certificate), so one anchor serves most.
/// Held in a `Cell` by whoever evaluates (a contact's warm start keeps its anchors as plain data).
#[derive(Clone, Copy, Debug)]
pub struct Anchor {
    v0: f64,
    inv0: f64,
    y0: f64,
}

impl Default for Anchor {
    #[inline]
    fn default() -> Anchor {
        Anchor::UNSET
    }
}

/// Bit for bit, so that unset (NaN) anchors compare equal.
impl PartialEq for Anchor {
    fn eq(&self, other: &Anchor) -> bool {
        [self.v0, self.inv0, self.y0].map(f64::to_bits)
            == [other.v0, other.inv0, other.y0].map(f64::to_bits)
    }
}

impl Anchor {
    pub const UNSET: Anchor = Anchor {
        v0: f64::NAN,
        inv0: f64::NAN,
        y0: f64::NAN,
    };

    /// Anchors `cell` at a known pair (v₀, y₀ = v₀^a), accurate to a few ulps (an anchor's error
    /// passes into the values it serves, relative); ignored unless both are positive and finite.
    #[inline]
    pub fn set(cell: &Cell<Anchor>, v0: f64, y0: f64) {
        if v0 > 0.0 && v0.is_finite() && y0 > 0.0 && y0.is_finite() {
            cell.set(Anchor {
                v0,
                inv0: 1.0 / v0,
                y0,
            });
        }
    }
}

/// A root v ↦ v^a (0 < a < 1) and, when the inverse power (exponent 1/a) needs no `powf`, that
/// inverse: it anchors the root without one ([`AnchoredRoot::seed`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Root {
    series: SeriesPower,
    inverse: Option<Power>,
}

impl Root {
    /// The root `root` (exponent a) and its inverse (exponent 1/a).
    pub fn new(root: Power, inverse: Power) -> Root {
        let series = SeriesPower::new(root);
        Root {
            series,
            inverse: (series.general() && !matches!(inverse, Power::General(_))).then_some(inverse),
        }
    }

    /// The root as a [`SeriesPower`].
    #[inline]
    pub fn series(&self) -> &SeriesPower {
        &self.series
    }
}

/// A [`Root`] with its anchor (held elsewhere: a contact's warm start keeps it).
#[derive(Clone, Copy, Debug)]
pub struct AnchoredRoot<'a> {
    root: &'a Root,
    anchor: &'a Cell<Anchor>,
}

impl<'a> AnchoredRoot<'a> {
    #[inline]
    pub fn new(root: &'a Root, anchor: &'a Cell<Anchor>) -> AnchoredRoot<'a> {
        AnchoredRoot { root, anchor }
    }

    /// True when [`AnchoredRoot::seed`] does something (the root needs `powf`, its inverse not).
    #[inline]
    pub fn seedable(&self) -> bool {
        self.root.inverse.is_some()
    }

    /// Anchors at an estimate y₀ of a coming value: (y₀^{1/a}, y₀) is an exact pair when the
    /// inverse power is one `Power` takes by products and square roots, so no `powf` is needed at
    /// all (a contact's η, or its support values from the tangency point, predict the
    /// certificate's roots). Otherwise nothing changes.
    ///
    /// An anchor already serving y₀ (|y₀ − y₀'| ≤ a w/2 · y₀', w the series' window, so that v
    /// lies within w of v₀ to first order) is kept: a solve's second prediction (the
    /// certificate's, from its own candidate) then costs a comparison, not an inversion and a
    /// division.
    #[inline(always)]
    pub fn seed(&self, y0: f64) {
        if let Some(inverse) = self.root.inverse {
            let kept = self.anchor.get().y0;
            // false for a NaN anchor (before the first evaluation), which is then replaced
            let s = &self.root.series;
            let served = (y0 - kept).abs() <= s.c[0] * (0.5 * s.window) * kept;
            if !served {
                self.reseed(inverse, y0);
            }
        }
    }

    /// Anchors at (y₀^{1/a}, y₀) by the inverse power.
    #[inline(never)]
    fn reseed(&self, inverse: Power, y0: f64) {
        if y0 > 0.0 && y0.is_finite() {
            Anchor::set(self.anchor, inverse.eval(y0), y0);
        }
    }

    /// v^a for v ≥ 0.
    #[inline(always)]
    pub fn eval(&self, v: f64) -> f64 {
        self.root.series.eval(self.anchor, v)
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
            let anchor = Cell::new(Anchor::UNSET);
            let spec = Root::new(Power::new(a), Power::new(1.0 / a));
            let root = AnchoredRoot::new(&spec, &anchor);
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

    /// Exponents above 1 (a shape's 2p and q) take the same series, in a window narrowed where
    /// |C(a, 5)| > 0.05 so that the truncation stays below 0.05 · 2⁻⁵⁰.
    #[test]
    fn series_powers_above_one_match_powf() {
        for &a in &[1.7, 1.6, 2.4285714285714284, 2.6666666666666665, 4.9, 5.9] {
            let sp = SeriesPower::new(Power::new(a));
            assert!(sp.general(), "{a}");
            let c5 = (a * (a - 1.0) * (a - 2.0) * (a - 3.0) * (a - 4.0) / 120.0).abs();
            let w = sp.window;
            assert!(w <= 1.0 / 1024.0 && c5 * w.powi(5) <= 0.05 * 2f64.powi(-50) * (1.0 + 1e-9));
            let anchor = Cell::new(Anchor::UNSET);
            for &v in &[
                2.5,
                2.5 * (1.0 + 1e-12),
                2.5 * (1.0 - 0.9 * w),
                2.5 * (1.0 + 0.97 * w),
                2.5 * (1.0 + 2.0 * w),
                2.5,
                0.0,
                1e-300,
                7.0,
                0.013,
            ] {
                let exact = if v == 0.0 { 0.0 } else { f64::powf(v, a) };
                let got = sp.eval(&anchor, v);
                assert!(
                    (got - exact).abs() <= 4.0 * f64::EPSILON * exact,
                    "a={a} v={v}: {got} vs {exact}"
                );
            }
        }
        // roots keep the full window (|C(a, 5)| ≤ 0.031 on (0, 1))
        for &a in &[0.1, 0.35, 0.5882352941176471, 0.9] {
            assert_eq!(SeriesPower::new(Power::General(a)).window, 1.0 / 1024.0);
        }
    }

    #[test]
    fn powers_down_by_products_match_powf() {
        for &e in &[2.0, 3.0, 6.0, 2.5, 3.5] {
            let pw = Power::new(e);
            for &t in &[0.0, 1e-8, 0.3, 1.0, 2.7] {
                let (a, b, c) = pw.eval_with_two_lower(t).expect("integer or half-integer");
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
        assert!(Power::new(1.5).eval_with_two_lower(1.0).is_none());
        assert!(Power::new(2.43).eval_with_two_lower(1.0).is_none());
    }

    #[test]
    fn seeded_roots_need_no_powf_and_match_it() {
        // p = 1.5: gauge root 1/3 seeded through t^3; support root 2/3 through t^1.5
        for (a, inv) in [(1.0 / 3.0, 3.0), (2.0 / 3.0, 1.5), (1.0 / 3.0, 3.0)] {
            let anchor = Cell::new(Anchor::UNSET);
            let spec = Root::new(Power::new(a), Power::new(inv));
            let root = AnchoredRoot::new(&spec, &anchor);
            assert!(root.seedable());
            let y0 = 0.987654321;
            root.seed(y0);
            let v0 = root.anchor.get().v0;
            assert!((v0 - f64::powf(y0, inv)).abs() <= 4.0 * f64::EPSILON * v0);
            for &v in &[v0, v0 * (1.0 + 3e-9), v0 * (1.0 - 5e-4)] {
                let exact = f64::powf(v, a);
                let got = root.eval(v);
                assert!((got - exact).abs() <= 4.0 * f64::EPSILON * exact, "{a} {v}");
                // still anchored at the seed: nothing was recomputed
                assert_eq!(root.anchor.get().y0, y0);
            }
            // a prediction the anchor serves keeps it; one outside its range replaces it
            root.seed(y0 * (1.0 + 0.5 * a / 2048.0));
            assert_eq!(root.anchor.get().y0, y0);
            let far = y0 * (1.0 + 2.0 * a / 2048.0);
            root.seed(far);
            assert_eq!(root.anchor.get().y0, far);
        }
        // a general inverse power (p = 1.25's q = 5/3) leaves the root alone
        let anchor = Cell::new(Anchor::UNSET);
        let spec = Root::new(Power::new(0.6), Power::new(5.0 / 3.0));
        let root = AnchoredRoot::new(&spec, &anchor);
        assert!(!root.seedable());
        root.seed(1.0);
        assert!(root.anchor.get().v0.is_nan());
    }
}
