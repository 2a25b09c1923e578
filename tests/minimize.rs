//! The generic minimisers on textbook problems: SPD quadratics, Rosenbrock, a rigid alignment on
//! SE(3) with quaternion retraction; every stop criterion; failures (wrong-sign gradient,
//! non-smooth, non-finite) reported as such; flat functions; determinism.

use nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3};
use superjam::minimize::{
    Algorithm, FireParams, LbfgsParams, Minimization, Minimizer, Norm, Objective, StopCriteria,
    StopReason,
};

// ---------------------------------------------------------------------------------------------
// Objectives
// ---------------------------------------------------------------------------------------------

/// A function on Rⁿ (retraction x ← x + δ). Counts how many retracts did not directly follow a
/// `set_state` (L-BFGS's line search must always restart from its start point). With `m_inv`
/// set it offers M⁻¹ as preconditioner, counting the directions it was applied to. Its own stop
/// test ([`Objective::stop_here`]) records every value it is asked about, counts the calls made
/// elsewhere than at its latest evaluation (moved since, or other value and gradient), and holds
/// at values ≤ `stop_at`.
struct Flat<F: FnMut(&[f64], &mut [f64]) -> f64> {
    x: Vec<f64>,
    f: F,
    just_set: bool,
    loose_retracts: usize,
    m_inv: Option<DMatrix<f64>>,
    preconditioned: usize,
    stop_at: Option<f64>,
    asked: Vec<f64>,
    asked_elsewhere: usize,
    /// No set_state or retract since the last evaluation.
    evaluated_here: bool,
}

impl<F: FnMut(&[f64], &mut [f64]) -> f64> Flat<F> {
    fn new(x: Vec<f64>, f: F) -> Self {
        Flat {
            x,
            f,
            just_set: false,
            loose_retracts: 0,
            m_inv: None,
            preconditioned: 0,
            stop_at: None,
            asked: vec![],
            asked_elsewhere: 0,
            evaluated_here: false,
        }
    }

    fn value(&mut self) -> f64 {
        let mut g = vec![0.0; self.x.len()];
        (self.f)(&self.x, &mut g)
    }
}

impl<F: FnMut(&[f64], &mut [f64]) -> f64> Objective for Flat<F> {
    type State = Vec<f64>;
    fn dim(&self) -> usize {
        self.x.len()
    }
    fn state(&self) -> Vec<f64> {
        self.x.clone()
    }
    fn set_state(&mut self, s: &Vec<f64>) {
        self.x.copy_from_slice(s);
        self.just_set = true;
        self.evaluated_here = false;
    }
    fn retract(&mut self, delta: &[f64]) {
        if !self.just_set {
            self.loose_retracts += 1;
        }
        self.just_set = false;
        self.evaluated_here = false;
        self.x.iter_mut().zip(delta).for_each(|(x, d)| *x += d);
    }
    fn value_grad(&mut self, grad: &mut [f64]) -> f64 {
        self.just_set = false;
        self.evaluated_here = true;
        (self.f)(&self.x, grad)
    }
    fn precondition(&mut self, v: &mut [f64]) -> bool {
        let Some(m_inv) = &self.m_inv else {
            return false;
        };
        let r = m_inv * DVector::from_column_slice(v);
        v.copy_from_slice(r.as_slice());
        self.preconditioned += 1;
        true
    }
    fn stop_here(&mut self, value: f64, grad: &[f64]) -> bool {
        let mut g = vec![0.0; self.x.len()];
        let f = (self.f)(&self.x, &mut g);
        if !self.evaluated_here
            || f.to_bits() != value.to_bits()
            || g.iter().zip(grad).any(|(a, b)| a != b)
        {
            self.asked_elsewhere += 1;
        }
        self.asked.push(value);
        self.stop_at.is_some_and(|t| value <= t)
    }
}

/// f = ½ (x − x*)ᵀ A (x − x*) + f*, A = Qᵀ diag(λ) Q with λ from 1 to `cond`, Q orthogonal
/// (QR of a fixed matrix).
struct Quadratic {
    a: DMatrix<f64>,
    x_star: DVector<f64>,
    f_star: f64,
}

impl Quadratic {
    fn new(n: usize, cond: f64, f_star: f64) -> Self {
        let m = DMatrix::from_fn(n, n, |i, j| ((7 * i + 3 * j + 1) as f64).sin());
        let q = m.qr().q();
        let lambda = DVector::from_fn(n, |i, _| {
            1.0 + (cond - 1.0) * i as f64 / (n.max(2) - 1) as f64
        });
        let a = q.transpose() * DMatrix::from_diagonal(&lambda) * q;
        let a = 0.5 * (&a + a.transpose());
        let x_star = DVector::from_fn(n, |i, _| (i as f64 * 0.7).cos());
        Quadratic { a, x_star, f_star }
    }

