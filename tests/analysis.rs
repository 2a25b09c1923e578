//! The analysis of packings (issue 4): the dynamical matrix against its definition and closed
//! forms, the contact Jacobian against finite differences, both quartic-mode counts on small
//! packings (fixtures made by `superjam pack`, N = 32), the onset flag and the memory guard.

mod support;
use support::analysis_fixture;

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use superjam::analysis::dynamical::{
    contact_jacobian, contact_jacobian_fd, dynamical_matrix, dynamical_matrix_global, pair_block,
    tight_settings,
};
use superjam::analysis::modes::spectrum;
use superjam::analysis::{analyze, AnalysisError, AnalyzeOptions, State, TangentBasis};
use superjam::energy::System;
use superjam::geometry::{PeriodicBox, Shape};

fn modes() -> AnalyzeOptions {
    AnalyzeOptions {
        modes: true,
        ..AnalyzeOptions::default()
    }
}

fn frob(m: &faer::Mat<f64>) -> f64 {
    let mut s = 0.0;
    for c in 0..m.ncols() {
        for r in 0..m.nrows() {
            s += m[(r, c)] * m[(r, c)];
        }
    }
    s.sqrt()
}

fn diff_frob(a: &faer::Mat<f64>, b: &faer::Mat<f64>) -> f64 {
    let mut s = 0.0;
    for c in 0..a.ncols() {
        for r in 0..a.nrows() {
            s += (a[(r, c)] - b[(r, c)]).powi(2);
        }
    }
    s.sqrt()
}

/// Spheres at onset: N_c = 3N′ − 2, no quartic mode by either count, the relation holds; every
/// mode is translational (T_i = 1), the three global translations are found with λ ≈ 0, and
/// the eigenpairs rebuild M (residual ≤ 100 ε n ‖M‖).
#[test]
fn sphere_packing_is_isostatic_without_quartic_modes() {
    let p = analysis_fixture("sph_n32_s1");
    let a = analyze(&p, &modes()).unwrap();
    let r = &a.report;
    assert_eq!(r.n_contacts, 3 * r.n_prime - 2);
    assert_eq!(r.n_quartic_perturbation, Some(0));
    assert_eq!(r.n_quartic_rank, Some(0));
    assert_eq!(r.relation_holds, Some(true));
    assert!(r.at_onset, "{:?}", r.notes);
    let m = r.modes.as_ref().unwrap();
    assert_eq!(m.n_self_stress, 1);
    assert_eq!(m.n_negative, 0);
    for (_, lambda, overlap) in &m.trivial {
        assert!(lambda.abs() < 1e-10 * m.lambda_max, "{lambda}");
        assert!(*overlap > 0.999);
    }
    assert!(a
        .eigen
        .iter()
        .all(|e| (e.translational - 1.0).abs() < 1e-12));
    // eigenpairs
    let state = State::new(&p).unwrap();
    let dm = dynamical_matrix(&state, 1e-9).unwrap();
    let spec = spectrum(&dm.m, 3).unwrap();
    let n = dm.m.nrows();
    let norm = frob(&dm.m);
    let np = n / 3;
    let m_t = (0..3)
        .map(|a| {
            (0..n)
                .map(|r| {
                    let row: f64 = (0..np).map(|p| dm.m[(r, p * 3 + a)]).sum();
                    (row / (np as f64).sqrt()).powi(2)
                })
                .sum::<f64>()
        })
        .sum::<f64>()
        .sqrt();
    assert!(m_t < 1e-7 * norm, "translational residual {m_t}");
    for i in 0..n {
        let v = spec.vectors.col(i);
        let mv = &dm.m * v;
        let res: f64 = (0..n)
            .map(|k| (mv[k] - spec.values[i] * v[k]).powi(2))
            .sum::<f64>()
            .sqrt();
        // The translations t_a are split off exactly (deflation, M + σ Σ t_a t_aᵀ). The
        // finite-difference matrix is translation invariant only to ‖M T‖ (gradient rounding
        // over the step: ~1e-8 relative), and that residual is what separating the translations
        // exactly costs each eigenpair of M; on top comes the solver's backward error relative
        // to ‖M‖ + |σ|.
        let tol = 100.0 * f64::EPSILON * n as f64 * (norm + spec.deflation_shift.abs()) + m_t;
        assert!(res <= tol, "mode {i}: {res} (‖M‖ = {norm})");
    }
}

