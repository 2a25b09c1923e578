//! Helpers shared by the integration tests (each test file that needs them says `mod support;`):
//! running the binary, random directions and packings, the common shape list, fixtures.
//! A test crate uses only some of them, hence `allow(dead_code)`.
#![allow(dead_code)]

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::io::Write;
use std::process::{Command, Output, Stdio};
use superjam::geometry::{random_orientation, Pose, Shape};
use superjam::io::{Packing, ProtocolRecord};

/// Runs the `superjam` binary with `args`, feeding `stdin`; returns (output, stdout, stderr).
pub fn superjam(args: &[&str], stdin: &str) -> (Output, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_superjam"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn superjam");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(stdin.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8(out.stdout.clone()).unwrap();
    let stderr = String::from_utf8(out.stderr.clone()).unwrap();
    (out, stdout, stderr)
}

/// A uniformly random unit vector (rejection from the cube).
pub fn random_unit(rng: &mut ChaCha8Rng) -> nalgebra::Vector3<f64> {
    loop {
        let v: nalgebra::Vector3<f64> = nalgebra::Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let n2 = v.norm_squared();
        if n2 > 1e-6 && n2 <= 1.0 {
            return v / n2.sqrt();
        }
    }
}

/// An error `e` within the tolerance `tol`.
pub fn within(e: f64, tol: f64) -> bool {
    e <= tol
}

/// Shapes that span the formats' cases: a sphere, an oblate ellipsoid, a p > 1 and a p < 1
/// superellipsoid, and a cube-like superball.
pub fn shapes() -> Vec<Shape> {
    vec![
        Shape::sphere(0.5).unwrap(),
        Shape::new(1.0, [0.3, 1.0, 1.0]).unwrap(),
        Shape::new(1.5, [0.8, 1.0, 1.25]).unwrap(),
        Shape::new(0.75, [1.0, 1.0, 3.0]).unwrap(),
        Shape::new(4.0, [1.0, 1.0, 1.0]).unwrap(),
    ]
}

/// `n` particles of `shape` at random poses in a box of side `l`, some centres outside
/// [0, L)³ (by `spill` L on each side) so that wrapping is exercised; no summary.
pub fn random_packing(shape: Shape, n: usize, seed: u64, l: f64, spill: f64) -> Packing {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let poses: Vec<Pose> = (0..n)
        .map(|_| {
            let c = [(); 3].map(|_| rng.random::<f64>() * (1.0 + 2.0 * spill) * l - spill * l);
            Pose::new(c.into(), random_orientation(&mut rng))
        })
        .collect();
    let protocol = ProtocolRecord::new("protocol1")
        .with("delta_phi", 1e-3)
        .with("u_tol", 1e-10)
        .with("force_balance_tol", 1e-4)
        .with("minimizer", "lbfgs");
    Packing::new(&shape, l, seed, protocol, &poses)
}

/// The packing `tests/fixtures/analysis/<name>.json`.
pub fn analysis_fixture(name: &str) -> Packing {
    let path = format!(
        "{}/tests/fixtures/analysis/{name}.json",
        env!("CARGO_MANIFEST_DIR")
    );
    Packing::read(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}
