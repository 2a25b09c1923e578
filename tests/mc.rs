//! Hard-particle Monte Carlo (Protocol 2's thermalisation): the hard-sphere equation of state
//! against Carnahan–Starling, exact two-particle statistics, detailed balance, no overlap ever,
//! and chains that resume bit for bit.

use nalgebra::{UnitQuaternion, Vector3};
use superjam::geometry::Shape;
use superjam::io::Cache;
use superjam::protocol::mc::{carnahan_starling, HardMc, McError, McParams};
use superjam::protocol::params::JamParams;
use superjam::protocol::thermal::{start_at, thermalise, ThermalError, ThermalParams};

fn chain(shape: &Shape, n: usize, phi: f64, seed: u64, params: McParams) -> HardMc {
    let p1 = JamParams::for_shape(shape);
    start_at(shape, n, phi, seed, &p1, params).unwrap()
}

/// Hard spheres, N = 256, across the fluid: βP/ρ by virtual compression against
/// Carnahan–Starling. The bound is 4 standard errors of the run's own block estimate, plus
/// 0.5% of Z for what the comparison itself carries: Carnahan–Starling's deviation from the
/// accurate hard-sphere equation of state (below 0.1% for φ ≤ 0.45) and the O(1/N) finite-size
/// shift of an NVT pressure at N = 256 (a few tenths of a percent at these densities).
#[test]
fn hard_spheres_follow_carnahan_starling() {
    let shape = Shape::sphere(1.0).unwrap();
    for (k, phi) in [0.2, 0.3, 0.4, 0.45].into_iter().enumerate() {
        let mut mc = chain(&shape, 256, phi, 10 + k as u64, McParams::for_shape(&shape));
        mc.run_to(6000, |_| {});
        let (z, err) = mc.compressibility().unwrap();
        let cs = carnahan_starling(phi);
        let bound = 4.0 * err + 0.005 * cs;
        assert!(
            (z - cs).abs() < bound,
            "φ = {phi}: Z = {z} ± {err}, Carnahan–Starling {cs}"
        );
        // the estimate is informative: its error is a few percent at most
        assert!(err < 0.03 * cs, "φ = {phi}: error {err}");
        assert_eq!(mc.overlaps_from_scratch(), (0, 0));
        assert_eq!(mc.stats().unsettled_pairs, 0);
    }
}

/// Rotation moves leave hard spheres' statistics unchanged: with half the moves rotations the
/// chain is the same fluid (same equation of state within the bound above), and every
/// rotation is accepted (it moves no surface).
#[test]
fn rotations_leave_hard_spheres_unchanged() {
    let shape = Shape::sphere(1.0).unwrap();
    let params = McParams {
        rotation_fraction: 0.5,
        ..McParams::for_shape(&shape)
    };
    let mut mc = chain(&shape, 256, 0.4, 3, params);
    mc.run_to(8000, |_| {});
    let st = mc.stats();
    assert!(st.rotation_trials > 0);
    assert_eq!(st.rotation_accepted, st.rotation_trials);
    let (z, err) = mc.compressibility().unwrap();
    let cs = carnahan_starling(0.4);
    assert!((z - cs).abs() < 4.0 * err + 0.005 * cs, "Z = {z} ± {err}");
}

/// Two hard spheres of radius 1 in a box of side L sample the uniform distribution on the
/// allowed region: P(r < r0) = (r0³ − 8)/(3L³/4π − 8) for 2 < r0 < L/2 (the excluded sphere
/// has radius 2). Checked at three r0 against binomial errors of the correlated chain (sampled
/// every 10 sweeps).
#[test]
fn two_hard_spheres_are_uniform_outside_contact() {
    let shape = Shape::sphere(1.0).unwrap();
    let l = 8.0;
    let centers = [Vector3::new(1.0, 1.0, 1.0), Vector3::new(5.0, 5.0, 5.0)];
    let orient = [UnitQuaternion::identity(); 2];
    let params = McParams {
        tune_sweeps: 200,
        pressure_every: 0,
        ..McParams::for_shape(&shape)
    };
    let mut mc = HardMc::new(shape, l, &centers, &orient, 5, params).unwrap();
    let r0s = [2.5, 3.0, 3.5];
    let mut hits = [0usize; 3];
    let mut samples = 0;
    mc.run_to(200, |_| {});
    mc.run_to(400_200, |m| {
        if m.sweeps() % 10 == 0 {
            let d = m.poses()[0].center - m.poses()[1].center;
            let d = d.map(|x| x - l * (x / l).round());
            let r = d.norm();
            samples += 1;
            for (h, r0) in hits.iter_mut().zip(r0s) {
                *h += (r < r0) as usize;
            }
        }
    });
    let free = 3.0 * l.powi(3) / (4.0 * std::f64::consts::PI) - 8.0;
    for (h, r0) in hits.iter().zip(r0s) {
        let p = (r0.powi(3) - 8.0) / free;
        let got = *h as f64 / samples as f64;
        let sd = (p * (1.0 - p) / samples as f64).sqrt();
        assert!(
            (got - p).abs() < 5.0 * sd,
            "r0 = {r0}: {got} against {p} ± {sd}"
        );
    }
}

