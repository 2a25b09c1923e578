//! The `superjam` binary end to end: argument validation, output formats, exit statuses.

mod support;
use support::superjam;

use serde_json::Value;
use std::f64::consts::PI;
use std::process::Output;

/// `superjam pack` of N = 16 spheres from `seed` with `--json` into `cache`, plus `extra` flags.
fn pack_spheres(cache: &std::path::Path, seed: &str, extra: &[&str]) -> (Output, String, String) {
    let cache = cache.to_str().unwrap();
    let mut args = vec![
        "pack", "--p", "1", "--axes", "1,1,1", "--n", "16", "--seed", seed, "--json", "--cache",
        cache,
    ];
    args.extend_from_slice(extra);
    superjam(&args, "")
}

fn json_lines(stdout: &str) -> Vec<Value> {
    stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect()
}

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"))
}

fn vec3(v: &Value, key: &str) -> [f64; 3] {
    let a = v[key]
        .as_array()
        .unwrap_or_else(|| panic!("{key} missing in {v}"));
    assert_eq!(a.len(), 3);
    [
        a[0].as_f64().unwrap(),
        a[1].as_f64().unwrap(),
        a[2].as_f64().unwrap(),
    ]
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + b.abs())
}

/// One input line for `contact`.
fn pair_line(
    p: f64,
    axes: [f64; 3],
    ci: [f64; 3],
    qi: [f64; 4],
    cj: [f64; 3],
    qj: [f64; 4],
) -> String {
    serde_json::json!({
        "shape": {"p": p, "axes": axes},
        "i": {"center": ci, "quat_wxyz": qi},
        "j": {"center": cj, "quat_wxyz": qj},
    })
    .to_string()
}

const ID: [f64; 4] = [1.0, 0.0, 0.0, 0.0];

#[test]
fn shape_of_a_sphere() {
    let r: f64 = 1.5;
    let (out, stdout, stderr) = superjam(
        &["shape", "--p", "1", "--axes", "1.5,1.5,1.5", "--json"],
        "",
    );
    assert!(out.status.success(), "{stderr}");
    let v: Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(v["p"], 1.0);
    assert_eq!(vec3(&v, "axes"), [r; 3]);
    assert!(close(num(&v, "volume"), 4.0 / 3.0 * PI * r.powi(3), 1e-13));
    assert!(close(num(&v, "surface_area"), 4.0 * PI * r * r, 1e-12));
    assert!(num(&v, "asphericity").abs() < 1e-14);
    assert!(close(num(&v, "beta"), 1.0, 1e-15));
    assert_eq!(v["dof"], 3);
    assert!(close(num(&v, "bounding_radius"), r, 1e-15));
    let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
    for k in [
        "p",
        "axes",
        "volume",
        "surface_area",
        "asphericity",
        "beta",
        "dof",
        "bounding_radius",
    ] {
        assert!(keys.contains(&k), "{k} missing: {keys:?}");
    }

    // the default table shows the same numbers, to 12 significant digits
    let (out, stdout, _) = superjam(&["shape", "--p", "1", "--axes", "1.5,1.5,1.5"], "");
    assert!(out.status.success());
    let volume = format!("{:.10}", 4.0 / 3.0 * PI * r.powi(3));
    assert!(stdout.contains(&volume), "{volume} not in\n{stdout}");
    assert!(
        stdout
            .lines()
            .any(|l| l.starts_with("d_f") && l.contains('3')),
        "{stdout}"
    );
}

/// The paper's (p, w1, w2) form, with the asphericities of two Fig. 2 shapes (physics.md).
#[test]
fn shape_from_paper_parameters() {
    for (p, w1, w2, axes, asph) in [
        ("1", "0.3", "1", [0.3, 1.0, 1.0], 0.238366),
        ("1", "1", "3", [1.0, 1.0, 3.0], 0.153902),
        ("2", "1", "1", [1.0, 1.0, 1.0], 0.044069),
    ] {
        let (out, stdout, stderr) =
            superjam(&["shape", "--p", p, "--w1", w1, "--w2", w2, "--json"], "");
        assert!(out.status.success(), "{stderr}");
        let v: Value = serde_json::from_str(stdout.trim()).unwrap();
        assert_eq!(vec3(&v, "axes"), axes);
        assert!(
            (num(&v, "asphericity") - asph).abs() < 1e-6,
            "({p},{w1},{w2}): {v}"
        );
    }
}