    fn eval(&self, x: &[f64], g: &mut [f64]) -> f64 {
        let e = DVector::from_column_slice(x) - &self.x_star;
        let ae = &self.a * &e;
        g.copy_from_slice(ae.as_slice());
        0.5 * e.dot(&ae) + self.f_star
    }

    fn objective(&self, x0: Vec<f64>) -> Flat<impl FnMut(&[f64], &mut [f64]) -> f64 + '_> {
        Flat::new(x0, move |x, g| self.eval(x, g))
    }
}

/// Chained Rosenbrock, f = Σ 100 (x_{i+1} − x_i²)² + (1 − x_i)², minimum 0 at (1, …, 1).
fn rosenbrock(x: &[f64], g: &mut [f64]) -> f64 {
    g.iter_mut().for_each(|gi| *gi = 0.0);
    let mut f = 0.0;
    for i in 0..x.len() - 1 {
        let a = x[i + 1] - x[i] * x[i];
        let b = 1.0 - x[i];
        f += 100.0 * a * a + b * b;
        g[i] += -400.0 * a * x[i] - 2.0 * b;
        g[i + 1] += 200.0 * a;
    }
    f
}

/// The classic start (−1.2, 1, −1.2, 1, …).
fn rosenbrock_start(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| if i % 2 == 0 { -1.2 } else { 1.0 })
        .collect()
}

/// A rigid body (rotation q, translation t) moving body points u_k onto lab targets w_k;
/// f = ½ Σ |q u_k + t − w_k|². Tangent coordinates (δt, θ), θ a lab-frame rotation vector:
/// t ← t + δt, q ← exp(θ/2) ⊗ q. Gradient: ∂f/∂t = Σ r_k, ∂f/∂θ = Σ (q u_k) × r_k with
/// r_k = q u_k + t − w_k.
struct Alignment {
    q: UnitQuaternion<f64>,
    t: Vector3<f64>,
    body: Vec<Vector3<f64>>,
    targets: Vec<Vector3<f64>>,
    just_set: bool,
    loose_retracts: usize,
}

impl Alignment {
    fn new(q_true: UnitQuaternion<f64>, t_true: Vector3<f64>) -> Self {
        let body = vec![
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(0.0, 2.0, 0.0),
            Vector3::new(0.0, 0.0, 0.5),
            Vector3::new(-1.0, 0.3, 0.2),
        ];
        let targets = body.iter().map(|u| q_true * u + t_true).collect();
        Alignment {
            q: UnitQuaternion::identity(),
            t: Vector3::zeros(),
            body,
            targets,
            just_set: false,
            loose_retracts: 0,
        }
    }
}

impl Objective for Alignment {
    type State = (UnitQuaternion<f64>, Vector3<f64>);
    fn dim(&self) -> usize {
        6
    }
    fn state(&self) -> Self::State {
        (self.q, self.t)
    }
    fn set_state(&mut self, s: &Self::State) {
        (self.q, self.t) = *s;
        self.just_set = true;
    }
    fn retract(&mut self, d: &[f64]) {
        if !self.just_set {
            self.loose_retracts += 1;
        }
        self.just_set = false;
        self.t += Vector3::new(d[0], d[1], d[2]);
        self.q = UnitQuaternion::from_scaled_axis(Vector3::new(d[3], d[4], d[5])) * self.q;
    }
    fn value_grad(&mut self, grad: &mut [f64]) -> f64 {
        self.just_set = false;
        let mut f = 0.0;
        let mut gt = Vector3::zeros();
        let mut gr = Vector3::zeros();
        for (u, w) in self.body.iter().zip(&self.targets) {
            let p = self.q * u;
            let r = p + self.t - w;
            f += 0.5 * r.norm_squared();
            gt += r;
            gr += p.cross(&r);
        }
        grad[..3].copy_from_slice(gt.as_slice());
        grad[3..].copy_from_slice(gr.as_slice());
        f
    }
}

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

fn lbfgs() -> LbfgsParams {
    LbfgsParams::default()
}

fn fire() -> FireParams {
    FireParams::default()
}

fn max_err(x: &[f64], target: &[f64]) -> f64 {
    x.iter()
        .zip(target)
        .fold(0.0, |m: f64, (a, b)| m.max((a - b).abs()))
}

