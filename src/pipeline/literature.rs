//! Published values (`data/reference/literature.csv`, compiled in): the rows the figures draw
//! and the tests compare against, each with its source.

use anyhow::{Context, Result};
use serde::Deserialize;

/// The table, as shipped.
pub const CSV: &str = include_str!("../../data/reference/literature.csv");

/// One row of `literature.csv`.
#[derive(Clone, Debug, Deserialize)]
pub struct Row {
    pub source: String,
    pub shape: String,
    pub params: String,
    pub quantity: String,
    pub value: String,
    pub tolerance_or_status: String,
    pub note: String,
}

impl Row {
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
pub fn rows() -> Result<Vec<Row>> {
    let mut r = csv::Reader::from_reader(CSV.as_bytes());
    r.deserialize()
        .enumerate()
        .map(|(k, row)| row.with_context(|| format!("literature.csv row {}", k + 1)))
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