#[test]
fn bad_flags_give_a_clear_error() {
    let cases: &[(&[&str], &str)] = &[
        (&["shape", "--p", "1"], "--axes"),
        (
            &[
                "shape", "--p", "1", "--axes", "1,1,1", "--w1", "0.5", "--w2", "2",
            ],
            "not both",
        ),
        (&["shape", "--p", "1", "--w1", "0.5"], "--w2"),
        (&["shape", "--p", "1", "--axes", "1,1"], "three semi-axes"),
        (
            &["shape", "--p", "0.2", "--axes", "1,1,1"],
            "supported range",
        ),
        (&["shape", "--p", "1", "--axes", "1,-1,1"], "positive"),
        (&["shape", "--p", "1", "--w1", "2", "--w2", "1"], "w1"),
        (&["shape", "--p", "x", "--axes", "1,1,1"], "invalid value"),
        (&["shape", "--axes", "1,1,1"], "--p"),
        (
            &["shape", "--p", "1", "--axes", "1,1,1", "--bogus"],
            "--bogus",
        ),
        (&["contact", "--gap-tol", "0"], "--gap-tol"),
        (&["contact", "--gap-tol", "1.5"], "--gap-tol"),
        (&["contact", "/nonexistent/pairs.jsonl"], "cannot open"),
        (&["no-such-command"], "no-such-command"),
        (&["fig", "99"], "no stage \"99\""),
        (
            &["shape", "--p", "1.5", "--axes", "1e77,1e77,1e77"],
            "supported magnitudes",
        ),
        // counts beyond what the machine can do, and a seed range past u64::MAX
        (
            &["pack", "--p", "1", "--axes", "1,1,1", "--n", "1000000000"],
            "--n must be in 2..=",
        ),
        (
            &[
                "pack",
                "--p",
                "1",
                "--axes",
                "1,1,1",
                "--seeds",
                "1000000000000",
            ],
            "--seeds must be in 1..=",
        ),
        (
            &[
                "pack",
                "--p",
                "1",
                "--axes",
                "1,1,1",
                "--seed",
                "18446744073709551615",
                "--seeds",
                "2",
            ],
            "runs past the largest seed",
        ),
        (
            &[
                "mc",
                "--p",
                "1",
                "--axes",
                "1,1,1",
                "--n",
                "1000000000",
                "--phi",
                "0.3",
                "--sweeps",
                "10",
            ],
            "--n must be in 2..=",
        ),
    ];
    for (args, needle) in cases {
        let (out, stdout, stderr) = superjam(args, "");
        // a file that cannot be opened is a failure (1); everything else here is a usage
        // error (2), found by clap or by the command
        let code = if *needle == "cannot open" { 1 } else { 2 };
        assert_eq!(out.status.code(), Some(code), "{args:?}: {stderr}");
        assert!(stderr.starts_with("error: "), "{args:?}: {stderr}");
        assert!(
            stderr.contains(needle),
            "{args:?}: {needle:?} not in {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert!(stdout.is_empty(), "{args:?}: stdout {stdout}");
    }
    // errors found by superjam (not clap's usage errors) are one line
    let (_, _, stderr) = superjam(&["shape", "--p", "1", "--w1", "0.5"], "");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
}

/// Three lines with a malformed middle one, read from a file: lines 1 and 3 answered, line 2
/// reported by number on stderr and in its place on stdout, exit non-zero.
#[test]
fn contact_reports_a_bad_line_and_answers_the_others() {
    let good1 = pair_line(
        1.5,
        [1.0, 1.0, 2.0],
        [1.9, 0.0, 0.0],
        ID,
        [0.0; 3],
        [1.0, 0.0, 0.3, 0.0],
    );
    let good3 = pair_line(
        0.8,
        [0.6, 1.0, 1.4],
        [0.3, 1.7, 0.2],
        [2.0, 0.0, 0.0, 1.0],
        [0.0; 3],
        ID,
    );
    let input = format!("{good1}\n{{\"shape\": {{\"p\": 1.5, \"axes\": [1, 1]}}\n{good3}\n");
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("cli_three_lines.jsonl");
    std::fs::write(&path, input).unwrap();

    let (out, stdout, stderr) = superjam(&["contact", path.to_str().unwrap()], "");
    assert!(!out.status.success());
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(
        stderr.lines().any(|l| l.starts_with("error: line 2: ")),
        "{stderr}"
    );
    assert!(
        !stderr.contains("line 1:") && !stderr.contains("line 3:"),
        "{stderr}"
    );
    let lines = json_lines(&stdout);
    assert_eq!(lines.len(), 3, "{stdout}");
    assert_eq!(lines[1]["line"], 2);
    assert!(lines[1]["error"].is_string());
    for (k, v) in [(0, &lines[0]), (2, &lines[2])] {
        assert!(v.get("error").is_none(), "line {}: {v}", k + 1);
        for key in [
            "eta",
            "point",
            "normal",
            "energy",
            "force_i",
            "torque_i",
            "force_j",
            "torque_j",
            "iterations",
            "method",
            "gap",
            "fallbacks",
        ] {
            assert!(v.get(key).is_some(), "{key} missing on line {}: {v}", k + 1);
        }
        let n = vec3(v, "normal");
        assert!(close(n.iter().map(|x| x * x).sum::<f64>(), 1.0, 1e-14));
        assert!(num(v, "gap") <= 1e-12);
    }
    assert_eq!(lines[0]["method"], "primal");
    assert_eq!(lines[2]["method"], "support");
}

#[test]
fn contact_reads_stdin_and_skips_blank_lines() {
    let line = pair_line(2.0, [1.0, 1.0, 1.0], [2.5, 0.1, 0.0], ID, [0.0; 3], ID);
    for args in [&["contact"][..], &["contact", "-"][..]] {
        let (out, stdout, stderr) = superjam(args, &format!("\n{line}\n   \n{line}\n"));
        assert!(out.status.success(), "{stderr}");
        assert!(stderr.is_empty(), "{stderr}");
        let lines = json_lines(&stdout);
        assert_eq!(lines.len(), 2);
        // `line` is the physical line number, blank lines included
        assert_eq!(
            (lines[0]["line"].as_u64(), lines[1]["line"].as_u64()),
            (Some(2), Some(4))
        );
        assert_eq!(lines[0]["eta"], lines[1]["eta"]);
        assert!(num(&lines[0], "eta") > 1.0);
        assert_eq!(num(&lines[0], "energy"), 0.0);
    }
}

#[test]
fn unnormalised_quaternion_gives_the_same_answer() {
    let q = [0.9, 0.3, -0.2, 0.25];
    let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    let unit = q.map(|x| x / norm);
    let scaled = q.map(|x| 3.7 * x);
    let qj = [1.0, 0.0, 0.5, 0.0];
    let make = |qi: [f64; 4], qj: [f64; 4]| {
        pair_line(1.5, [0.7, 1.0, 1.6], [1.2, 0.9, 0.4], qi, [0.0; 3], qj)
    };
    let input = format!(
        "{}\n{}\n",
        make(unit, qj.map(|x| x / 1.25f64.sqrt())),
        make(scaled, qj)
    );
    let (out, stdout, stderr) = superjam(&["contact"], &input);
    assert!(out.status.success(), "{stderr}");
    let lines = json_lines(&stdout);
    assert!(close(num(&lines[1], "eta"), num(&lines[0], "eta"), 1e-12));
    assert!(close(
        num(&lines[1], "energy"),
        num(&lines[0], "energy"),
        1e-10
    ));
    for key in [
        "point", "normal", "force_i", "torque_i", "force_j", "torque_j",
    ] {
        let (a, b) = (vec3(&lines[0], key), vec3(&lines[1], key));
        for k in 0..3 {
            assert!(close(b[k], a[k], 1e-9), "{key}: {a:?} vs {b:?}");
        }
    }
}

/// Two spheres of radius R: η = |r|/(2R), n = r/|r|, U = (1 − η²)²/2, F_j = −F_i.
#[test]
fn sphere_pair_eta_is_distance_over_diameter() {
    let r_sphere = 0.7;
    let (ci, cj) = ([0.4, -0.6, 1.1], [0.1, 0.3, 0.5]);
    let d = [ci[0] - cj[0], ci[1] - cj[1], ci[2] - cj[2]];
    let dist = d.iter().map(|x| x * x).sum::<f64>().sqrt();
    let line = pair_line(
        1.0,
        [r_sphere; 3],
        ci,
        [0.2, 0.9, -0.1, 0.3],
        cj,
        [0.5, 0.5, 0.5, 0.5],
    );
    let (out, stdout, stderr) = superjam(&["contact", "--gap-tol", "1e-10"], &line);
    assert!(out.status.success(), "{stderr}");
    let v = &json_lines(&stdout)[0];
    let eta = dist / (2.0 * r_sphere);
    assert!(close(num(v, "eta"), eta, 1e-15), "{v}");
    assert!(close(
        num(v, "energy"),
        0.5 * (1.0 - eta * eta).powi(2),
        1e-14
    ));
    let (n, fi, fj) = (vec3(v, "normal"), vec3(v, "force_i"), vec3(v, "force_j"));
    for k in 0..3 {
        assert!(close(n[k], d[k] / dist, 1e-15));
        assert!(close(fj[k], -fi[k], 1e-15));
        assert!(fi[k] * d[k] >= 0.0, "force on i must push it away from j");
    }
    assert_eq!(v["method"], "sphere");
}

/// `pack --log` writes one CSV row per compression step, in order, ending on a jammed state; the
/// reported packing is one of the jammed states logged, and the step evaluations add up to the
/// summary's, less the confirming minimisation.
#[test]
fn pack_logs_its_steps() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let log = dir.path().join("steps.csv");
    let (o, stdout, stderr) = pack_spheres(&cache, "5", &["--log", log.to_str().unwrap()]);
    assert!(o.status.success(), "{stderr}");
    let v = &json_lines(&stdout)[0];
    let mut rd = csv::Reader::from_path(&log).unwrap();
    let header: Vec<String> = rd.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(
        header,
        [
            "step",
            "phi",
            "u_per_particle",
            "delta_phi",
            "jammed",
            "evaluations",
            "n_contacts",
            "n_contacts_iso",
            "elapsed_s"
        ]
    );
    let rows: Vec<csv::StringRecord> = rd.records().map(|r| r.unwrap()).collect();
    assert!(rows.len() >= 3, "{} rows", rows.len());
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r[0].parse::<usize>().unwrap(), k);
    }
    let last = rows.last().unwrap();
    assert_eq!(&last[4], "true");
    let phi = num(v, "phi");
    assert!(
        rows.iter()
            .any(|r| &r[4] == "true" && r[1].parse::<f64>().unwrap() == phi),
        "reported φ = {phi} is not a logged jammed state"
    );
    let logged: f64 = rows.iter().map(|r| r[5].parse::<f64>().unwrap()).sum();
    let total = num(v, "energy_evaluations");
    assert!(logged > 0.0 && logged <= total, "{logged} of {total}");
}

