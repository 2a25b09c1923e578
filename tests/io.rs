//! Files end to end: packing files round trip bit for bit and reject each kind of damage with the
//! error that names it; the OVITO and LAMMPS exports parse back to the packing's exact values.

mod support;
use support::{random_packing, shapes};

use proptest::prelude::*;
use std::path::Path;
use superjam::geometry::{Pose, Shape, ShapeError};
use superjam::io::{
    lammps_data, ovito_xyz, write_lammps_data, write_ovito_xyz, ExportWarning, Packing,
    PackingError, Summary, FORMAT_VERSION, OVITO_COLUMNS,
};

fn summary() -> Summary {
    Summary {
        phi: 0.6412345678901234,
        z: 5.998,
        n_contacts: 1198,
        n_rattlers: 3,
        u_per_particle: 1.1e-10,
        pressure: 2.5e-5,
        confirmed: true,
        wall_s: 31.25,
        energy_evaluations: 123_456,
        extra: Default::default(),
    }
}

fn bits(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

// ---------------------------------------------------------------------------------------------
// Packing files
// ---------------------------------------------------------------------------------------------

#[test]
fn write_read_round_trips_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    for (i, shape) in shapes().into_iter().enumerate() {
        let mut p = random_packing(shape, 60, i as u64, 7.25, 0.1);
        if i % 2 == 0 {
            p = p.with_summary(summary());
        }
        let path = dir.path().join(format!("sub/packing{i}.json"));
        p.write(&path).unwrap();
        let q = Packing::read(&path).unwrap();
        assert_eq!(q, p);
        for (a, b) in p.particles.iter().zip(&q.particles) {
            assert_eq!(bits(&a.center), bits(&b.center));
            assert_eq!(bits(&a.quat_wxyz), bits(&b.quat_wxyz));
        }
        assert_eq!(q.format_version, FORMAT_VERSION);
        assert_eq!(q.engine_version, superjam::ENGINE_VERSION);
        // One particle per line.
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(
            text.lines().filter(|l| l.contains("\"center\"")).count(),
            60
        );
    }
}

#[test]
fn helpers_poses_shape_phi_wrapped() {
    let shape = Shape::sphere(1.0).unwrap();
    let mut p = random_packing(shape, 10, 3, 7.25, 0.1);
    p.box_length = 10.0;
    let phi = p.phi().unwrap();
    assert!((phi - 10.0 * 4.0 / 3.0 * std::f64::consts::PI / 1000.0).abs() < 1e-15);
    assert_eq!(p.shape().unwrap(), shape);
    // Quaternions need not be unit in the file; poses() normalises them.
    p.particles[0].quat_wxyz = [2.0, 0.0, 0.0, 2.0];
    let q = p.poses()[0].wxyz();
    let h = 0.5f64.sqrt();
    assert!((q[0] - h).abs() < 1e-15 && (q[3] - h).abs() < 1e-15);
    // Centres are kept as written; wrapped() maps them into [0, L).
    p.particles[1].center = [-0.25, 10.0, 23.5];
    let back = Packing::from_json(&p.to_json().unwrap()).unwrap();
    assert_eq!(back.particles[1].center, [-0.25, 10.0, 23.5]);
    assert_eq!(back.wrapped().particles[1].center, [9.75, 0.0, 3.5]);
}

/// The text of a valid packing with one edit applied to it.
fn edited(edit: impl Fn(&str) -> String) -> String {
    let p = random_packing(Shape::new(1.5, [0.8, 1.0, 1.25]).unwrap(), 4, 11, 7.25, 0.1)
        .with_summary(summary());
    let text = p.to_json().unwrap();
    let out = edit(&text);
    assert_ne!(out, text, "the edit changed nothing");
    out
}

