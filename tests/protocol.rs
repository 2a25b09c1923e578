//! Protocol 1 at small N (fast): isostatic spheres, determinism across thread counts, the packing
//! file round trip, and the cache (hit, invalidation, corrupt entry, resume).

use superjam::energy::force_balance;
use superjam::geometry::{Shape, ShapeSpec};
use superjam::io::{Cache, Packing};
use superjam::minimize::{Algorithm, FireParams, StopReason};
use superjam::pipeline::packing_cache::{cache_key, pack_cached};
use superjam::protocol::compress::jam;
use superjam::protocol::init::random_dilute;
use superjam::protocol::params::{Criterion, JamParams, Minimisers};
use superjam::protocol::relax::{relax, ProtocolError};
use superjam::protocol::run::{pack, PackRequest};
use superjam::protocol::search::SearchMethod;

fn req(spec: ShapeSpec, n: usize, seed: u64) -> PackRequest {
    PackRequest {
        shape: spec,
        n,
        seed,
        params: JamParams::for_shape(&Shape::try_from(spec).unwrap()),
        thermal: None,
    }
}

fn sphere() -> ShapeSpec {
    Shape::sphere(1.0).unwrap().spec()
}

/// Sphere packings at onset must be exactly isostatic with rattlers removed: N_c = 3N′ − 2. The
/// paper's packing at U_tol = 1e-10 is recorded beside it, a hair above in φ (U ∝ (φ − φ_J)², so
/// Δφ ≲ 1e-4) and never hypostatic.
#[test]
fn sphere_packings_are_isostatic_at_onset() {
    for seed in 1..=3 {
        let p = pack(&req(sphere(), 64, seed), |_| {}).unwrap();
        let s = p.summary.as_ref().unwrap();
        let n_prime = 64 - s.n_rattlers;
        assert_eq!(s.n_contacts, 3 * n_prime - 2, "seed {seed}: {s:?}");
        assert!(s.confirmed, "seed {seed} not confirmed");
        assert_onset_energy(s);
        assert!(s.phi > 0.58 && s.phi < 0.66, "φ_J = {}", s.phi);
        let at = &s.extra["at_u_tol"];
        let u = at["u_per_particle"].as_f64().unwrap();
        assert!(u > 1e-10 && u < 2e-10, "{u}");
        let (nc, iso) = (
            at["n_contacts"].as_u64().unwrap(),
            at["n_contacts_iso"].as_u64().unwrap(),
        );
        assert!(nc >= iso, "hypostatic at U_tol: {nc} < {iso}");
    }
}

/// A sphere onset packing stops at the first certified isostatic state below U_tol (its network
/// is the onset network), so its U/N lies between 0 and the U_tol packing's, and its φ at or
/// below that packing's.
fn assert_onset_energy(s: &superjam::io::packing::Summary) {
    let at = &s.extra["at_u_tol"];
    let (u, u_at) = (s.u_per_particle, at["u_per_particle"].as_f64().unwrap());
    assert!(
        u > 0.0 && u <= u_at,
        "U/N = {u:e} against {u_at:e} at U_tol"
    );
    let phi_at = at["phi"].as_f64().unwrap();
    assert!(
        phi_at >= s.phi && phi_at - s.phi < 1e-4,
        "{phi_at} vs {}",
        s.phi
    );
}

/// Seed 7 at N = 400 meets a stalled hypostatic state on its way to onset (force-balanced with
/// N_c < N_c^iso, forces balanced to ~1e-7 by rounding, no state of self-stress; seeds 17, 14
/// and 24 did before the secant search, the L-BFGS memory of 30 and the spheres' 20 took other
/// paths; of seeds 1–40, 5, 7, 12, 18, 20 and 26 do now): the search must reject it and still
/// end isostatic.
#[test]
fn stalled_hypostatic_sphere_states_are_rejected() {
    let p = pack(&req(sphere(), 400, 7), |_| {}).unwrap();
    let s = p.summary.as_ref().unwrap();
    assert!(
        s.extra["rejected_hypostatic"].as_u64().unwrap() > 0,
        "{s:?}"
    );
    assert_eq!(s.n_contacts, 3 * (400 - s.n_rattlers) - 2, "{s:?}");
    assert!(s.confirmed);
    assert_onset_energy(s);
}

