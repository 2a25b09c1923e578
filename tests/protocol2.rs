//! Protocol 2 end to end: `superjam mc` and `superjam pack --protocol 2` on the binary (their
//! outputs, records and errors), and the library's Protocol 2 packing at small N.

mod support;
use support::superjam;

use serde_json::Value;
use superjam::geometry::{order::global_order, Shape};
use superjam::io::Cache;
use superjam::pipeline::packing_cache::pack_cached;
use superjam::protocol::mc::McParams;
use superjam::protocol::params::JamParams;
use superjam::protocol::run::PackRequest;
use superjam::protocol::thermal::ThermalParams;

/// `mc --json` prints one object with every documented key; the chain has no overlap; a second
/// call for more sweeps continues from the first call's checkpoint.
#[test]
fn mc_prints_its_keys_and_continues_a_chain() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let cache = cache.to_str().unwrap();
    let run = |sweeps: &str| {
        let (out, stdout, stderr) = superjam(
            &[
                "mc",
                "--p",
                "1.5",
                "--axes",
                "1,1,1",
                "--n",
                "64",
                "--phi",
                "0.5",
                "--sweeps",
                sweeps,
                "--tune-sweeps",
                "100",
                "--json",
                "--cache",
                cache,
            ],
            "",
        );
        assert!(out.status.success(), "{stderr}");
        let v: Value = serde_json::from_str(stdout.trim()).unwrap();
        v
    };
    let v = run("400");
    for key in [
        "acceptance_translation",
        "acceptance_rotation",
        "step_translation",
        "step_rotation",
        "compressibility",
        "compressibility_error",
        "s2",
        "c4",
        "unsettled_pairs",
        "overlaps",
        "sweeps",
        "trial_moves_per_s",
        "wall_s",
    ] {
        assert!(!v[key].is_null(), "{key} missing in {v}");
    }
    assert_eq!(v["overlaps"], 0);
    assert_eq!(v["sweeps"], 400);
    assert!(v["resumed_from_sweeps"].is_null());
    let z = v["compressibility"].as_f64().unwrap();
    assert!(z > 1.0 && z.is_finite(), "{v}");
    let w = run("700");
    assert_eq!(w["resumed_from_sweeps"], 400);
    assert_eq!(w["sweeps"], 700);
}

/// Nonsense gets a clear one-line error and a failure status.
#[test]
fn mc_and_protocol2_refuse_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().to_str().unwrap();
    let sphere = ["--p", "1", "--axes", "1,1,1"];
    let cases: &[(&[&str], &str)] = &[
        (&["mc", "--phi", "1.2", "--sweeps", "10"], "--phi"),
        (&["mc", "--phi", "0.4", "--sweeps", "0"], "--sweeps"),
        (
            &[
                "mc",
                "--phi",
                "0.4",
                "--sweeps",
                "10",
                "--rotation-fraction",
                "2",
            ],
            "--rotation-fraction",
        ),
        (
            &["mc", "--phi", "0.5", "--sweeps", "10", "--n", "4"],
            "box side",
        ),
        (
            &["mc", "--phi", "0.8", "--sweeps", "10", "--n", "64"],
            "jamming onset",
        ),
        (
            &["pack", "--phi-i", "0.5", "--json", "--n", "16"],
            "--protocol 2",
        ),
        (
            &[
                "pack",
                "--protocol",
                "2",
                "--phi-i",
                "0",
                "--json",
                "--n",
                "16",
            ],
            "--phi-i",
        ),
        (
            &[
                "pack",
                "--protocol",
                "2",
                "--mc-sweeps",
                "0",
                "--json",
                "--n",
                "16",
            ],
            "--mc-sweeps",
        ),
        (&["pack", "--protocol", "3", "--json"], "--protocol"),
    ];
    for (args, needle) in cases {
        let mut all: Vec<&str> = args.to_vec();
        all.extend_from_slice(&sphere);
        all.extend_from_slice(&["--cache", cache]);
        let (out, stdout, stderr) = superjam(&all, "");
        assert!(!out.status.success(), "{all:?} succeeded");
        assert!(
            stderr.contains(needle),
            "{all:?}: {needle:?} not in {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{all:?}: {stderr}");
        assert!(stdout.is_empty(), "{all:?}: {stdout}");
    }
}

/// A Protocol 2 packing of superballs at N = 32: jammed and confirmed, recorded as protocol2
/// with φ_i, N_s and the order before and after compression; the packing file's orientations
/// give the recorded S2 and C4; the request is cached under its own key.
#[test]
fn protocol2_packing_records_its_thermal_start() {
    let shape = Shape::new(1.5, [1.0, 1.0, 1.0]).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let cache = Cache::new(dir.path());
    let req = PackRequest {
        shape: shape.spec(),
        n: 32,
        seed: 3,
        params: JamParams::for_shape(&shape),
        thermal: Some(ThermalParams {
            phi_i: 0.5,
            sweeps: 300,
            mc: McParams {
                tune_sweeps: 100,
                ..McParams::for_shape(&shape)
            },
        }),
    };
    let (p, cached) = pack_cached(&cache, &req, |_| {}).unwrap();
    assert!(!cached);
    assert_eq!(p.protocol.name, "protocol2");
    assert_eq!(p.protocol.params["phi_i"], 0.5);
    assert_eq!(p.protocol.params["mc_sweeps"], 300);
    let s = p.summary.as_ref().unwrap();
    assert!(s.confirmed, "{s:?}");
    assert!(s.phi > 0.6 && s.phi < 0.8, "φ_J = {}", s.phi);
    for key in [
        "s2_thermal",
        "c4_thermal",
        "s2",
        "c4",
        "mc_acceptance_translation",
    ] {
        assert!(s.extra[key].is_f64(), "{key}: {:?}", s.extra);
    }
    let orient: Vec<_> = p.poses().iter().map(|q| q.orientation).collect();
    let (s2, c4) = global_order(&shape, &orient);
    assert!((s.extra["s2"].as_f64().unwrap() - s2).abs() < 1e-12);
    assert!((s.extra["c4"].as_f64().unwrap() - c4).abs() < 1e-12);
    let (q, cached) = pack_cached(&cache, &req, |_| {}).unwrap();
    assert!(cached);
    assert_eq!(q.particles, p.particles);
}

/// A φ_i above jamming is a deterministic failure of the request: reported, and recorded in
/// the cache like a packing, so the next run does not recompute it.
#[test]
fn protocol2_above_jamming_is_a_recorded_failure() {
    let shape = Shape::sphere(1.0).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let cache = Cache::new(dir.path());
    let req = PackRequest {
        shape: shape.spec(),
        n: 32,
        seed: 1,
        params: JamParams::for_shape(&shape),
        thermal: Some(ThermalParams {
            phi_i: 0.8,
            sweeps: 10,
            mc: McParams::for_shape(&shape),
        }),
    };
    let first = pack_cached(&cache, &req, |_| {}).unwrap_err().to_string();
    assert!(first.contains("jamming onset"), "{first}");
    let again = pack_cached(&cache, &req, |_| {}).unwrap_err().to_string();
    assert!(again.contains("recorded in the cache"), "{again}");
}