/// The report's numbers describe the state the objective was left in.
fn assert_report_matches_state<O: Objective>(obj: &mut O, r: &Minimization) {
    let mut g = vec![0.0; obj.dim()];
    let f = obj.value_grad(&mut g);
    assert_eq!(f.to_bits(), r.value.to_bits(), "{r:?}");
    assert_eq!(Norm::MaxAbs.of(&g).to_bits(), r.grad_max_abs.to_bits());
    assert_eq!(Norm::Rms.of(&g).to_bits(), r.grad_rms.to_bits());
}

// ---------------------------------------------------------------------------------------------
// Convergence
// ---------------------------------------------------------------------------------------------

#[test]
fn lbfgs_quadratic_exact_minimum_in_about_n_iterations() {
    // With a near-exact line search (c₂ = 0.01; the cubic interpolation is exact on a quadratic)
    // and m ≥ n, L-BFGS is conjugate gradients: n iterations. With the defaults (α = 1 accepted
    // when Wolfe holds, m = 10 < n) it takes more, but not many more.
    for (n, cond) in [(10, 10.0), (20, 100.0), (20, 1e4)] {
        let quad = Quadratic::new(n, cond, 0.5);
        let exact = LbfgsParams {
            memory: n,
            c2: 0.01,
            ..lbfgs()
        };
        for (params, max_iterations) in [(exact, n + 2), (lbfgs(), 4 * n)] {
            let mut obj = quad.objective(vec![0.0; n]);
            let r = params.minimize(&mut obj, &StopCriteria::default());
            assert_eq!(r.reason, StopReason::GradientTolerance, "{r:?}");
            assert!(
                r.iterations <= max_iterations,
                "n = {n}, cond = {cond}: {r:?}"
            );
            assert!(max_err(&obj.x, quad.x_star.as_slice()) < 1e-10, "{r:?}");
            assert!((r.value - 0.5).abs() < 1e-14);
            assert_eq!(obj.loose_retracts, 0);
            assert_report_matches_state(&mut obj, &r);
        }
    }
}

#[test]
fn lbfgs_takes_the_objectives_preconditioner_as_initial_inverse_hessian() {
    // κ = 1e6: plain L-BFGS needs many iterations; with M = A (exact) the first preconditioned
    // step is Newton's and lands on the minimum (the line search accepts α = 1), and with M's
    // eigenvalues off by up to 30% it still needs only a few
    let n = 30;
    let quad = Quadratic::new(n, 1e6, 0.0);
    let stop = StopCriteria {
        grad_tol: 1e-8,
        ..StopCriteria::default()
    };
    let mut plain = quad.objective(vec![0.0; n]);
    let r_plain = lbfgs().minimize(&mut plain, &stop);
    assert_eq!(r_plain.reason, StopReason::GradientTolerance, "{r_plain:?}");
    // the same eigenvectors, eigenvalues off by up to 30%: M⁻¹A has κ ≤ 1.3/0.7
    let eig = quad.a.clone().symmetric_eigen();
    let scaled = DVector::from_fn(n, |i, _| {
        eig.eigenvalues[i] * (1.0 + 0.3 * ((i * 7) as f64).sin())
    });
    let perturbed =
        &eig.eigenvectors * DMatrix::from_diagonal(&scaled) * eig.eigenvectors.transpose();
    // (CG's bound on κ ≤ 1.86 for the gradient's 1e14-fold reduction: 17 iterations at
    // (√κ − 1)/(√κ + 1) ≈ 0.15 each; a third more for L-BFGS's memory of 10 < n pairs)
    for (approx, max_iterations) in [(quad.a.clone(), 2), (perturbed, 23)] {
        let mut obj = quad.objective(vec![0.0; n]);
        obj.m_inv = Some(approx.try_inverse().unwrap());
        let r = lbfgs().minimize(&mut obj, &stop);
        assert_eq!(r.reason, StopReason::GradientTolerance, "{r:?}");
        assert!(r.iterations <= max_iterations, "{r:?} (plain: {r_plain:?})");
        assert!(
            r.iterations * 4 < r_plain.iterations,
            "{r:?} (plain: {r_plain:?})"
        );
        assert!(obj.preconditioned >= r.iterations);
        assert!(max_err(&obj.x, quad.x_star.as_slice()) < 1e-6, "{r:?}");
        assert_eq!(obj.loose_retracts, 0);
    }
}

