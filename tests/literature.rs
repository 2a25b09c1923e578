//! φ_J and z_J against the published values (`data/reference/literature.csv`), each with a
//! tolerance for N and seed scatter.
//!
//! - Computed here: monodisperse spheres at the paper's N = 400, also against an independent run
//!   of the protocol in LAMMPS (`data/reference/lammps_spheres.csv`).
//! - On the committed survey tables (`data/fig3.csv`, `data/fig5.csv`, quick scale: N = 128,
//!   2 seeds): the spheroid and superball statements of Donev et al. and Jiao et al. and the
//!   seed paper's claims. The snapshot tests (tests/pipeline.rs) tie these tables to the engine.

use superjam::geometry::Shape;
use superjam::pipeline::literature;
use superjam::pipeline::survey::{self, PackingRow};
use superjam::protocol::params::JamParams;
use superjam::protocol::run::{pack, PackRequest};

/// Spheres at the paper's N = 400, seeds 1–30, against an independent run of the same protocol:
/// LAMMPS (its own random start, CG minimiser and bisection; `tests/crosscheck/lammps_spheres.py`
/// made `data/reference/lammps_spheres.csv`, 30 seeds at N = 400). Every packing of ours is confirmed
/// and exactly isostatic (N_c = 3N′ − 2), and the two means agree within three standard errors
/// of their difference (seed scatter σ ≈ 0.003 per packing, so about ±0.002). The literature's
/// 0.634–0.645 (Baranau & Tallarek, fast compression, 0.634–0.636; Jiao et al. 0.637; Donev et
/// al. ≈ 0.64) is for N ≈ 10⁴; at N = 400 ⟨φ_J⟩ sits lower in both codes (finite size), so the
/// mean is also held to 0.64 ± 0.01 only.
#[test]
fn spheres_at_n400_match_lammps_and_random_close_packing() {
    use rayon::prelude::*;
    let spec = Shape::sphere(1.0).unwrap().spec();
    let ours: Vec<f64> = (1..=30u64)
        .into_par_iter()
        .map(|seed| {
            let p = pack(
                &PackRequest {
                    shape: spec,
                    n: 400,
                    seed,
                    params: JamParams::for_shape(&Shape::try_from(spec).unwrap()),
                    thermal: None,
                },
                |_| {},
            )
            .unwrap();
            let s = p.summary.unwrap();
            assert!(s.confirmed, "seed {seed}");
            assert_eq!(s.n_contacts, 3 * (400 - s.n_rattlers) - 2, "seed {seed}");
            s.phi
        })
        .collect();
    let lammps: Vec<_> = literature::lammps_spheres()
        .unwrap()
        .into_iter()
        .filter(|r| r.n == 400)
        .collect();
    assert_eq!(lammps.len(), 30);
    for r in &lammps {
        // the fixture's packings are the paper's: U_tol < U/N < 2 U_tol, force-balanced
        assert!(r.u_per_particle > 1e-10 && r.u_per_particle < 2e-10);
        assert!(r.force_balance < 1e-4 && r.excess >= 0, "{r:?}");
    }
    let theirs: Vec<f64> = lammps.iter().map(|r| r.phi).collect();
    let ((m1, e1), (m2, e2)) = (mean_and_error(&ours), mean_and_error(&theirs));
    assert!(
        (m1 - m2).abs() < 3.0 * e1.hypot(e2),
        "ours {m1} ± {e1}, LAMMPS {m2} ± {e2}"
    );
    assert!((m1 - 0.64).abs() <= 0.01, "φ_J = {m1} ({ours:?})");
}

/// The mean and its standard error.
fn mean_and_error(x: &[f64]) -> (f64, f64) {
    let (m, sd) = survey::mean_std(x);
    (m, sd / (x.len() as f64).sqrt())
}

fn rows(name: &str) -> Vec<PackingRow> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("data")
        .join(format!("{name}.csv"));
    let rows: Vec<PackingRow> = superjam::io::files::read_csv(&path).unwrap();
    assert!(
        rows.iter()
            .all(|r| r.scale == "quick" || r.scale == "paper"),
        "{name}.csv is not at quick or paper scale"
    );
    rows
}

fn table(name: &str) -> Vec<survey::ShapeMean> {
    survey::by_shape(&rows(name))
}

fn get(t: &[survey::ShapeMean], p: f64, w1: f64, w2: f64) -> &survey::ShapeMean {
    t.iter()
        .find(|m| m.p == p && m.w1 == w1 && m.w2 == w2)
        .unwrap_or_else(|| panic!("({p}, {w1}, {w2}) not in the table"))
}

/// Tolerance for a difference of two 2-seed means at N = 128: seed scatter σ ≈ 0.005 in φ_J
/// gives σ ≈ 0.005 for the difference; 0.01 is two of those.
const DPHI: f64 = 0.01;

/// C4 above which a superball packing counts as cubatically ordered, not maximally random: the
/// isotropic baseline at N = 128 is 0.05 ± 0.01, disordered Protocol 1 packings reach about
/// 0.57 (p = 2) and ordered ones 0.8–0.9 (quick fig3 table).
const ORDERED_C4: f64 = 0.6;