/// `pack --json` prints the summary fields the issue names, writes the packing file in each
/// format, answers a rerun from the cache, and rejects nonsensical flags.
#[test]
fn pack_writes_files_and_prints_the_summary() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let out = dir.path().join("p.json");
    let run = |extra: &[&str]| pack_spheres(&cache, "3", extra);
    let (o, stdout, stderr) = run(&["--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{stderr}");
    let v = &json_lines(&stdout)[0];
    for key in [
        "phi",
        "z",
        "n_contacts",
        "n_rattlers",
        "u_per_particle",
        "confirmed",
        "wall_s",
        "energy_evaluations",
    ] {
        assert!(v.get(key).is_some(), "missing {key} in {v}");
    }
    assert_eq!(v["cached"], false);
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.contains("\"format_version\": 1") || text.contains("\"format_version\":1"));
    // rerun: from the cache, same numbers; other formats
    let xyz = dir.path().join("p.xyz");
    let (o, stdout, _) = run(&["--out", xyz.to_str().unwrap(), "--format", "xyz"]);
    assert!(o.status.success());
    let w = &json_lines(&stdout)[0];
    assert_eq!(w["cached"], true);
    assert_eq!(w["phi"], v["phi"]);
    let first = std::fs::read_to_string(&xyz).unwrap();
    assert!(first.starts_with("16\n") && first.contains("pbc=\"T T T\""));
    let lmp = dir.path().join("p.lammps");
    assert!(run(&["--out", lmp.to_str().unwrap(), "--format", "lammps"])
        .0
        .status
        .success());
    assert!(std::fs::read_to_string(&lmp)
        .unwrap()
        .contains("Ellipsoids"));
    let gsd = dir.path().join("p.gsd");
    assert!(run(&["--out", gsd.to_str().unwrap(), "--format", "gsd"])
        .0
        .status
        .success());
    let packing = superjam::io::Packing::read(&out).unwrap();
    assert_eq!(
        std::fs::read(&gsd).unwrap(),
        superjam::io::gsd_bytes(&packing).unwrap()
    );
    // nonsense
    for bad in [
        &["--delta-phi", "-1"][..],
        &["--u-tol", "2"],
        &["--fast-delta-phi", "1e-5"],
        &["--n", "1"],
        &["--precondition-shift", "-0.1"],
        &["--precondition-refresh", "0"],
        &["--lbfgs-memory", "0"],
        &["--overshoot-balance", "1"],
        &["--overshoot-balance", "-1"],
        &["--overshoot-balance", "NaN"],
        &["--overshoot-u", "1e-12"],
        &["--stop-at-balance", "maybe"],
        &["--walk-predictor", "yes"],
        &["--max-iterations", "0"],
    ] {
        let (o, _, stderr) = run(bad);
        assert!(!o.status.success(), "{bad:?} accepted");
        assert!(
            stderr.contains("error") && !stderr.contains("panicked"),
            "{stderr}"
        );
    }
}