/// Spheroid (d_f = 5, spin projected out), self-dual ellipsoid and superball p = 1.5: the two
/// counts agree with each other and with N_c^iso − N_c.
#[test]
fn quartic_counts_agree_on_nonspherical_packings() {
    for name in ["pro_n32_s2", "sd_n32_s2", "sb15_n32_s1"] {
        let a = analyze(&analysis_fixture(name), &modes()).unwrap();
        let r = &a.report;
        let expected = r.n_contacts_iso as i64 - r.n_contacts as i64;
        assert!(expected > 0, "{name}: hypostatic fixture expected");
        assert_eq!(r.n_quartic_rank, Some(expected), "{name}");
        assert_eq!(
            r.n_quartic_perturbation.map(|x| x as i64),
            Some(expected),
            "{name}"
        );
        assert_eq!(r.relation_holds, Some(true), "{name}");
        let m = r.modes.as_ref().unwrap();
        assert!(m.perturbation_complete, "{name}");
        assert_eq!(m.dim, r.dof * r.n_prime, "{name}");
        // a clean cut: the smallest counted singular value is far above the threshold
        assert!(
            m.sigma_above.unwrap() > 100.0 * m.rank_threshold,
            "{name}: {m:?}"
        );
        // quartic modes are the lowest
        let quartic: Vec<usize> = a
            .eigen
            .iter()
            .filter(|e| e.quartic == Some(true))
            .map(|e| e.index)
            .collect();
        assert_eq!(
            quartic,
            (3..3 + expected as usize).collect::<Vec<_>>(),
            "{name}"
        );
    }
}

/// Per-contact central differences give the same matrix as differencing the whole system's
/// gradient one coordinate at a time (the definition), for a spheroid (projected basis) and a
/// superball.
#[test]
fn pair_assembled_matrix_equals_whole_system_differences() {
    for name in ["pro_n32_s2", "sb15_n32_s1"] {
        let state = State::new(&analysis_fixture(name)).unwrap();
        let a = dynamical_matrix(&state, 1e-9).unwrap();
        let b = dynamical_matrix_global(&state, 1e-9).unwrap();
        let rel = diff_frob(&a.m, &b.m) / frob(&a.m);
        // both are central differences at step 1e-9 of gradients known to ~1e-16 relative
        assert!(rel < 1e-6, "{name}: relative difference {rel}");
        assert!(a.asymmetry < 1e-6, "{name}: asymmetry {}", a.asymmetry);
    }
}

/// The analytic contact Jacobian ∂η/∂ξ matches central differences of η.
#[test]
fn jacobian_matches_finite_differences() {
    for name in ["pro_n32_s2", "sd_n32_s2", "sb15_n32_s1"] {
        let state = State::new(&analysis_fixture(name)).unwrap();
        let j = contact_jacobian(&state);
        let f = contact_jacobian_fd(&state, 1e-6).unwrap();
        let rel = diff_frob(&j, &f) / frob(&j);
        assert!(rel < 1e-7, "{name}: relative difference {rel}");
    }
}

/// Near onset M is its stiffness part Jᵀ U″ J plus a stress term of the order of the overlaps:
/// the analytic J and the finite-difference M agree to that order.
#[test]
fn hessian_is_stiffness_plus_small_stress_term() {
    let state = State::new(&analysis_fixture("sd_n32_s2")).unwrap();
    let m = dynamical_matrix(&state, 1e-9).unwrap().m;
    let j = contact_jacobian(&state);
    let mut ju = j.clone();
    for (r, c) in state.sub_contacts.iter().enumerate() {
        let upp = 6.0 * c.eta * c.eta - 2.0; // U″(η) of U = (1 − η²)²/2
        for col in 0..ju.ncols() {
            ju[(r, col)] *= upp;
        }
    }
    let k = j.transpose() * &ju;
    let rel = diff_frob(&m, &k) / frob(&m);
    let max_overlap = state
        .sub_contacts
        .iter()
        .map(|c| 1.0 - c.eta)
        .fold(0.0, f64::max);
    assert!(rel < 10.0 * max_overlap, "{rel} vs overlap {max_overlap}");
    assert!(rel > 0.0);
}