#[test]
fn damaged_files_give_the_error_that_names_the_damage() {
    use PackingError as E;
    let check = |name: &str, text: String, ok: fn(&PackingError) -> bool| {
        let err = Packing::from_json(&text).expect_err(name);
        assert!(ok(&err), "{name}: got {err:?}");
        err.to_string()
    };

    check("empty", String::new(), |e| matches!(e, E::Empty));
    check("blank", " \n".into(), |e| matches!(e, E::Empty));
    let msg = check(
        "truncated",
        edited(|t| t[..t.len() / 2].to_string()),
        |e| matches!(e, E::Truncated { line, .. } if *line > 5),
    );
    assert!(msg.contains("truncated"), "{msg}");
    let msg = check(
        "malformed",
        edited(|t| t.replacen("\"n\": 4,", "\"n\": 4;", 1)),
        |e| matches!(e, E::Malformed { line: 8, .. }),
    );
    assert!(msg.contains("line 8"), "{msg}");
    check("not an object", "[1, 2]".into(), |e| {
        matches!(e, E::NotAnObject("array"))
    });
    check(
        "no version",
        edited(|t| t.replacen("\"format_version\": 1,", "", 1)),
        |e| matches!(e, E::MissingFormatVersion),
    );
    let msg = check(
        "future version",
        edited(|t| t.replacen("\"format_version\": 1", "\"format_version\": 2", 1)),
        |e| matches!(e, E::UnsupportedFormatVersion { found, supported: 1 } if found == "2"),
    );
    assert!(msg.contains("format_version 2"), "{msg}");
    check(
        "version as a string",
        edited(|t| t.replacen("\"format_version\": 1", "\"format_version\": \"1\"", 1)),
        |e| matches!(e, E::UnsupportedFormatVersion { .. }),
    );
    let msg = check(
        "n mismatch",
        edited(|t| t.replacen("\"n\": 4,", "\"n\": 5,", 1)),
        |e| matches!(e, E::CountMismatch { n: 5, particles: 4 }),
    );
    assert!(
        msg.contains("n = 5") && msg.contains("4 particles"),
        "{msg}"
    );
    check(
        "zero box",
        edited(|t| t.replacen("\"box_length\": 7.25", "\"box_length\": 0.0", 1)),
        |e| matches!(e, E::BadBox(x) if *x == 0.0),
    );
    check(
        "negative box",
        edited(|t| t.replacen("\"box_length\": 7.25", "\"box_length\": -7.25", 1)),
        |e| matches!(e, E::BadBox(_)),
    );
    check(
        "p out of range",
        edited(|t| t.replacen("\"p\": 1.5", "\"p\": 0.5", 1)),
        |e| matches!(e, E::Shape(ShapeError::POutOfRange { .. })),
    );
    check(
        "negative axis",
        edited(|t| t.replacen("[0.8, 1.0, 1.25]", "[0.8, -1.0, 1.25]", 1)),
        |e| matches!(e, E::Shape(ShapeError::BadAxes(_))),
    );
    let msg = check(
        "zero quaternion",
        edited(|t| {
            let i = t.match_indices("\"quat_wxyz\": [").nth(2).unwrap().0;
            let j = i + t[i..].find(']').unwrap();
            format!("{}\"quat_wxyz\": [0, 0, 0, 0{}", &t[..i], &t[j..])
        }),
        |e| matches!(e, E::BadQuaternion { index: 2, .. }),
    );
    assert!(msg.contains("particle 2"), "{msg}");
    // JSON has no NaN; other writers emit null, which is a schema error at the right line.
    let msg = check(
        "null centre component",
        edited(|t| {
            let i = t.find("\"center\": [").unwrap() + "\"center\": [".len();
            let j = i + t[i..].find(',').unwrap();
            format!("{}null{}", &t[..i], &t[j..])
        }),
        |e| matches!(e, E::Schema { line: 16, .. }),
    );
    assert!(msg.contains("null"), "{msg}");
    check(
        "overflowing number",
        edited(|t| t.replacen("\"box_length\": 7.25", "\"box_length\": 1e400", 1)),
        |e| matches!(e, E::Malformed { .. }),
    );
    let msg = check(
        "misspelt field",
        edited(|t| t.replacen("\"quat_wxyz\"", "\"quat_xyzw\"", 1)),
        |e| matches!(e, E::Schema { .. }),
    );
    assert!(msg.contains("quat_xyzw"), "{msg}");
    let msg = check(
        "missing field",
        edited(|t| t.replacen("\"seed\": 11,", "", 1)),
        |e| matches!(e, E::Schema { .. } | E::SchemaOf(_)),
    );
    assert!(msg.contains("seed"), "{msg}");
    // Edits that leave a valid packing are caught by the checksum.
    let msg = check(
        "edited coordinate",
        edited(|t| {
            let i = t.find("\"center\": [").unwrap() + "\"center\": [".len();
            format!("{}1{}", &t[..i], &t[i..])
        }),
        |e| matches!(e, E::ChecksumMismatch { .. }),
    );
    assert!(msg.contains("edited or corrupted"), "{msg}");
    check(
        "edited summary",
        edited(|t| t.replacen("\"phi\": 0.64", "\"phi\": 0.66", 1)),
        |e| matches!(e, E::ChecksumMismatch { .. }),
    );
    check(
        "malformed checksum",
        edited(|t| t.replacen("\"checksum\": \"blake3:", "\"checksum\": \"md5:", 1)),
        |e| matches!(e, E::BadChecksum(_)),
    );
    // Layout is not content: the same packing on one line still checks out.
    let text = edited(|t| t.replace('\n', " "));
    assert!(Packing::from_json(&text).is_ok());
}

