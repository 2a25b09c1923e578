//! Published values (`data/reference/literature.csv`, compiled in): the rows the figures draw
//! and the tests compare against, each with its source. Beside them, an independent run of
//! Protocol 1 for spheres in LAMMPS (`data/reference/lammps_spheres.csv`).

use anyhow::{Context, Result};
use serde::Deserialize;

/// The table, as shipped.
pub const CSV: &str = include_str!("../../data/reference/literature.csv");

/// One row of `literature.csv`.
#[derive(Clone, Debug, Deserialize)]
pub struct LiteratureRow {
    pub source: String,
    pub shape: String,
    pub params: String,
    pub quantity: String,
    pub value: String,
    pub tolerance_or_status: String,
    pub note: String,
}

impl LiteratureRow {
    /// The value as a number, or the middle and half-width of a range `a-b`.
    pub fn number(&self) -> Option<(f64, f64)> {
        if let Ok(x) = self.value.trim().parse::<f64>() {
            return Some((x, 0.0));
        }
        let (a, b) = self.value.split_once('-')?;
        let (a, b) = (a.trim().parse::<f64>().ok()?, b.trim().parse::<f64>().ok()?);
        Some((0.5 * (a + b), 0.5 * (b - a).abs()))
    }

    /// The first author, e.g. "Donev".
    pub fn author(&self) -> &str {
        self.source.split([' ', ',']).next().unwrap_or(&self.source)
    }
}

/// All rows.
pub fn rows() -> Result<Vec<LiteratureRow>> {
    parse(CSV, "literature.csv")
}

/// Protocol 1 for monodisperse spheres (N = 400, seeds 1–30; N = 1600, seeds 1–4), run in LAMMPS by
/// `tests/crosscheck/lammps_spheres.py` (its own random start, CG minimiser and bisection;
/// LAMMPS 2025.7.22 from PyPI), compiled in.
pub const LAMMPS_SPHERES_CSV: &str = include_str!("../../data/reference/lammps_spheres.csv");

/// One packing of the LAMMPS cross-check: its φ_J, U/N, final force two-norm, contacts and
/// rattlers (fewer than 4 contacts, removed iteratively), the excess N_c − (3N′ − 2), the force
/// balance ⟨|Σ_j f_ij|⟩/⟨|f_ij|⟩, the minimisations it took and its wall time.
#[derive(Clone, Debug, Deserialize)]
pub struct LammpsSphere {
    pub seed: u64,
    pub n: usize,
    pub phi: f64,
    pub u_per_particle: f64,
    pub fnorm: f64,
    pub n_contacts: usize,
    pub n_rattlers: usize,
    pub excess: i64,
    pub force_balance: f64,
    pub minimisations: usize,
    pub wall_s: f64,
}

/// The LAMMPS cross-check's packings.
pub fn lammps_spheres() -> Result<Vec<LammpsSphere>> {
    parse(LAMMPS_SPHERES_CSV, "lammps_spheres.csv")
}

fn parse<T: serde::de::DeserializeOwned>(text: &str, name: &str) -> Result<Vec<T>> {
    let mut r = csv::Reader::from_reader(text.as_bytes());
    r.deserialize()
        .enumerate()
        .map(|(k, row)| row.with_context(|| format!("{name} row {}", k + 1)))
        .collect()
}

#[cfg(test)]
mod tests {
    #[test]
    fn parses() {
        let rows = super::rows().unwrap();
        assert!(rows.len() > 20);
        let b = rows.iter().find(|r| r.author() == "Baranau").unwrap();
        let (m, h) = b.number().unwrap();
        assert!(
            (m - 0.635).abs() < 1e-12 && (h - 0.001).abs() < 1e-12,
            "{m} {h}"
        );
    }
}