#[test]
fn lbfgs_rosenbrock_2d_and_10d() {
    for n in [2, 10] {
        let mut obj = Flat::new(rosenbrock_start(n), rosenbrock);
        let r = lbfgs().minimize(&mut obj, &StopCriteria::default());
        assert_eq!(r.reason, StopReason::GradientTolerance, "n = {n}: {r:?}");
        assert!(
            max_err(&obj.x, &vec![1.0; n]) < 1e-8,
            "n = {n}: {:?}",
            obj.x
        );
        assert!(r.value < 1e-16);
        assert_eq!(obj.loose_retracts, 0);
        assert_report_matches_state(&mut obj, &r);
    }
}

#[test]
fn fire_quadratic_and_rosenbrock() {
    // The quadratic's largest eigenvalue is 100: the default Δt = 0.1 is stable (< 2/√100).
    let n = 20;
    let quad = Quadratic::new(n, 100.0, 0.5);
    let mut obj = quad.objective(vec![0.0; n]);
    let r = fire().minimize(&mut obj, &StopCriteria::default());
    assert_eq!(r.reason, StopReason::GradientTolerance, "{r:?}");
    assert!(max_err(&obj.x, quad.x_star.as_slice()) < 1e-10, "{r:?}");
    assert_report_matches_state(&mut obj, &r);
    // Rosenbrock's Hessian reaches ~2000 along the path: Δt = 0.01.
    for params in [fire(), FireParams::bitzek2006()] {
        for n in [2, 10] {
            let mut obj = Flat::new(rosenbrock_start(n), rosenbrock);
            let r = params
                .with_time_step(0.01)
                .minimize(&mut obj, &StopCriteria::default());
            assert_eq!(r.reason, StopReason::GradientTolerance, "n = {n}: {r:?}");
            assert!(
                max_err(&obj.x, &vec![1.0; n]) < 1e-8,
                "n = {n}: {:?}",
                obj.x
            );
            assert_report_matches_state(&mut obj, &r);
        }
    }
}

#[test]
fn fire_with_an_unstable_time_step_is_not_reported_as_converged() {
    // Δt = 0.1 on Rosenbrock: explicit Euler blows up during the initial delay.
    let mut obj = Flat::new(rosenbrock_start(2), rosenbrock);
    let r = fire().minimize(&mut obj, &StopCriteria::default());
    assert!(!r.converged(), "{r:?}");
    assert_report_matches_state(&mut obj, &r);
}

#[test]
fn rigid_alignment_on_quaternions() {
    let q_true = UnitQuaternion::from_euler_angles(2.0, -0.7, 1.2);
    let t_true = Vector3::new(0.3, -1.0, 2.0);
    for method in [Algorithm::Lbfgs(lbfgs()), Algorithm::Fire(fire())] {
        let mut obj = Alignment::new(q_true, t_true);
        let r = method.minimize(&mut obj, &StopCriteria::default());
        assert_eq!(r.reason, StopReason::GradientTolerance, "{method:?}: {r:?}");
        assert!(
            obj.q.angle_to(&q_true) < 1e-8,
            "{method:?}: {}",
            obj.q.angle_to(&q_true)
        );
        assert!((obj.t - t_true).norm() < 1e-8);
        // The retraction keeps q a unit quaternion.
        assert!((obj.q.quaternion().norm() - 1.0).abs() < 1e-14);
        if let Algorithm::Lbfgs(_) = method {
            assert_eq!(obj.loose_retracts, 0, "every trial starts from set_state");
        }
        assert_report_matches_state(&mut obj, &r);
    }
}

#[test]
fn max_step_caps_every_move() {
    // From x = 100 on f = x²/2 with steps capped at 0.5 (max-abs): at least 200 iterations.
    let cap = 0.5;
    let quad = |x: &[f64], g: &mut [f64]| {
        g[0] = x[0];
        0.5 * x[0] * x[0]
    };
    let mut obj = Flat::new(vec![100.0], quad);
    let p = LbfgsParams {
        max_step: Some(cap),
        first_step: 1e3,
        ..lbfgs()
    };
    let r = p.minimize(&mut obj, &StopCriteria::default());
    assert_eq!(r.reason, StopReason::GradientTolerance, "{r:?}");
    assert!(r.iterations >= 200, "{r:?}");
    let mut obj = Flat::new(vec![100.0], quad);
    let p = FireParams {
        max_step: Some(cap),
        ..fire()
    };
    let r = p.minimize(&mut obj, &StopCriteria::default());
    assert_eq!(r.reason, StopReason::GradientTolerance, "{r:?}");
    assert!(r.iterations >= 200, "{r:?}");
}