/// The secant search and plain bisection end on packings of the same kind: isostatic sphere
/// packings at onset, φ_J within the seed-to-seed scatter at this N (sd ≈ 0.01 at N = 64), and
/// the secant spends fewer energy evaluations over the seeds (it needs fewer minimisations of
/// jammed states, the expensive ones).
#[test]
fn secant_and_bisection_find_the_same_kind_of_packing() {
    let mut evals = [0usize; 2];
    for seed in 1..=3 {
        let mut phis = vec![];
        for (k, search) in [SearchMethod::Secant, SearchMethod::Bisection]
            .into_iter()
            .enumerate()
        {
            let mut r = req(sphere(), 64, seed);
            r.params.onset.search = search;
            let p = pack(&r, |_| {}).unwrap();
            let s = p.summary.as_ref().unwrap();
            assert_eq!(
                s.n_contacts,
                3 * (64 - s.n_rattlers) - 2,
                "{search:?} seed {seed}"
            );
            assert!(s.confirmed);
            phis.push(s.phi);
            evals[k] += s.energy_evaluations;
        }
        assert!((phis[0] - phis[1]).abs() < 0.01, "seed {seed}: {phis:?}");
    }
    assert!(
        evals[0] < evals[1],
        "secant {} vs bisection {}",
        evals[0],
        evals[1]
    );
}

/// Same packing, bit for bit, with 1 and 2 threads: through `pack`, and through `jam` with the
/// pair loop forced parallel (at this N it would run sequentially on its own).
#[test]
fn packings_are_deterministic_across_thread_counts() {
    let ellipsoid = Shape::new(1.5, [0.8, 1.0, 1.25]).unwrap().spec();
    let in_pool = |t: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .unwrap()
    };
    for r in [req(sphere(), 32, 7), req(ellipsoid, 24, 3)] {
        let run = |t| in_pool(t).install(|| pack(&r, |_| {}).unwrap());
        let (a, b) = (run(1), run(2));
        assert_eq!(a.particles, b.particles);
        assert_eq!(a.box_length.to_bits(), b.box_length.to_bits());
        let forced = |t| {
            in_pool(t).install(|| {
                let shape = Shape::try_from(r.shape).unwrap();
                let mut s =
                    random_dilute(&shape, r.n, r.params.compression.phi_init, r.seed).unwrap();
                s.parallel_min_pairs = Some(0);
                let j = jam(s, &r.params, |_| {}).unwrap();
                (j.phi.to_bits(), j.system.centers, j.system.orientations)
            })
        };
        let (a, b) = (forced(1), forced(2));
        assert_eq!(a, b);
    }
}

/// The fast phase's overshoot test shortens the minimisation of the step that ends the fast
/// phase, whose state the protocol drops (it returns to the last unjammed packing). Where it gives
/// the full minimisation's verdict, as on these two, the packing is the same bits with and
/// without it, for fewer energy evaluations.
#[test]
fn the_overshoot_test_keeps_packings_whose_verdict_it_shares() {
    let superellipsoid = Shape::new(1.5, [0.8, 1.0, 1.25]).unwrap().spec();
    for r in [req(sphere(), 32, 7), req(superellipsoid, 24, 3)] {
        assert!(r.params.compression.overshoot.is_some(), "on by default");
        let mut off = r.clone();
        off.params.compression.overshoot = None;
        let (a, b) = (pack(&r, |_| {}).unwrap(), pack(&off, |_| {}).unwrap());
        assert_eq!(a.particles, b.particles);
        assert_eq!(a.box_length.to_bits(), b.box_length.to_bits());
        let (sa, sb) = (a.summary.as_ref().unwrap(), b.summary.as_ref().unwrap());
        assert_eq!(
            (
                sa.phi.to_bits(),
                sa.z.to_bits(),
                sa.n_contacts,
                sa.n_rattlers
            ),
            (
                sb.phi.to_bits(),
                sb.z.to_bits(),
                sb.n_contacts,
                sb.n_rattlers
            )
        );
        assert_eq!(sa.u_per_particle.to_bits(), sb.u_per_particle.to_bits());
        assert_eq!(sa.confirmed, sb.confirmed);
        for key in [
            "at_u_tol",
            "compression_steps",
            "rejected_hypostatic",
            "branch_restarts",
            "fast_retreats",
        ] {
            assert_eq!(sa.extra.get(key), sb.extra.get(key), "{key}");
        }
        assert!(
            sa.energy_evaluations < sb.energy_evaluations,
            "{} vs {}",
            sa.energy_evaluations,
            sb.energy_evaluations
        );
    }
}