/// Two overlapping spheres: the pair block is the closed form K = U_dd r̂r̂ᵀ + (U_d/d)(I − r̂r̂ᵀ)
/// in [[K, −K], [−K, K]], with U(d) = (1 − d²/4R²)²/2.
#[test]
fn sphere_pair_block_matches_closed_form() {
    let radius = 1.2;
    let shape = Shape::sphere(radius).unwrap();
    let r = Vector3::new(1.3, -1.1, 1.05);
    let mut sys = System::new(
        shape,
        PeriodicBox::new(50.0).unwrap(),
        vec![
            Vector3::new(10.0, 10.0, 10.0) + r,
            Vector3::new(10.0, 10.0, 10.0),
        ],
        vec![UnitQuaternion::identity(); 2],
    );
    let contacts = sys.contacts().unwrap();
    assert_eq!(contacts.len(), 1);
    let basis = TangentBasis::new(&shape, &sys.orientations);
    let b = pair_block(&sys, &basis, &contacts[0], 1e-7, &tight_settings()).unwrap();
    let d = r.norm();
    let eta = d / (2.0 * radius);
    let ud = -2.0 * eta * (1.0 - eta * eta) / (2.0 * radius);
    let udd = (6.0 * eta * eta - 2.0) / (4.0 * radius * radius);
    let rh = r / d;
    let k = rh * rh.transpose() * udd + (Matrix3::identity() - rh * rh.transpose()) * (ud / d);
    for (bi, si) in [(0, 1.0), (3, -1.0)] {
        for (bj, sj) in [(0, 1.0), (3, -1.0)] {
            for a in 0..3 {
                for c in 0..3 {
                    let want = si * sj * k[(a, c)];
                    let got = b[(bi + a, bj + c)];
                    assert!((got - want).abs() < 1e-7, "({a},{c}): {got} vs {want}");
                }
            }
        }
    }
}

/// Eigenvalues do not depend on the finite-difference step over 1e-8 … 1e-10.
#[test]
fn eigenvalues_do_not_depend_on_the_step() {
    let p = analysis_fixture("sb15_n32_s1");
    let opts = AnalyzeOptions {
        step_study: vec![1e-8, 1e-10],
        ..modes()
    };
    let a = analyze(&p, &opts).unwrap();
    let m = a.report.modes.unwrap();
    for row in &m.step_study {
        assert!(
            row.max_abs_diff < 1e-6 * m.lambda_max,
            "step {}: {row:?}",
            row.step
        );
        assert!(row.max_rel_diff_stiff < 1e-5, "step {}: {row:?}", row.step);
    }
}

/// Rotating a spheroid about its symmetry axis changes nothing (the projected-out spin), about
/// a perpendicular axis it does.
#[test]
fn spheroid_spin_changes_no_energy() {
    let p = analysis_fixture("pro_n32_s2");
    let state = State::new(&p).unwrap();
    assert_eq!(state.basis.dof, 5);
    let mut base = state.sub.clone();
    base.settings = tight_settings();
    let u0 = base.energy().unwrap();
    let rotated = |axis: Vector3<f64>| {
        let mut sys = base.clone();
        let mut d = vec![0.0; 6 * sys.n()];
        for a in 0..3 {
            d[3 + a] = 0.3 * axis[a] * sys.rot_length;
        }
        sys.retract(&d);
        sys.energy().unwrap()
    };
    // semi-axes (1, 1, 1.5): the symmetry axis is body z. U ∝ (1 − η²)² amplifies η's rounding
    // (~1e-16) by 1/(1 − η) ~ 1e5 relative.
    let u_spin = rotated(base.orientations[0] * Vector3::z());
    assert!((u_spin - u0).abs() < 1e-9 * u0, "{u0} → {u_spin}");
    let u_tilt = rotated(base.orientations[0] * Vector3::x());
    assert!((u_tilt - u0).abs() > 1e-3 * u0, "{u0} → {u_tilt}");
}

/// A compressed packing is analysed but flagged as not at onset.
#[test]
fn compressed_packing_is_flagged() {
    let mut p = analysis_fixture("sd_n32_s2");
    let s = 0.995;
    p.box_length *= s;
    for q in &mut p.particles {
        q.center = q.center.map(|x| x * s);
    }
    let a = analyze(&p, &AnalyzeOptions::default()).unwrap();
    assert!(!a.report.at_onset);
    assert!(
        a.report
            .notes
            .iter()
            .any(|n| n.contains("above jamming onset")),
        "{:?}",
        a.report.notes
    );
}

/// The dense matrices are sized before they are allocated: too little memory is an error that
/// names the size, not an out-of-memory kill.
#[test]
fn too_large_for_memory_is_a_clear_error() {
    let opts = AnalyzeOptions {
        memory_limit: Some(1 << 20),
        ..modes()
    };
    match analyze(&analysis_fixture("sph_n32_s1"), &opts) {
        Err(e @ AnalysisError::TooLarge { .. }) => {
            let msg = e.to_string();
            assert!(msg.contains("MiB") && msg.contains("96 × 96"), "{msg}");
        }
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => panic!("expected TooLarge"),
    }
}