// ---------------------------------------------------------------------------------------------
// Each stop criterion
// ---------------------------------------------------------------------------------------------

#[test]
fn value_tolerance() {
    let quad = Quadratic::new(10, 50.0, 0.0);
    for method in [Algorithm::Lbfgs(lbfgs()), Algorithm::Fire(fire())] {
        let mut obj = quad.objective(vec![0.0; 10]);
        let stop = StopCriteria {
            value_tol: Some(1e-6),
            ..StopCriteria::default()
        };
        let r = method.minimize(&mut obj, &stop);
        assert_eq!(r.reason, StopReason::ValueTolerance, "{r:?}");
        assert!(r.value <= 1e-6 && r.converged());
        assert!(r.grad_max_abs > stop.grad_tol);
        assert_report_matches_state(&mut obj, &r);
    }
}

/// The objective's own test is asked at the start point and at every point the run reaches, right
/// after evaluating it; a run it stops is, up to there, the same bits as one it never stops, and
/// ends at the first point where it holds. FIRE with too long a time step for Rosenbrock goes
/// back to its last finite point again and again: it is not asked there.
#[test]
fn objective_test_stops_at_the_first_point_it_holds() {
    let mut unstable = Flat::new(rosenbrock_start(4), rosenbrock);
    let r = fire().minimize(&mut unstable, &StopCriteria::default());
    assert_eq!(r.reason, StopReason::NonFinite, "{r:?}");
    assert!(unstable.asked.len() > 1);
    assert_eq!(unstable.asked_elsewhere, 0);
    // Rosenbrock's Hessian reaches ~2000 along the path: Δt = 0.01 for FIRE
    for method in [
        Algorithm::Lbfgs(lbfgs()),
        Algorithm::Fire(fire().with_time_step(0.01)),
    ] {
        let mut free = Flat::new(rosenbrock_start(4), rosenbrock);
        let r = method.minimize(&mut free, &StopCriteria::default());
        assert!(r.converged(), "{r:?}");
        assert_eq!(free.asked_elsewhere, 0);
        // the paths where "just evaluated" could go wrong were taken: line searches of more
        // than one trial (L-BFGS), uphill restarts (FIRE)
        match method {
            Algorithm::Lbfgs(_) => assert!(r.evaluations > r.iterations + 1, "{r:?}"),
            Algorithm::Fire(_) => assert!(r.restarts > 0, "{r:?}"),
        }
        // a test that holds at the point a third of the way along the run
        let k = free.asked.len() / 3;
        let at = free.asked[k];
        let first = free.asked.iter().position(|&v| v <= at).unwrap();
        assert!(first > 0, "the start point already passes");
        let mut stopped = Flat::new(rosenbrock_start(4), rosenbrock);
        stopped.stop_at = Some(at);
        let r = method.minimize(&mut stopped, &StopCriteria::default());
        assert_eq!(r.reason, StopReason::ObjectiveTest, "{r:?}");
        assert!(!r.converged());
        assert_eq!(stopped.asked_elsewhere, 0);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&stopped.asked), bits(&free.asked[..=first]));
        assert_eq!(r.value.to_bits(), free.asked[first].to_bits());
        assert_report_matches_state(&mut stopped, &r);
        // a test that holds at the start point ends the run there
        let mut at_start = Flat::new(rosenbrock_start(4), rosenbrock);
        at_start.stop_at = Some(free.asked[0]);
        let r = method.minimize(&mut at_start, &StopCriteria::default());
        assert_eq!(r.reason, StopReason::ObjectiveTest, "{r:?}");
        assert_eq!((r.iterations, r.evaluations), (0, 1));
    }
}

#[test]
fn gradient_tolerance_in_rms() {
    let quad = Quadratic::new(10, 50.0, 1.0);
    for method in [Algorithm::Lbfgs(lbfgs()), Algorithm::Fire(fire())] {
        let mut obj = quad.objective(vec![0.0; 10]);
        let stop = StopCriteria {
            grad_tol: 1e-4,
            grad_norm: Norm::Rms,
            ..StopCriteria::default()
        };
        let r = method.minimize(&mut obj, &stop);
        assert_eq!(r.reason, StopReason::GradientTolerance, "{r:?}");
        assert!(r.grad_rms <= 1e-4 && r.grad_max_abs >= r.grad_rms);
        assert_report_matches_state(&mut obj, &r);
    }
}