#[test]
fn render_draws_a_packing_and_refuses_bad_requests() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("cache");
    let packing = dir.path().join("p.json");
    let (o, _, stderr) = pack_spheres(&cache, "4", &["--out", packing.to_str().unwrap()]);
    assert!(o.status.success(), "{stderr}");
    let png = dir.path().join("p.png");
    let p = packing.to_str().unwrap();
    let out = png.to_str().unwrap();
    let (o, stdout, stderr) = superjam(
        &[
            "render", p, "--out", out, "--color", "contacts", "--size", "200x150", "--json",
        ],
        "",
    );
    assert!(o.status.success(), "{stderr}");
    let v = &json_lines(&stdout)[0];
    assert!(num(v, "images") >= 16.0 && num(v, "coverage") > 0.1, "{v}");
    let img = image::open(&png).unwrap();
    assert_eq!((img.width(), img.height()), (200, 150));
    for (args, says) in [
        (vec!["--size", "0x100"], "--size"),
        (vec!["--size", "100"], "WIDTHxHEIGHT"),
        (vec!["--slab=-2"], "--slab"),
        (vec!["--slab", "0"], "--slab"),
    ] {
        let mut a = vec!["render", p, "--out", out];
        a.extend(args);
        let (o, _, stderr) = superjam(&a, "");
        assert_eq!(o.status.code(), Some(2), "{stderr}");
        assert!(
            stderr.contains(says) && !stderr.contains("panicked"),
            "{stderr}"
        );
    }
    // an unknown colour key is a usage error
    let (o, _, stderr) = superjam(&["render", p, "--out", out, "--color", "rainbow"], "");
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    // an unreadable packing and a non-PNG output name
    let junk = dir.path().join("junk.json");
    std::fs::write(&junk, "{\"format_version\": 1, \"n\": ").unwrap();
    let (o, _, stderr) = superjam(&["render", junk.to_str().unwrap(), "--out", out], "");
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr.contains("junk.json") && !stderr.contains("panicked"),
        "{stderr}"
    );
    let (o, _, stderr) = superjam(&["render", p, "--out", "p.jpg"], "");
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr.contains(".png"), "{stderr}");
}