/// Order and curvature on a packing: in range, two curvatures per contact, 1 on spheres.
#[test]
fn order_and_curvature_on_packings() {
    let a = analyze(&analysis_fixture("sph_n32_s1"), &AnalyzeOptions::default()).unwrap();
    assert_eq!(a.report.curvature.count, 2 * a.report.n_contacts);
    assert!((a.report.curvature.min - 1.0).abs() < 1e-12);
    assert!((a.report.curvature.max - 1.0).abs() < 1e-12);
    let a = analyze(&analysis_fixture("sb15_n32_s1"), &AnalyzeOptions::default()).unwrap();
    let r = &a.report;
    for v in [
        r.order.s2,
        r.order.c4,
        r.order.c4_literal,
        r.order.s2_local_mean,
        r.order.c4_literal_local_mean,
    ] {
        assert!((-0.5..=1.0).contains(&v), "{v}");
    }
    // superballs are flatter than spheres where they touch (faces): K_G < 1 somewhere
    assert!(r.curvature.min < 1.0 && r.curvature.count == 2 * r.n_contacts);
    assert_eq!(a.local.len(), 32);
}

/// `superjam analyze --modes --json`: one JSON object with the fields, tables beside the
/// packing (here in --out-dir); bad input is an error with exit status 1, not a panic.
#[test]
fn cli_analyze_prints_the_report_and_writes_tables() {
    use std::process::Command;
    let dir = tempfile::tempdir().unwrap();
    let packing = format!(
        "{}/tests/fixtures/analysis/sd_n32_s2.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let out = Command::new(env!("CARGO_BIN_EXE_superjam"))
        .args(["analyze", &packing, "--modes", "--json", "--out-dir"])
        .arg(dir.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "n_contacts",
        "n_rattlers",
        "n_contacts_iso",
        "n_quartic_perturbation",
        "n_quartic_rank",
        "relation_holds",
        "s2",
        "c4",
        "c4_literal",
        "phi",
        "z",
        "at_onset",
        "curvature",
    ] {
        assert!(!v[key].is_null(), "{key} missing in {v}");
    }
    assert_eq!(v["relation_holds"], serde_json::Value::Bool(true));
    for table in ["eigen", "delta_u", "contacts", "local_order", "jacobian_sv"] {
        let path = dir.path().join(format!("sd_n32_s2.{table}.csv"));
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
        assert!(text.lines().count() > 2, "{table}");
    }
    let eigen = std::fs::read_to_string(dir.path().join("sd_n32_s2.eigen.csv")).unwrap();
    assert_eq!(eigen.lines().count(), 1 + 6 * 32);

    // exit 1 for a failure, 2 for a flag's value out of range (a usage error)
    for (args, needle, code) in [
        (
            vec!["analyze", "/nonexistent/packing.json"],
            "cannot read packing file",
            1,
        ),
        (vec!["analyze", &packing, "--step=-1"], "--step", 2),
        (
            vec![
                "analyze",
                &packing,
                "--modes",
                "--memory-limit-gib",
                "0.0001",
            ],
            "MiB",
            1,
        ),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_superjam"))
            .args(&args)
            .arg("--no-tables")
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{args:?}: {stderr}");
        assert!(
            stderr.contains("error:") && stderr.contains(needle),
            "{args:?}: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
}

/// The spectrum has the same bits whatever the size of the rayon pool: faer's decomposition is
/// split a fixed number of ways (`DECOMPOSITION_THREADS`), not by the pool (which moved fig9's λ
/// by 7e-8 relative between one and two threads). A symmetric matrix of fig9's size at N = 128
/// (d_f = 6, 120 non-rattlers), entries from a fixed LCG.
#[test]
fn spectrum_is_deterministic_across_thread_counts() {
    let n = 720;
    let mut state = 12345u64;
    let mut next = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut m = faer::Mat::<f64>::zeros(n, n);
    for c in 0..n {
        for r in 0..=c {
            let x = next();
            m[(r, c)] = x;
            m[(c, r)] = x;
        }
    }
    let run = |t| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .unwrap()
            .install(|| {
                let s = spectrum(&m, 6).unwrap();
                let v: Vec<u64> = (0..n).map(|k| s.vectors[(k, n / 2)].to_bits()).collect();
                (s.values.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), v)
            })
    };
    assert_eq!(run(1), run(2));
}