#[test]
fn stalled_when_the_value_stops_changing() {
    // Value and gradient constant (the gradient says "move", the value never improves): FIRE,
    // which reads only forces, keeps moving; after the stall window it stops as Stalled.
    let stop = StopCriteria {
        stall_window: 7,
        ..StopCriteria::default()
    };
    let lying = |_: &[f64], g: &mut [f64]| {
        g.copy_from_slice(&[1.0, -2.0]);
        1.0
    };
    let mut obj = Flat::new(vec![0.0, 0.0], lying);
    let r = fire().minimize(&mut obj, &stop);
    assert_eq!(r.reason, StopReason::Stalled, "{r:?}");
    assert_eq!(r.iterations, 7);
    assert!(!r.converged());
    // L-BFGS on Rosenbrock with a demanding stall test: each iteration must cut the best value by
    // half; the slow valley stops it, reported as Stalled with the gradient still large.
    let stop = StopCriteria {
        stall_window: 1,
        rel_decrease_tol: Some(0.5),
        ..StopCriteria::default()
    };
    let mut obj = Flat::new(rosenbrock_start(2), rosenbrock);
    let r = lbfgs().minimize(&mut obj, &stop);
    assert_eq!(r.reason, StopReason::Stalled, "{r:?}");
    assert!(r.grad_max_abs > 1e-3);
    assert_report_matches_state(&mut obj, &r);
}

#[test]
fn max_iterations_and_max_evaluations() {
    for method in [Algorithm::Lbfgs(lbfgs()), Algorithm::Fire(fire())] {
        let mut obj = Flat::new(rosenbrock_start(10), rosenbrock);
        let stop = StopCriteria {
            max_iterations: 5,
            ..StopCriteria::default()
        };
        let r = method.minimize(&mut obj, &stop);
        assert_eq!(r.reason, StopReason::MaxIterations, "{r:?}");
        assert_eq!(r.iterations, 5);
        assert_report_matches_state(&mut obj, &r);

        let mut obj = Flat::new(rosenbrock_start(10), rosenbrock);
        let stop = StopCriteria {
            max_evaluations: 7,
            ..StopCriteria::default()
        };
        let r = method.minimize(&mut obj, &stop);
        assert_eq!(r.reason, StopReason::MaxEvaluations, "{r:?}");
        assert!(r.evaluations <= 7);
        assert_report_matches_state(&mut obj, &r);
    }
    // Zero budgets: stop at the start point, which is evaluated once.
    let mut obj = Flat::new(vec![3.0], |x: &[f64], g: &mut [f64]| {
        g[0] = x[0];
        x[0] * x[0]
    });
    let r = lbfgs().minimize(
        &mut obj,
        &StopCriteria {
            max_iterations: 0,
            ..StopCriteria::default()
        },
    );
    assert_eq!(
        (r.reason, r.iterations, r.evaluations),
        (StopReason::MaxIterations, 0, 1)
    );
    assert_eq!(obj.x, vec![3.0]);
}

// ---------------------------------------------------------------------------------------------
// Failures reported, not hidden
// ---------------------------------------------------------------------------------------------

#[test]
fn wrong_sign_gradient_is_a_line_search_failure() {
    let quad = Quadratic::new(5, 10.0, 0.0);
    let x0 = vec![0.0; 5];
    let mut obj = Flat::new(x0.clone(), |x: &[f64], g: &mut [f64]| {
        let f = quad.eval(x, g);
        g.iter_mut().for_each(|gi| *gi = -*gi);
        f
    });
    let f0 = obj.value();
    let r = lbfgs().minimize(&mut obj, &StopCriteria::default());
    assert_eq!(r.reason, StopReason::LineSearchFailed, "{r:?}");
    assert_eq!(r.iterations, 0);
    assert!(!r.converged());
    // Back at the start point, with its value.
    assert_eq!(obj.x, x0);
    assert_eq!(r.value, f0);
    assert_report_matches_state(&mut obj, &r);
}

#[test]
fn a_quasi_newton_failure_restarts_once_from_steepest_descent() {
    // The gradient turns wrong-signed after a few good iterations: the quasi-Newton search fails,
    // the steepest-descent retry fails too, and the run stops with exactly one restart.
    let quad = Quadratic::new(5, 10.0, 0.0);
    let mut calls = 0usize;
    let mut obj = Flat::new(vec![0.0; 5], |x: &[f64], g: &mut [f64]| {
        calls += 1;
        let f = quad.eval(x, g);
        if calls > 4 {
            g.iter_mut().for_each(|gi| *gi = -*gi);
        }
        f
    });
    let r = lbfgs().minimize(&mut obj, &StopCriteria::default());
    assert_eq!(r.reason, StopReason::LineSearchFailed, "{r:?}");
    assert!(r.iterations >= 1);
    assert_eq!(r.restarts, 1, "{r:?}");
}

