//! Fig. 2: one Protocol 1 packing of each of the caption's nine shapes, rendered: (a) oblate
//! (1, 0.3, 1), (b) prolate (1, 1, 3), (c) self-dual (1, 0.8, 1.25), (d) general ellipsoid
//! (1, 0.6, 2.36), (e) superball (2, 1, 1), (f) (0.75, 0.4, 1), (g) (0.85, 0.7, 2),
//! (h) (1.5, 0.5, 1.5), (i) (2, 1, 1.5). The packings are the survey's (seed [`survey::SEED`],
//! the scale's N), so they come from the cache when Figs. 3–6 made them.

use super::gallery::{self, PanelRow};
use crate::pipeline::catalogue::Entry;
use crate::pipeline::stage::{Computed, Context, Stage};
use crate::pipeline::survey;
use crate::protocol::params::JamParams;
use crate::render::ColorKey;
use anyhow::Result;
use std::path::PathBuf;

pub fn stage() -> Stage {
    Stage {
        name: "fig2",
        title: "renderings of Protocol 1 packings of nine shapes",
        seed: survey::SEED,
        compute,
        plot,
    }
}

/// The caption's shapes, panel by panel, with their names.
pub fn panels() -> [(&'static str, Entry, &'static str); 9] {
    [
        ("a", Entry::new(1.0, 0.3, 1.0), "oblate ellipsoid"),
        ("b", Entry::new(1.0, 1.0, 3.0), "prolate ellipsoid"),
        ("c", Entry::new(1.0, 0.8, 1.25), "self-dual ellipsoid"),
        ("d", Entry::new(1.0, 0.6, 2.36), "general ellipsoid"),
        ("e", Entry::new(2.0, 1.0, 1.0), "superball"),
        ("f", Entry::new(0.75, 0.4, 1.0), "superellipsoid"),
        ("g", Entry::new(0.85, 0.7, 2.0), "superellipsoid"),
        ("h", Entry::new(1.5, 0.5, 1.5), "superellipsoid"),
        ("i", Entry::new(2.0, 1.0, 1.5), "superellipsoid"),
    ]
}

fn compute(ctx: &Context) -> Result<Computed> {
    let entries: Vec<Entry> = panels().iter().map(|p| p.1).collect();
    let reqs = survey::requests_with(ctx, &entries, 1, JamParams::for_shape)?;
    survey::measure_table(ctx, "fig2", &reqs, |packings| {
        let mut kept = Vec::new();
        for ((panel, e, name), p) in panels().iter().zip(packings) {
            if let Some(p) = p {
                let caption = format!("{name} {}", e.name());
                let row = PanelRow::new(ctx, "fig2", panel, e, p, ColorKey::Orientation, caption)?;
                kept.push((row, p));
            }
        }
        gallery::keep(ctx, kept)
    })
}

fn plot(ctx: &Context) -> Result<Vec<PathBuf>> {
    let rows: Vec<PanelRow> = ctx.read("fig2")?;
    let title = match rows.first() {
        Some(r) => format!(
            "Fig. 2: Protocol 1 packings (scale {}, N = {}, seed {}), coloured by the orientation \
             of the nematic axis",
            r.scale, r.n, r.seed
        ),
        None => "Fig. 2".into(),
    };
    let png = gallery::draw(ctx, "fig2", &title, 3, 600, |r| {
        format!("φ_J = {:.3}, z_J = {:.2}", r.phi, r.z)
    })?;
    Ok(vec![png])
}
