//! Exporters of a [`Packing`] for visualisation and for other simulation codes: OVITO's extended
//! XYZ (superquadric particles) and a LAMMPS data file for `atom_style ellipsoid`. The GSD export
//! (HOOMD-blue, OVITO with the shapes built in; float32) is [`super::gsd`].
//!
//! Both validate the packing first, wrap the centres into [0, L)³ (both programs expect atoms in
//! the box), write unit quaternions (normalised from `quat_wxyz`), print every number in its
//! shortest round-trip form (so the file holds the exact f64 values), and write atomically.
//!
//! # OVITO extended XYZ
//! ```text
//! 2
//! Lattice="3.5 0 0 0 3.5 0 0 0 3.5" Origin="0 0 0" pbc="T T T" Properties=species:S:1:pos:R:3:orientation:R:4:aspherical_shape:R:3:superquadric_roundness:R:2
//! SE 0.5 1 1.5 0 0 0 1 0.8 1 1.25 0.6666666666666666 0.6666666666666666
//! SE 2 2.5 3 0.5 0.5 0.5 0.5 0.8 1 1.25 0.6666666666666666 0.6666666666666666
//! ```
//! - `orientation` is OVITO's `Orientation` property in its (x, y, z, w) component order; OVITO's
//!   quaternion is, like ours, the active rotation of the particle's body frame into the lab.
//! - `aspherical_shape` is OVITO's `Aspherical Shape`: the three **semi-axes** a, b, c.
//! - `superquadric_roundness` is (φ, θ) of OVITO's superquadric
//!   (|x/a|^{2/φ} + |y/b|^{2/φ})^{φ/θ} + |z/c|^{2/θ} = 1 (OVITO manual, "Non-spherical particle
//!   shapes", Superquadrics). Our |x/a|^{2p} + |y/b|^{2p} + |z/c|^{2p} = 1 is φ = θ = 1/p; p = 1
//!   gives (1, 1), OVITO's ellipsoid.
//! - **Caveat (checked with the `ovito` 3.17.2 Python module):** OVITO's XYZ reader maps `pos`,
//!   `orientation` and `aspherical_shape` to its standard properties by name, but no column name
//!   maps to `Superquadric Roundness`: `superquadric_roundness`, `roundness`,
//!   `Superquadric_Roundness`, `SuperquadricRoundness` and the like become user properties (so
//!   OVITO renders ellipsoids), and the quoted name `Superquadric Roundness` maps but writes both
//!   columns into its first component. The one step is `contrib/ovito/superjam_import.py`:
//!   `import_superjam(path)` imports with `columns=` [`OVITO_COLUMNS`], and
//!   `python contrib/ovito/superjam_import.py packing.xyz out.png` renders; in the desktop
//!   program, "Edit column mapping" in the file source panel. (OVITO's number parser reads a few
//!   positions 1 ulp off the exact values in the file.)
//!
//! # LAMMPS data (`atom_style ellipsoid`)
//! ```text
//! LAMMPS data file: superjam packing, N = 2, p = 1, semi-axes [0.8, 1, 1.25] (superjam 0.1.0)
//!
//! 2 atoms
//! 1 atom types
//! 2 ellipsoids
//!
//! 0 3.5 xlo xhi
//! 0 3.5 ylo yhi
//! 0 3.5 zlo zhi
//!
//! Atoms # ellipsoid
//!
//! 1 1 1 1 0.5 1 1.5
//! 2 1 1 1 2 2.5 3
//!
//! Ellipsoids
//!
//! 1 1.6 2 2.5 1 0 0 0
//! 2 1.6 2 2.5 0.5 0.5 0.5 0.5
//! ```
//! Atoms columns are `atom-ID atom-type ellipsoidflag density x y z` (read_data manual, Atoms
//! section, style ellipsoid; density 1); Ellipsoids columns are
//! `atom-ID shapex shapey shapez quatw quati quatj quatk`, where the shape values are the
//! **diameters** 2a, 2b, 2c and the quaternion is scalar-first, the same active body → lab
//! rotation. LAMMPS ellipsoids are p = 1 only, and stock LAMMPS has no superellipsoid atom
//! style: a packing with p ≠ 1 is still written, as the ellipsoids with the same semi-axes
//! (smaller than the particles for p > 1, larger for p < 1: good for positions and orientations,
//! not for contacts), but its title line and a `#` comment line say so, and [`write_lammps_data`]
//! returns an [`ExportWarning::NotAnEllipsoid`]. (Checked: LAMMPS 2025-07-22 `read_data` with
//! `atom_style ellipsoid` reads both kinds of file, comment line included, and reports these
//! positions, diameters and quaternions; OVITO's LAMMPS data reader turns the diameters back into
//! the semi-axes.)