#[test]
fn non_smooth_objective_is_not_reported_as_converged() {
    // A cone, f = |x − c|, with its gradient (x − c)/|x − c| of unit length everywhere except at
    // the apex: the gradient test can only pass on the apex itself, so the run must end on a
    // failure or a stall, honestly reported, unless it lands exactly there.
    let c = [1.0 / 3.0, -0.5f64.sqrt(), std::f64::consts::FRAC_PI_3];
    let cone = |x: &[f64], g: &mut [f64]| {
        let e: Vec<f64> = x.iter().zip(&c).map(|(a, b)| a - b).collect();
        let r = e.iter().map(|v| v * v).sum::<f64>().sqrt();
        g.iter_mut()
            .zip(&e)
            .for_each(|(gi, ei)| *gi = if r == 0.0 { 0.0 } else { ei / r });
        r
    };
    for method in [Algorithm::Lbfgs(lbfgs()), Algorithm::Fire(fire())] {
        let mut obj = Flat::new(vec![0.0; 3], cone);
        let r = method.minimize(&mut obj, &StopCriteria::default());
        assert!(
            matches!(r.reason, StopReason::LineSearchFailed | StopReason::Stalled)
                || (r.converged() && r.value == 0.0),
            "{method:?}: {r:?}"
        );
        // No Wolfe point exists along a line through a kink: L-BFGS fails there, at its start
        // point at worst, never above it.
        assert!(r.value <= obj.value(), "{r:?}");
        assert!(r.value <= cone(&[0.0; 3], &mut [0.0; 3]));
        assert_report_matches_state(&mut obj, &r);
    }
}

#[test]
fn fire_gives_up_after_max_uphill_steps_in_a_row() {
    // f = 50 x²: Δt = 0.5 is far beyond the stability limit 2/√100, and the initial delay keeps
    // FIRE 2.0 from cutting it: every step overshoots, and after 5 uphill steps it stops.
    let stiff = |x: &[f64], g: &mut [f64]| {
        g[0] = 100.0 * x[0];
        50.0 * x[0] * x[0]
    };
    let p = FireParams {
        max_uphill: 5,
        ..fire().with_time_step(0.5)
    };
    let mut obj = Flat::new(vec![1.0], stiff);
    let r = p.minimize(&mut obj, &StopCriteria::default());
    assert_eq!(r.reason, StopReason::Stalled, "{r:?}");
    assert_eq!(r.restarts, 5);
    assert_report_matches_state(&mut obj, &r);
}

#[test]
fn non_finite_start_and_non_finite_trial_points() {
    let nan_start = |_: &[f64], g: &mut [f64]| {
        g[0] = 0.0;
        f64::NAN
    };
    for method in [Algorithm::Lbfgs(lbfgs()), Algorithm::Fire(fire())] {
        let mut obj = Flat::new(vec![1.0], nan_start);
        let r = method.minimize(&mut obj, &StopCriteria::default());
        assert_eq!(r.reason, StopReason::NonFinite, "{r:?}");
        assert_eq!(r.evaluations, 1);
    }
    // A "wall" at x_0 < −0.5 where the objective is NaN, and an overshooting first step: both
    // methods back off and converge.
    let walled = |x: &[f64], g: &mut [f64]| {
        if x[0] < -0.5 {
            g.iter_mut().for_each(|gi| *gi = f64::NAN);
            return f64::NAN;
        }
        g.copy_from_slice(x);
        0.5 * x.iter().map(|v| v * v).sum::<f64>()
    };
    let p = LbfgsParams {
        first_step: 20.0,
        ..lbfgs()
    };
    let p_fire = FireParams {
        dt_start: 2.0,
        ..fire()
    };
    for method in [Algorithm::Lbfgs(p), Algorithm::Fire(p_fire)] {
        let mut obj = Flat::new(vec![3.0, 1.0], walled);
        let r = method.minimize(&mut obj, &StopCriteria::default());
        assert_eq!(r.reason, StopReason::GradientTolerance, "{method:?}: {r:?}");
        assert!(max_err(&obj.x, &[0.0, 0.0]) < 1e-10);
    }
}

// ---------------------------------------------------------------------------------------------
// Flat functions
// ---------------------------------------------------------------------------------------------