/// Detailed balance on a two-particle system of superballs (p = 1.5, a box of side 5): the
/// centre distance is cut into three regions, and the chain's transitions between them are
/// counted. A reversible chain has as many a → b as b → a transitions for every pair of
/// regions (a chain that only preserves the distribution may circulate a → b → c → a); the
/// counts must agree within 5 of their Poisson standard deviations. Orientations stay uniform
/// on SO(3): the body z axis has ⟨z_z²⟩ = 1/3.
#[test]
fn moves_obey_detailed_balance() {
    let shape = Shape::new(1.5, [1.0, 1.0, 1.0]).unwrap();
    let l = 5.0;
    let centers = [Vector3::new(0.5, 0.5, 0.5), Vector3::new(3.0, 3.0, 3.0)];
    let orient = [UnitQuaternion::identity(); 2];
    let params = McParams {
        tune_sweeps: 200,
        pressure_every: 0,
        ..McParams::for_shape(&shape)
    };
    let mut mc = HardMc::new(shape, l, &centers, &orient, 8, params).unwrap();
    mc.run_to(200, |_| {});
    let region = |m: &HardMc| {
        let d = m.poses()[0].center - m.poses()[1].center;
        let r = d.map(|x| x - l * (x / l).round()).norm();
        if r < 2.3 {
            0
        } else if r < 2.6 {
            1
        } else {
            2
        }
    };
    let mut counts = [[0u64; 3]; 3];
    let mut zz2 = 0.0;
    let mut samples = 0.0;
    let mut prev = region(&mc);
    mc.run_to(1_000_200, |m| {
        let r = region(m);
        counts[prev][r] += 1;
        prev = r;
        let z = m.poses()[0].orientation * Vector3::z();
        zz2 += z.z * z.z;
        samples += 1.0;
    });
    for a in 0..3 {
        for b in a + 1..3 {
            let (f, g) = (counts[a][b] as f64, counts[b][a] as f64);
            assert!(f > 100.0, "too few transitions {a} → {b}: {counts:?}");
            assert!((f - g).abs() < 5.0 * (f + g).sqrt(), "{counts:?}");
        }
    }
    let m2 = zz2 / samples;
    assert!((m2 - 1.0 / 3.0).abs() < 0.02, "⟨z_z²⟩ = {m2}");
}

/// Dense chains of three shapes (the ellipsoid, p > 1 and p < 1 families) never hold an
/// overlap: every 50 sweeps the state is re-checked pair by pair from scratch, certified.
#[test]
fn chains_never_overlap() {
    for (p, axes, phi) in [
        (1.0, [1.0, 1.0, 2.5], 0.5),
        (1.5, [1.0, 1.0, 1.0], 0.55),
        (0.85, [0.7, 1.0, 2.0], 0.55),
    ] {
        let shape = Shape::new(p, axes).unwrap();
        let params = McParams {
            tune_sweeps: 100,
            ..McParams::for_shape(&shape)
        };
        let mut mc = chain(&shape, 64, phi, 2, params);
        let mut checked = 0;
        mc.run_to(400, |m| {
            if m.sweeps() % 50 == 0 {
                assert_eq!(
                    m.overlaps_from_scratch(),
                    (0, 0),
                    "p = {p} at {}",
                    m.sweeps()
                );
                checked += 1;
            }
        });
        assert_eq!(checked, 8);
        let st = mc.stats();
        let acc = st.translation_accepted as f64 / st.translation_trials as f64;
        assert!((0.1..0.7).contains(&acc), "p = {p}: acceptance {acc}");
        assert!(st.rotation_trials > 0 && st.rotation_accepted > 0);
    }
}