#[test]
fn invalid_packings_are_never_written() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("p.json");
    let good = random_packing(Shape::sphere(0.5).unwrap(), 5, 1, 7.25, 0.1);

    let mut p = good.clone();
    p.particles[3].center[1] = f64::NAN;
    let err = p.write(&path).unwrap_err();
    assert!(
        matches!(err, PackingError::NonFiniteCenter { index: 3, .. }),
        "{err}"
    );

    let mut p = good.clone().with_summary(summary());
    p.summary.as_mut().unwrap().z = f64::NAN;
    let err = p.write(&path).unwrap_err();
    assert!(
        matches!(err, PackingError::NonFiniteSummary { field: "z", .. }),
        "{err}"
    );

    let mut p = good.clone().with_summary(summary());
    let extra = &mut p.summary.as_mut().unwrap().extra;
    extra.insert("s2".into(), 0.04.into());
    extra.insert("phi".into(), 0.5.into());
    let err = p.write(&path).unwrap_err();
    assert!(
        matches!(&err, PackingError::SummaryFieldClash(k) if k == "phi"),
        "{err}"
    );

    let mut p = good.clone();
    p.particles.pop();
    assert!(matches!(
        p.write(&path),
        Err(PackingError::CountMismatch { .. })
    ));

    let mut p = good.clone();
    p.format_version = 2;
    assert!(matches!(
        p.write(&path),
        Err(PackingError::WrongVersionForWrite(2))
    ));

    assert!(!path.exists());
    assert!(matches!(
        Packing::read(&path),
        Err(PackingError::Read { .. })
    ));
    // Exporters validate too.
    let mut p = good;
    p.particles[0].quat_wxyz = [0.0; 4];
    assert!(matches!(
        ovito_xyz(&p),
        Err(PackingError::BadQuaternion { index: 0, .. })
    ));
    assert!(matches!(
        lammps_data(&p),
        Err(PackingError::BadQuaternion { index: 0, .. })
    ));
}

proptest! {
    // No failure persistence: tests must not write into the repository (a failure prints its
    // minimal input, which is enough to reproduce it).
    #![proptest_config(ProptestConfig {
        failure_persistence: None,
        ..ProptestConfig::with_cases(64)
    })]

    /// Any valid packing survives to_json/from_json bit for bit, whatever its floats.
    #[test]
    fn json_round_trip(
        seed in any::<u64>(),
        n in 0usize..20,
        p in 0.6f64..4.0,
        axes in [0.5f64..2.0, 0.5f64..2.0, 0.5f64..2.0],
        scale in prop_oneof![Just(1.0), Just(1e-200), Just(1e200)],
    ) {
        let shape = Shape::new(p, axes).unwrap();
        let mut pk = random_packing(shape, n, seed, 7.25, 0.1);
        for q in &mut pk.particles {
            q.center = q.center.map(|x| x * scale);
        }
        let back = Packing::from_json(&pk.to_json().unwrap()).unwrap();
        prop_assert_eq!(back, pk);
    }
}

// ---------------------------------------------------------------------------------------------
// Exports
// ---------------------------------------------------------------------------------------------

fn parse_f64s(fields: &[&str]) -> Vec<f64> {
    fields.iter().map(|s| s.parse::<f64>().unwrap()).collect()
}

/// The packing's poses with centres wrapped: what the exporters must write, exactly.
fn expected(p: &Packing) -> Vec<Pose> {
    p.wrapped().poses()
}