/// With `stop_at_balance` a jammed minimisation ends at the first point after its start that
/// L-BFGS accepts where the paper's criterion holds (U/N > U_tol, force balance < Δ), not at the
/// gradient tolerance that bounds it. It is the same path cut short (the test changes no state),
/// so it ends earlier, balanced to Δ at the state it leaves (recomputed), at an energy no lower
/// than the full run's: L-BFGS's accepted points descend, up to the 1e-12 relative rise that its
/// approximate Wolfe test admits per step (below 1e-9 over the run's ~100 steps). Spheres are not
/// tested this way: their packings are the same bits either way.
#[test]
fn the_balance_stop_ends_jammed_minimisations_at_the_criterion() {
    let shape = Shape::new(1.5, [0.8, 1.0, 1.25]).unwrap();
    let r = req(shape.spec(), 24, 3);
    assert!(r.params.criterion.stop_at_balance, "on by default");
    let s = random_dilute(&shape, r.n, r.params.compression.phi_init, r.seed).unwrap();
    let mut jammed = jam(s, &r.params, |_| {}).unwrap().system;
    // well past onset, from the onset packing rescaled: a long jammed minimisation
    let l = jammed.pbc.length() * (1.0f64 - 0.01).cbrt();
    jammed.rescale_box(l).unwrap();
    let relaxed = |stop_at_balance: bool| {
        let mut s = jammed.clone();
        let criterion = Criterion {
            stop_at_balance,
            ..r.params.criterion
        };
        let out = relax(&mut s, &r.params.minimisers, &criterion, None).unwrap();
        let k = s.coords_per_particle();
        let mut g = vec![0.0; s.n() * k];
        let u = s.energy_grad(&mut g).unwrap();
        (out, u, force_balance(&g, k, s.last_contacts()))
    };
    let ((on, u_on, b_on), (off, u_off, _)) = (relaxed(true), relaxed(false));
    assert!(on.jammed && off.jammed, "{on:?} {off:?}");
    assert_eq!(on.reason, StopReason::ObjectiveTest);
    assert!(!on.overshoot);
    // the re-evaluation solves the contacts again from their last solutions, which moves the
    // forces by ~1e-12 relative and the net forces (~Δ of them) by ~1e-8
    assert!(
        (on.balance - b_on).abs() <= 1e-6 * b_on,
        "{} vs {b_on}",
        on.balance
    );
    let delta = r.params.criterion.force_balance_tol;
    assert!(on.balance < delta && off.balance < delta);
    assert!(on.evaluations < off.evaluations, "{on:?} {off:?}");
    assert!(u_on >= u_off * (1.0 - 1e-9), "{u_on:e} < {u_off:e}");

    let sph = req(sphere(), 32, 7);
    let mut off = sph.clone();
    off.params.criterion.stop_at_balance = false;
    let (a, b) = (pack(&sph, |_| {}).unwrap(), pack(&off, |_| {}).unwrap());
    assert_eq!(a.particles, b.particles);
    assert_eq!(
        a.summary.unwrap().energy_evaluations,
        b.summary.unwrap().energy_evaluations
    );
}

/// A minimisation that resolves nothing is an error that says what ran: a round cut off by its
/// iteration limit goes on with the same minimiser, so with 5 iterations a round, a dense state
/// fails after 8 rounds of the main minimiser alone, whichever it is.
#[test]
fn an_unresolved_minimisation_names_the_minimisers_that_ran() {
    let r = req(sphere(), 64, 3);
    let mut dense = random_dilute(&Shape::sphere(1.0).unwrap(), 64, 0.3, 3).unwrap();
    let l = dense.pbc.length() * (0.3f64 / 0.7).cbrt();
    dense.rescale_box(l).unwrap();
    for (main, second, name) in [
        (
            Algorithm::Fire(FireParams::default()),
            r.params.minimisers.minimizer,
            "FIRE",
        ),
        (
            r.params.minimisers.minimizer,
            r.params.minimisers.confirm,
            "L-BFGS",
        ),
    ] {
        let minimisers = Minimisers {
            minimizer: main,
            confirm: second,
            max_iterations: 5,
            ..r.params.minimisers
        };
        let err = relax(&mut dense.clone(), &minimisers, &r.params.criterion, None).unwrap_err();
        let ProtocolError::Unresolved { reason, tried, .. } = &err else {
            panic!("{err}");
        };
        assert_eq!(*reason, StopReason::MaxIterations);
        assert_eq!(
            tried,
            &format!("8 rounds of {name} alone, at most 5 iterations each")
        );
        assert!(err.to_string().contains(tried.as_str()), "{err}");
    }
}