/// A chain interrupted and resumed from its checkpoint (through JSON, as the cache stores it)
/// ends in the same state, bit for bit, as the chain run straight, tuning and pressure samples
/// included.
#[test]
fn a_resumed_chain_is_the_same_chain() {
    let shape = Shape::new(1.5, [0.8, 1.0, 1.25]).unwrap();
    let params = McParams {
        tune_sweeps: 60,
        pressure_every: 5,
        ..McParams::for_shape(&shape)
    };
    let mut straight = chain(&shape, 48, 0.5, 4, params);
    let mut first = straight.clone();
    straight.run_to(150, |_| {});
    first.run_to(37, |_| {});
    let text = serde_json::to_string(&first.state()).unwrap();
    let mut resumed = HardMc::resume(&serde_json::from_str(&text).unwrap(), params).unwrap();
    resumed.run_to(150, |_| {});
    assert_eq!(resumed.state(), straight.state());
    assert!(!straight.stats().pressure_samples.is_empty());
}

/// Through the cache: a longer chain continues from the shorter one's checkpoint and equals the
/// chain computed without a cache.
#[test]
fn a_longer_chain_continues_from_the_cache() {
    let shape = Shape::new(1.0, [1.0, 1.0, 2.0]).unwrap();
    let p1 = JamParams::for_shape(&shape);
    let dir = tempfile::tempdir().unwrap();
    let cache = Cache::new(dir.path());
    let thermal = |sweeps| ThermalParams {
        phi_i: 0.45,
        sweeps,
        mc: McParams {
            tune_sweeps: 100,
            ..McParams::for_shape(&shape)
        },
    };
    let short = thermalise(&shape, 40, 3, &p1, &thermal(1200), Some(&cache), |_| {}).unwrap();
    assert_eq!(short.resumed_from, None);
    let long = thermalise(&shape, 40, 3, &p1, &thermal(2500), Some(&cache), |_| {}).unwrap();
    assert_eq!(long.resumed_from, Some(1200));
    let again = thermalise(&shape, 40, 3, &p1, &thermal(2500), Some(&cache), |_| {}).unwrap();
    assert_eq!(again.resumed_from, Some(2500));
    let fresh = thermalise(&shape, 40, 3, &p1, &thermal(2500), None, |_| {}).unwrap();
    assert_eq!(long.mc.state(), fresh.mc.state());
    assert_eq!(again.mc.state(), fresh.mc.state());
}

/// Bad starts get clear errors: a box too small for the minimum-image test, an overlapping
/// start, φ_i above jamming onset (the soft compression jams; the Monte Carlo compression
/// stalls), φ_i outside (0, 1).
#[test]
fn bad_starts_are_refused() {
    let shape = Shape::sphere(1.0).unwrap();
    let q = [UnitQuaternion::identity(); 2];
    let params = McParams::for_shape(&shape);
    let small = HardMc::new(
        shape,
        3.0,
        &[Vector3::zeros(), Vector3::new(1.5, 1.5, 1.5)],
        &q,
        1,
        params,
    );
    assert!(
        matches!(small, Err(McError::BoxTooSmall { .. })),
        "{small:?}"
    );
    let overlapping = HardMc::new(
        shape,
        10.0,
        &[Vector3::zeros(), Vector3::new(1.0, 0.0, 0.0)],
        &q,
        1,
        params,
    );
    assert!(matches!(
        overlapping,
        Err(McError::Overlapping { overlaps: 1, .. })
    ));
    let p1 = JamParams::for_shape(&shape);
    let jammed = start_at(&shape, 64, 0.8, 1, &p1, params);
    assert!(
        matches!(jammed, Err(ThermalError::Jammed { .. })),
        "{jammed:?}"
    );
    assert!(matches!(
        start_at(&shape, 64, 1.2, 1, &p1, params),
        Err(ThermalError::BadPhi(_))
    ));
    // the Monte Carlo compression cannot pass the densest packing of spheres (0.7405)
    let mut dilute = start_at(&shape, 64, 0.3, 1, &p1, params).unwrap();
    let length = (64.0 * shape.volume() / 0.76f64).cbrt();
    let stalled = dilute.compress_to(length, 3000);
    assert!(
        matches!(stalled, Err(McError::Stalled { phi, .. }) if phi < 0.7405),
        "{stalled:?}"
    );
}