#[test]
fn ovito_xyz_parses_back_exactly() {
    let dir = tempfile::tempdir().unwrap();
    for (i, shape) in shapes().into_iter().enumerate() {
        let p = random_packing(shape, 40, 100 + i as u64, 7.25, 0.1);
        let path = dir.path().join(format!("x{i}.xyz"));
        write_ovito_xyz(&p, &path).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 2 + p.n);
        assert_eq!(lines[0], p.n.to_string());
        assert_eq!(
            lines[1],
            "Lattice=\"7.25 0 0 0 7.25 0 0 0 7.25\" Origin=\"0 0 0\" pbc=\"T T T\" \
             Properties=species:S:1:pos:R:3:orientation:R:4:aspherical_shape:R:3:\
             superquadric_roundness:R:2"
        );
        let spec = shape.spec();
        for (line, pose) in lines[2..].iter().zip(expected(&p)) {
            let f: Vec<&str> = line.split_whitespace().collect();
            assert_eq!(f.len(), 13, "{line}");
            assert_eq!(f[0], "SE");
            let v = parse_f64s(&f[1..]);
            assert_eq!(bits(&v[0..3]), bits(pose.center.as_slice()));
            assert!(v[0..3].iter().all(|&x| (0.0..7.25).contains(&x)));
            let [w, x, y, z] = pose.wxyz();
            assert_eq!(
                bits(&v[3..7]),
                bits(&[x, y, z, w]),
                "orientation is (x, y, z, w)"
            );
            assert_eq!(bits(&v[7..10]), bits(&spec.axes), "semi-axes");
            assert_eq!(bits(&v[10..12]), bits(&[1.0 / spec.p, 1.0 / spec.p]));
        }
    }
}

/// The OVITO helper (contrib/ovito/superjam_import.py) recognises the header the exporter writes
/// and maps its columns as [`OVITO_COLUMNS`] says: the Python lists are the Rust ones.
#[test]
fn ovito_helper_matches_the_exporter() {
    let helper = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("contrib/ovito/superjam_import.py"),
    )
    .unwrap();
    let p = random_packing(Shape::new(1.5, [1.0, 1.0, 1.0]).unwrap(), 2, 1, 7.25, 0.1);
    let text = ovito_xyz(&p).unwrap();
    let header = text.lines().nth(1).unwrap();
    let properties = header
        .split_whitespace()
        .find_map(|f| f.strip_prefix("Properties="))
        .unwrap();
    assert!(
        helper.contains(&format!("SUPERJAM_PROPERTIES = (\n    \"{properties}\"\n)")),
        "SUPERJAM_PROPERTIES is not {properties}"
    );
    let list = helper
        .split_once("COLUMNS = [\n")
        .and_then(|(_, rest)| rest.split_once("\n]"))
        .unwrap()
        .0;
    let columns: Vec<&str> = list
        .lines()
        .map(|l| l.trim().trim_end_matches(',').trim_matches('"'))
        .collect();
    assert_eq!(columns, OVITO_COLUMNS);
    // one column of the mapping per column of a particle line
    let line = text.lines().nth(2).unwrap();
    assert_eq!(line.split_whitespace().count(), OVITO_COLUMNS.len());
}

/// The header lines, the Atoms and the Ellipsoids sections of a LAMMPS data text.
fn lammps_sections(text: &str) -> (Vec<&str>, Vec<&str>, Vec<&str>) {
    let lines: Vec<&str> = text.lines().collect();
    let atoms = lines.iter().position(|l| l.starts_with("Atoms")).unwrap();
    let ell = lines.iter().position(|l| *l == "Ellipsoids").unwrap();
    let body = |a: usize, b: usize| -> Vec<&str> {
        lines[a + 1..b]
            .iter()
            .copied()
            .filter(|l| !l.trim().is_empty())
            .collect()
    };
    (
        lines[1..atoms]
            .iter()
            .copied()
            .filter(|l| !l.trim().is_empty())
            .collect(),
        body(atoms, ell),
        body(ell, lines.len()),
    )
}