/// The cusp-limited verdict keeps refusing cube states that are not jammed: an overcompressed
/// p = 4 state whose minimisation is cut off after 5 iterations a round (its energy still
/// falling) stays unresolved, and the same state decompressed to φ = 0.45 relaxes to unjammed.
#[test]
fn the_cusp_limited_verdict_refuses_falling_and_unjammed_cube_states() {
    let shape = Shape::new(4.0, [1.0, 1.0, 1.0]).unwrap();
    let r = req(shape.spec(), 64, 5);
    assert!(r.params.criterion.cusp_limited, "on by default");
    let mut dense = random_dilute(&shape, 64, 0.3, 5).unwrap();
    let l = dense.pbc.length();
    dense.rescale_box(l * (0.3f64 / 0.85).cbrt()).unwrap();
    let minimisers = Minimisers {
        max_iterations: 5,
        ..r.params.minimisers
    };
    let err = relax(&mut dense.clone(), &minimisers, &r.params.criterion, None).unwrap_err();
    assert!(matches!(err, ProtocolError::Unresolved { .. }), "{err}");
    let mut loose = dense.clone();
    loose.rescale_box(l * (0.3f64 / 0.45).cbrt()).unwrap();
    let v = relax(&mut loose, &r.params.minimisers, &r.params.criterion, None).unwrap();
    assert!(!v.jammed && !v.cusp_limited, "{v:?}");
}

/// With `walk_predictor` each Δφ step of the walk to onset starts from the extrapolation of the
/// two packings before it: another path (on some seed of three), still to a confirmed jammed
/// packing in the U_tol window. It is on by default for p < 1 only.
#[test]
fn the_walk_predictor_changes_the_walk_and_is_on_for_p_below_one() {
    for (p, on) in [(1.0, false), (1.5, false), (0.85, true)] {
        let shape = Shape::new(p, [0.8, 1.0, 1.25]).unwrap();
        assert_eq!(
            JamParams::for_shape(&shape).compression.walk_predictor,
            on,
            "p = {p}"
        );
    }
    assert!(
        !JamParams::for_shape(&Shape::sphere(1.0).unwrap())
            .compression
            .walk_predictor
    );
    assert!(!JamParams::default().compression.walk_predictor);
    let shape = Shape::new(0.85, [0.7, 1.0, 2.0]).unwrap();
    let mut changed = 0;
    for seed in 1..=3 {
        let on = req(shape.spec(), 24, seed);
        assert!(on.params.compression.walk_predictor, "on for p < 1");
        let mut off = on.clone();
        off.params.compression.walk_predictor = false;
        let (a, b) = (pack(&on, |_| {}).unwrap(), pack(&off, |_| {}).unwrap());
        for p in [&a, &b] {
            let s = p.summary.as_ref().unwrap();
            assert!(s.confirmed, "seed {seed}: {s:?}");
            assert!(
                s.u_per_particle > 1e-10 && s.u_per_particle < 2e-10,
                "seed {seed}: U/N = {:e}",
                s.u_per_particle
            );
        }
        changed += usize::from(a.particles != b.particles);
    }
    assert!(changed > 0, "the predictor changed no walk");
}

/// Parameters written before the preconditioner, the overshoot test, the stop at the jammed
/// criterion and the walk's predictor existed read as the run they describe: none of them.
#[test]
fn older_protocol_parameters_read_without_the_newer_options() {
    let mut v = serde_json::to_value(JamParams::default()).unwrap();
    let m = v.as_object_mut().unwrap();
    for key in [
        "preconditioner",
        "overshoot",
        "stop_at_balance",
        "walk_predictor",
    ] {
        assert!(m.remove(key).is_some(), "{key}");
    }
    let p: JamParams = serde_json::from_value(v).unwrap();
    assert_eq!(p.minimisers.preconditioner, None);
    assert_eq!(p.compression.overshoot, None);
    assert!(!p.criterion.stop_at_balance);
    assert!(!p.compression.walk_predictor);
    assert_eq!(
        p.compression.delta_phi,
        JamParams::default().compression.delta_phi
    );
}

/// The file round trip is exact, and a truncated file is a clear error.
#[test]
fn packing_file_round_trip_and_truncation() {
    let dir = tempfile::tempdir().unwrap();
    let p = pack(&req(sphere(), 32, 2), |_| {}).unwrap();
    let path = dir.path().join("p.json");
    p.write(&path).unwrap();
    let q = Packing::read(&path).unwrap();
    assert_eq!(p, q);
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, &text[..text.len() / 2]).unwrap();
    let err = Packing::read(&path).unwrap_err().to_string();
    assert!(err.contains("truncated"), "{err}");
}