use super::packing::{wrap, Packing, PackingError};
use std::fmt::Write as _;
use std::path::Path;

/// The column mapping to pass to OVITO's `import_file(path, columns=...)` for a file written by
/// [`write_ovito_xyz`], so that the roundness column becomes OVITO's standard
/// `Superquadric Roundness` property (OVITO does not map it by name; see the module docs). The
/// OVITO helper `contrib/ovito/superjam_import.py` holds the same list (`COLUMNS`).
pub const OVITO_COLUMNS: [&str; 13] = [
    "Particle Type",
    "Position.X",
    "Position.Y",
    "Position.Z",
    "Orientation.X",
    "Orientation.Y",
    "Orientation.Z",
    "Orientation.W",
    "Aspherical Shape.X",
    "Aspherical Shape.Y",
    "Aspherical Shape.Z",
    "Superquadric Roundness.Phi",
    "Superquadric Roundness.Theta",
];

/// The species name of every particle in the XYZ file (not a chemical element, so OVITO gives
/// it no element radius or colour).
pub const XYZ_SPECIES: &str = "SE";

/// Something an exporter wrote but that the target program will not read as intended.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ExportWarning {
    #[error(
        "LAMMPS ellipsoids have p = 1; this packing has p = {p}, written as ellipsoids with the \
         same semi-axes"
    )]
    NotAnEllipsoid { p: f64 },
}

/// The OVITO extended-XYZ text of a packing.
pub fn ovito_xyz(packing: &Packing) -> Result<String, PackingError> {
    packing.validate()?;
    let l = packing.box_length;
    let spec = packing.shape;
    let [a, b, c] = spec.axes;
    let r = 1.0 / spec.p;
    let shape_cols = format!("{} {} {} {} {}", num(a), num(b), num(c), num(r), num(r));
    let mut s = String::with_capacity(128 + 160 * packing.n);
    let ls = num(l);
    writeln!(s, "{}", packing.n).unwrap();
    writeln!(
        s,
        "Lattice=\"{ls} 0 0 0 {ls} 0 0 0 {ls}\" Origin=\"0 0 0\" pbc=\"T T T\" \
         Properties=species:S:1:pos:R:3:orientation:R:4:aspherical_shape:R:3:\
         superquadric_roundness:R:2"
    )
    .unwrap();
    for pose in packing.try_poses()? {
        let [qw, qx, qy, qz] = pose.wxyz();
        let [x, y, z]: [f64; 3] = pose.center.map(|v| wrap(v, l)).into();
        writeln!(
            s,
            "{XYZ_SPECIES} {} {} {} {} {} {} {} {shape_cols}",
            num(x),
            num(y),
            num(z),
            num(qx),
            num(qy),
            num(qz),
            num(qw)
        )
        .unwrap();
    }
    Ok(s)
}

/// Writes [`ovito_xyz`] atomically to `path`.
pub fn write_ovito_xyz(packing: &Packing, path: impl AsRef<Path>) -> Result<(), PackingError> {
    let text = ovito_xyz(packing)?;
    write(path.as_ref(), &text)
}