#[test]
fn lammps_data_parses_back_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let shape = Shape::new(1.0, [0.3, 1.0, 1.0]).unwrap();
    let p = random_packing(shape, 40, 5, 7.25, 0.1);
    let path = dir.path().join("p.data");
    let warnings = write_lammps_data(&p, &path).unwrap();
    assert!(warnings.is_empty());
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.starts_with("LAMMPS data file: superjam packing, N = 40, p = 1,"));
    assert!(!text.contains("WARNING"));
    let (header, atoms, ellipsoids) = lammps_sections(&text);
    assert_eq!(
        header,
        [
            "40 atoms",
            "1 atom types",
            "40 ellipsoids",
            "0 7.25 xlo xhi",
            "0 7.25 ylo yhi",
            "0 7.25 zlo zhi",
        ]
    );
    assert!(text.contains("\nAtoms # ellipsoid\n"));
    assert_eq!(atoms.len(), 40);
    assert_eq!(ellipsoids.len(), 40);
    for (i, ((a, e), pose)) in atoms.iter().zip(&ellipsoids).zip(expected(&p)).enumerate() {
        let a: Vec<&str> = a.split_whitespace().collect();
        // atom-ID atom-type ellipsoidflag density x y z
        assert_eq!(a[..4], [(i + 1).to_string().as_str(), "1", "1", "1"]);
        assert_eq!(bits(&parse_f64s(&a[4..])), bits(pose.center.as_slice()));
        // atom-ID shapex shapey shapez quatw quati quatj quatk; shapes are diameters
        let e: Vec<&str> = e.split_whitespace().collect();
        assert_eq!(e.len(), 8);
        assert_eq!(e[0], (i + 1).to_string());
        let v = parse_f64s(&e[1..]);
        assert_eq!(bits(&v[..3]), bits(&[0.6, 2.0, 2.0]));
        assert_eq!(bits(&v[3..]), bits(&pose.wxyz()), "scalar-first quaternion");
    }
}

#[test]
fn lammps_export_of_a_non_ellipsoid_is_flagged() {
    let dir = tempfile::tempdir().unwrap();
    let p = random_packing(Shape::new(1.5, [0.8, 1.0, 1.25]).unwrap(), 3, 9, 7.25, 0.1);
    let path = dir.path().join("p.data");
    let warnings = write_lammps_data(&p, &path).unwrap();
    assert_eq!(warnings, [ExportWarning::NotAnEllipsoid { p: 1.5 }]);
    let text = std::fs::read_to_string(Path::new(&path)).unwrap();
    let first = text.lines().next().unwrap();
    assert!(
        first.contains("p = 1.5") && first.contains("WARNING"),
        "{first}"
    );
    assert!(text.contains("\n# WARNING: LAMMPS ellipsoids have p = 1; this packing has p = 1.5"));
    // The sections are still complete.
    let (header, atoms, ellipsoids) = lammps_sections(&text);
    assert!(header.contains(&"3 ellipsoids"));
    assert_eq!((atoms.len(), ellipsoids.len()), (3, 3));
}

// Fuzzing the packing reader (bounded: proptest's default 256 cases per property): any text,
// and any one-byte edit, deletion or truncation of a valid file, is read or refused with an
// error, never a panic; what is read is valid and writes back to the same packing.
mod fuzz {
    use super::*;

    fn valid_text() -> String {
        random_packing(Shape::new(1.5, [0.8, 1.0, 1.25]).unwrap(), 4, 11, 7.25, 0.1)
            .with_summary(summary())
            .to_json()
            .unwrap()
    }

    fn read_back_is_consistent(text: &str) -> Result<(), TestCaseError> {
        if let Ok(p) = Packing::from_json(text) {
            prop_assert!(p.validate().is_ok());
            let again = Packing::from_json(&p.to_json().unwrap()).unwrap();
            prop_assert_eq!(again, p);
        }
        Ok(())
    }

    proptest! {
        #[test]
        fn any_text_reads_or_errors(text in ".{0,400}") {
            read_back_is_consistent(&text)?;
        }

        #[test]
        fn edited_files_read_or_error(at in 0.0f64..1.0, byte in 0x20u8..0x7f, kind in 0..3u8) {
            let text = valid_text();
            let i = ((text.len() - 1) as f64 * at) as usize;
            let mut bytes = text.into_bytes();
            match kind {
                0 => bytes[i] = byte,
                1 => { bytes.remove(i); }
                _ => bytes.truncate(i),
            }
            if let Ok(edited) = String::from_utf8(bytes) {
                read_back_is_consistent(&edited)?;
            }
        }
    }
}