/// Hits, invalidation by any input, a corrupt entry recomputed, and a batch resumed.
#[test]
fn cache_hits_invalidates_detects_corruption_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let cache = Cache::new(dir.path());
    let r1 = req(sphere(), 32, 1);
    let (p1, cached) = pack_cached(&cache, &r1, |_| {}).unwrap();
    assert!(!cached);
    let (p1b, cached) = pack_cached(&cache, &r1, |_| {}).unwrap();
    assert!(cached);
    assert_eq!(p1, p1b);
    // any input changes the key
    let mut r2 = r1.clone();
    r2.params.criterion.u_tol = 2e-10;
    assert_ne!(cache_key(&r1).unwrap(), cache_key(&r2).unwrap());
    let mut r3 = r1.clone();
    r3.seed = 2;
    assert_ne!(cache_key(&r1).unwrap(), cache_key(&r3).unwrap());
    // a corrupt (truncated) entry is detected and recomputed, not trusted
    let path = cache.path_for(&cache_key(&r1).unwrap());
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() - 40]).unwrap();
    let (p1c, cached) = pack_cached(&cache, &r1, |_| {}).unwrap();
    assert!(!cached, "corrupt entry was trusted");
    assert_eq!(p1.particles, p1c.particles);
    // resume: finished seeds come from the cache, the rest is computed
    let batch: Vec<bool> = (1..=3)
        .map(|s| {
            pack_cached(&cache, &req(sphere(), 32, s), |_| {})
                .unwrap()
                .1
        })
        .collect();
    assert_eq!(batch, vec![true, false, false]);
}

/// The predictor's line through two packings (`System::towards`): t = 0 and t = 1 give the
/// endpoints (centres to rounding of the box-unit round trip, orientations up to sign), t = 0.5
/// the midpoint of the centres and the half rotation, and a box-crossing pair stays on its image.
#[test]
fn towards_interpolates_between_two_packings() {
    use nalgebra::{UnitQuaternion, Vector3};
    use superjam::geometry::random_orientation;
    use superjam::protocol::init::random_dilute;
    let shape = Shape::new(1.5, [0.8, 1.0, 1.25]).unwrap();
    let a = random_dilute(&shape, 16, 0.1, 3).unwrap();
    let mut b = a.clone();
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(5);
    for (c, q) in b.centers.iter_mut().zip(b.orientations.iter_mut()) {
        *c += Vector3::new(0.01, -0.02, 0.03);
        *q = UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.0, 0.2)) * *q;
    }
    b.orientations[0] = random_orientation(&mut rng);
    let l = a.pbc.length();
    let tol = 64.0 * f64::EPSILON * l;
    let at = |t: f64| a.towards(&b, t).unwrap();
    for (k, (s, e)) in [(0.0, &a), (1.0, &b)].into_iter().enumerate() {
        let s = at(s);
        for i in 0..16 {
            assert!(
                (s.centers[i] - e.centers[i]).norm() < tol,
                "end {k}, particle {i}"
            );
            assert!(
                s.orientations[i].angle_to(&e.orientations[i]) < 1e-12,
                "end {k}, particle {i}"
            );
        }
    }
    let m = at(0.5);
    for i in 1..16 {
        let mid = (a.centers[i] + b.centers[i]) * 0.5;
        assert!((m.centers[i] - mid).norm() < tol);
        assert!((m.orientations[i].angle_to(&a.orientations[i]) - 0.1).abs() < 1e-12);
    }
    // a particle that crossed the box between the two keeps a's image
    let mut c = b.clone();
    c.centers[1] += Vector3::new(l, 0.0, 0.0);
    let m = a.towards(&c, 0.5).unwrap();
    assert!((m.centers[1] - (a.centers[1] + b.centers[1]) * 0.5).norm() < tol);
}

/// The paper's force-only balance leaves the torques out: equal to the full balance for
/// spheres (three coordinates a particle), below it for an overlapping superellipsoid state
/// (each particle's net force is part of its generalised force, and the torques are not zero).
#[test]
fn translational_balance_is_the_force_part_of_the_balance() {
    use superjam::energy::translational_balance;
    for (shape, strict) in [
        (Shape::sphere(1.0).unwrap(), false),
        (Shape::new(1.5, [0.8, 1.0, 1.25]).unwrap(), true),
    ] {
        let mut s = random_dilute(&shape, 32, 0.3, 4).unwrap();
        let l = s.pbc.length() * (0.3f64 / 0.7).cbrt();
        s.rescale_box(l).unwrap();
        let k = s.coords_per_particle();
        let mut g = vec![0.0; k * s.n()];
        assert!(
            s.energy_grad(&mut g).unwrap() > 0.0,
            "the test needs overlaps"
        );
        let (full, forces) = (
            force_balance(&g, k, s.last_contacts()),
            translational_balance(&g, k, s.last_contacts()),
        );
        if strict {
            assert!(forces < full && forces > 0.0, "{forces} vs {full}");
        } else {
            assert_eq!(forces, full);
        }
    }
}