/// Jiao et al.: φ_MRJ of superballs rises away from p = 1 on both sides (slopes 0.229 for
/// p → 1⁺, −0.113 for p → 1⁻), and z plateaus near 8.15 for p ≥ 1.4 (hypostatic, 2 d_f = 12).
/// The plateau is a property of their MRJ (disordered) packings, so z is compared only where
/// ours are disordered: at N = 128 the p = 3 superballs order cubatically (C4 ≈ 0.8–0.9, the
/// rise of C4 with p of Fig. 4), and so may p = 2 ones: over seeds 2019–2026 at N = 128, 4 of 8
/// ended with C4 > 0.6 with the plain L-BFGS and 4 of 8 with the preconditioned one (engine
/// 0.1.0+6c825a58ba84), so both quick seeds of p = 2 are ordered about one time in four. An
/// ordered packing is not an MRJ one. Order is a property of each packing, so each is
/// classified by its own C4 and the disordered ones are compared; p = 1.5 (C4 ≤ 0.5 in every
/// table so far) must have some.
#[test]
fn superballs_follow_jiao_et_al() {
    let all = rows("fig3");
    let t = survey::by_shape(&all);
    let sphere = get(&t, 1.0, 1.0, 1.0).phi.0;
    for p in [0.75, 0.85, 1.25, 1.5, 2.0, 3.0] {
        let m = get(&t, p, 1.0, 1.0);
        // the slope predicts at least +0.017 at p = 0.85 and +0.057 at p = 1.25
        assert!(
            m.phi.0 > sphere + DPHI,
            "p = {p}: {} vs sphere {sphere}",
            m.phi.0
        );
    }
    let mut compared = vec![];
    for p in [1.5, 2.0, 3.0] {
        let z: Vec<f64> = all
            .iter()
            .filter(|r| r.p == p && r.w1 == 1.0 && r.w2 == 1.0 && r.c4 <= ORDERED_C4)
            .map(|r| r.z)
            .collect();
        if z.is_empty() {
            continue;
        }
        let z = z.iter().sum::<f64>() / z.len() as f64;
        // 8.15 at N ≈ 10³; ±0.6 covers N = 128 and one or two seeds (σ_z ≈ 0.2 per seed: 3σ)
        assert!((z - 8.15).abs() < 0.6, "p = {p}: z = {z}");
        compared.push(p);
    }
    assert!(
        compared.starts_with(&[1.5]),
        "disordered p = 1.5 expected, compared {compared:?}"
    );
}

/// Donev et al.: φ_J of spheroids rises linearly from the sphere (a cusp), and z approaches,
/// just below, the isostatic 10 at large aspect ratio.
#[test]
fn spheroids_follow_donev_et_al() {
    let t = table("fig3");
    let sphere = get(&t, 1.0, 1.0, 1.0).phi.0;
    for (w1, w2) in [(1.0, 1.25), (0.8, 1.0)] {
        let m = get(&t, 1.0, w1, w2);
        assert!(
            m.phi.0 > sphere + 2.0 * DPHI,
            "({w1}, {w2}): {} vs {sphere}",
            m.phi.0
        );
    }
    for (w1, w2) in [(1.0, 3.0), (0.35, 1.0)] {
        let z = get(&t, 1.0, w1, w2).z.0;
        assert!((9.0..=10.0).contains(&z), "({w1}, {w2}): z = {z}");
    }
}

/// The seed paper: φ_J peaks at 0.70–0.74 near 𝒜 ≈ 0.05 (here: the largest φ_J among shapes
/// with 0.02 < 𝒜 < 0.08, with DPHI for N = 128), and no packing exceeds z_iso = 2 d_f. The
/// peak is that of the paper's disordered packings (Protocol 1: S2 and C4 below 0.1–0.2), so
/// packings that ordered cubatically (C4 > ORDERED_C4: p = 2 superballs in about half of the
/// seeds at N = 128, see `superballs_follow_jiao_et_al`) are left out of it.
#[test]
fn survey_matches_the_seed_paper() {
    let t = table("fig5");
    let disordered: Vec<PackingRow> = rows("fig5")
        .into_iter()
        .filter(|r| r.c4 <= ORDERED_C4)
        .collect();
    let peak = survey::by_shape(&disordered)
        .iter()
        .filter(|m| m.asphericity > 0.02 && m.asphericity < 0.08)
        .map(|m| m.phi.0)
        .fold(0.0, f64::max);
    assert!(
        (0.70 - DPHI..=0.74 + DPHI).contains(&peak),
        "peak φ_J {peak}"
    );
    for m in &t {
        assert!(
            m.z.0 <= 2.0 * m.dof as f64 + 1e-9,
            "({}, {}, {}): z = {} > {}",
            m.p,
            m.w1,
            m.w2,
            m.z.0,
            2 * m.dof
        );
    }
}