#[test]
fn flat_function_stops_where_it_starts() {
    let constant = |_: &[f64], g: &mut [f64]| {
        g.iter_mut().for_each(|gi| *gi = 0.0);
        3.0
    };
    // A plateau: 1 − exp(−|x|²) far from its minimum at 0, gradient ~1e-42.
    let plateau = |x: &[f64], g: &mut [f64]| {
        let r2: f64 = x.iter().map(|v| v * v).sum();
        let e = (-r2).exp();
        g.iter_mut().zip(x).for_each(|(gi, xi)| *gi = 2.0 * xi * e);
        1.0 - e
    };
    for method in [Algorithm::Lbfgs(lbfgs()), Algorithm::Fire(fire())] {
        let mut obj = Flat::new(vec![1.0, 2.0], constant);
        let r = method.minimize(&mut obj, &StopCriteria::default());
        assert_eq!(r.reason, StopReason::GradientTolerance, "{r:?}");
        assert_eq!((r.iterations, r.value), (0, 3.0));
        assert_eq!(obj.x, vec![1.0, 2.0]);

        let mut obj = Flat::new(vec![7.0, 7.0], plateau);
        let r = method.minimize(&mut obj, &StopCriteria::default());
        assert_eq!(r.reason, StopReason::GradientTolerance, "{r:?}");
        assert_eq!(r.iterations, 0);
        assert_eq!(obj.x, vec![7.0, 7.0], "did not wander off");
    }
}

#[test]
fn noisy_plateau_value_is_flat_gradient_is_not() {
    // f = 1e8 + 1e-4 x²/2 + a few ulp of deterministic noise, from x = 1e-3: the true change of
    // the value (5e-11) is below one ulp of 1e8 (1.5e-8), while the gradient (1e-7) is far above
    // grad_tol. L-BFGS judges such steps by their slopes (approximate Wolfe) and follows the
    // gradient to the true minimum; the plain strong-Wolfe search may be fooled by the noise and
    // must then say so. FIRE follows the gradient.
    let f = |x: &[f64], g: &mut [f64]| {
        g[0] = 1e-4 * x[0];
        let bits = x[0].to_bits();
        let noise = ((bits ^ (bits >> 29)) % 7) as f64 - 3.0;
        1e8 + 0.5e-4 * x[0] * x[0] + noise * 1.5e-8
    };
    let stop = StopCriteria {
        grad_tol: 1e-12,
        ..StopCriteria::default()
    };
    let mut obj = Flat::new(vec![1e-3], f);
    let r = lbfgs().minimize(&mut obj, &stop);
    assert_eq!(r.reason, StopReason::GradientTolerance, "{r:?}");
    assert!(obj.x[0].abs() <= 1e-8, "{:?}", obj.x);

    let strict = LbfgsParams {
        approx_wolfe_eps: None,
        ..lbfgs()
    };
    let mut obj = Flat::new(vec![1e-3], f);
    let r = strict.minimize(&mut obj, &stop);
    assert!(
        matches!(r.reason, StopReason::LineSearchFailed | StopReason::Stalled)
            || (r.reason == StopReason::GradientTolerance && obj.x[0].abs() <= 1e-8),
        "{r:?}"
    );

    let mut obj = Flat::new(vec![1e-3], f);
    let r = fire().minimize(&mut obj, &stop);
    assert!(
        r.reason == StopReason::Stalled
            || (r.reason == StopReason::GradientTolerance && obj.x[0].abs() <= 1e-8),
        "{r:?}"
    );
}

// ---------------------------------------------------------------------------------------------
// Determinism
// ---------------------------------------------------------------------------------------------

#[test]
fn reruns_are_bit_identical() {
    let q_true = UnitQuaternion::from_euler_angles(0.4, 1.3, -2.2);
    let t_true = Vector3::new(-0.5, 0.25, 1.0);
    for method in [Algorithm::Lbfgs(lbfgs()), Algorithm::Fire(fire())] {
        let run = || {
            let mut obj = Alignment::new(q_true, t_true);
            let r = method.minimize(&mut obj, &StopCriteria::default());
            let bits: Vec<u64> = obj
                .q
                .coords
                .iter()
                .chain(obj.t.iter())
                .map(|v| v.to_bits())
                .collect();
            (r, bits)
        };
        let (r1, b1) = run();
        let (r2, b2) = run();
        assert_eq!(r1.value.to_bits(), r2.value.to_bits());
        assert_eq!(
            (r1.iterations, r1.evaluations),
            (r2.iterations, r2.evaluations)
        );
        assert_eq!(b1, b2);
    }
}