/// The LAMMPS data text of a packing (`atom_style ellipsoid`), with the warnings that apply.
pub fn lammps_data(packing: &Packing) -> Result<(String, Vec<ExportWarning>), PackingError> {
    packing.validate()?;
    let l = packing.box_length;
    let spec = packing.shape;
    let mut warnings = Vec::new();
    if spec.p != 1.0 {
        warnings.push(ExportWarning::NotAnEllipsoid { p: spec.p });
    }
    let axes = spec.axes.map(num).join(", ");
    let mut s = String::with_capacity(256 + 120 * packing.n);
    let title_warning = if warnings.is_empty() {
        ""
    } else {
        " [WARNING: written as p = 1 ellipsoids]"
    };
    writeln!(
        s,
        "LAMMPS data file: superjam packing, N = {}, p = {}, semi-axes [{axes}] (superjam {}){title_warning}",
        packing.n,
        num(spec.p),
        crate::ENGINE_VERSION
    )
    .unwrap();
    s.push('\n');
    for w in &warnings {
        writeln!(s, "# WARNING: {w}").unwrap();
        s.push('\n');
    }
    let n = packing.n;
    let ls = num(l);
    write!(
        s,
        "{n} atoms\n1 atom types\n{n} ellipsoids\n\n\
         0 {ls} xlo xhi\n0 {ls} ylo yhi\n0 {ls} zlo zhi\n\n\
         Atoms # ellipsoid\n\n"
    )
    .unwrap();
    let poses = packing.try_poses()?;
    for (i, pose) in poses.iter().enumerate() {
        let [x, y, z]: [f64; 3] = pose.center.map(|v| wrap(v, l)).into();
        writeln!(s, "{} 1 1 1 {} {} {}", i + 1, num(x), num(y), num(z)).unwrap();
    }
    s.push_str("\nEllipsoids\n\n");
    let d = spec.axes.map(|a| num(2.0 * a)).join(" ");
    for (i, pose) in poses.iter().enumerate() {
        let q = pose.wxyz().map(num).join(" ");
        writeln!(s, "{} {d} {q}", i + 1).unwrap();
    }
    Ok((s, warnings))
}

/// Writes [`lammps_data`] atomically to `path`; returns the warnings (also in the file).
pub fn write_lammps_data(
    packing: &Packing,
    path: impl AsRef<Path>,
) -> Result<Vec<ExportWarning>, PackingError> {
    let (text, warnings) = lammps_data(packing)?;
    write(path.as_ref(), &text)?;
    Ok(warnings)
}

fn write(path: &Path, text: &str) -> Result<(), PackingError> {
    crate::io::files::write_atomic(path, text.as_bytes()).map_err(|cause| PackingError::Write {
        path: path.to_path_buf(),
        cause,
    })
}

/// A finite f64 in its shortest round-trip decimal form: plain for moderate magnitudes, with an
/// exponent otherwise (Rust's `{}` would print 1e-300 with 300 zeros). Both forms parse back to
/// the same bits (strtod, Python `float`, Rust `parse`).
fn num(x: f64) -> String {
    let a = x.abs();
    if a == 0.0 || (1e-5..1e16).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_round_trip_exactly() {
        for x in [
            0.0,
            -0.0,
            1.0,
            0.1,
            1.0 / 3.0,
            -2.5e-17,
            1e-300,
            6.02e23,
            f64::MIN_POSITIVE,
            f64::MAX,
            12345.678901234567,
        ] {
            let s = num(x);
            assert_eq!(
                s.parse::<f64>().unwrap().to_bits(),
                x.to_bits(),
                "{x} -> {s}"
            );
        }
        assert_eq!(num(1e-300), "1e-300");
        assert_eq!(num(0.5), "0.5");
        assert_eq!(num(3.0), "3");
    }
}