/// A particle longer than the box touches its own periodic image: not a packing of N particles
/// (and `analyze` refuses it), so `pack` fails naming the N that would work instead of reporting
/// it confirmed (issue 23).
#[test]
fn pack_refuses_a_particle_touching_its_own_image() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().to_str().unwrap();
    let args = [
        "pack", "--p", "1", "--axes", "1,1,20", "--n", "2", "--json", "--cache", cache,
    ];
    let (out, stdout, stderr) = superjam(&args, "");
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stdout.is_empty(), "{stdout}");
    assert!(
        stderr.contains("touches its own periodic image"),
        "{stderr}"
    );
    assert!(stderr.contains("N ≥ 764"), "{stderr}");
}

/// Centres whose distance squared overflows get a clear refusal, not "not finite" (issue 23);
/// 1e150 apart still answers: for identical axis-aligned particles along x, η = d / (2a) exactly.
#[test]
fn contact_refuses_centres_too_far_apart() {
    let line = |x: f64| pair_line(1.5, [1.0, 1.0, 2.0], [x, 0.0, 0.0], ID, [0.0; 3], ID);
    let input = format!("{}\n{}\n", line(1e155), line(1e150));
    let (_, stdout, stderr) = superjam(&["contact"], &input);
    assert!(stderr.contains("so far apart"), "{stderr}");
    let lines = json_lines(&stdout);
    assert!(lines[0]["error"].as_str().unwrap().contains("so far apart"));
    assert!(close(num(&lines[1], "eta"), 5e149, 1e-12), "{}", lines[1]);
}
