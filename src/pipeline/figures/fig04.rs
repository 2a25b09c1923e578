//! Fig. 4(a): global nematic S2 against cubatic C4 for every Protocol 1 packing, and (the
//! paper's inset) S2 against the reduced aspect ratio β. C4 is the standard normalised cubatic
//! form (physics.md; the paper's literal wording is the `c4_literal` column).
//!
//! Panels (b) and (c) are renderings (`figures/fig4_panels.png`, table `fig4_panels.csv`): the
//! p = 0.75, w = 0.3 superellipsoid (0.75, 0.3, 1) coloured by local nematic order and the p = 2
//! superball coloured by local cubatic order, each the packing of highest global S2 (resp. C4)
//! among the scale's seeds, as the paper shows examples "with elevated values".

use super::gallery::{self, PanelRow};
use super::scatter::{self, Panel};
use crate::io::Packing;
use crate::pipeline::catalogue::{self, Entry};
use crate::pipeline::stage::{Computed, Context, Stage};
use crate::pipeline::survey;
use crate::render::ColorKey;
use anyhow::Result;
use plotters::prelude::SeriesLabelPosition;
use std::path::PathBuf;

pub fn stage() -> Stage {
    Stage {
        name: "fig4",
        title: "orientational order S2 and C4 of Protocol 1 packings",
        seed: survey::SEED,
        compute,
        plot,
    }
}

/// Panels (b) and (c): the shape, the colouring and the order parameter that picks the seed.
fn panels() -> [(&'static str, Entry, ColorKey); 2] {
    [
        ("b", Entry::new(0.75, 0.3, 1.0), ColorKey::LocalS2),
        ("c", Entry::new(2.0, 1.0, 1.0), ColorKey::LocalC4),
    ]
}

fn compute(ctx: &Context) -> Result<Computed> {
    let mut done = survey::compute_table(ctx, "fig4", &catalogue::at(ctx.scale))?;
    let entries: Vec<Entry> = panels().iter().map(|p| p.1).collect();
    let reqs = survey::requests(ctx, &entries)?;
    let seeds = ctx.scale.seeds() as usize;
    let more = survey::measure_table(ctx, "fig4_panels", &reqs, |packings| {
        let mut kept = Vec::new();
        for (k, (panel, e, color)) in panels().into_iter().enumerate() {
            let nematic = color == ColorKey::LocalS2;
            let caption = if nematic {
                format!("p = {}, w = {}: local nematic order", e.p, e.w1)
            } else {
                format!("superballs p = {}: local cubatic order", e.p)
            };
            let order = |r: &PanelRow| if nematic { r.s2 } else { r.c4 };
            let mut best: Option<(PanelRow, &Packing)> = None;
            for p in packings[k * seeds..(k + 1) * seeds].iter().flatten() {
                let row = PanelRow::new(ctx, "fig4_panels", panel, &e, p, color, caption.clone())?;
                if best.as_ref().is_none_or(|(b, _)| order(&row) > order(b)) {
                    best = Some((row, p));
                }
            }
            kept.extend(best);
        }
        gallery::keep(ctx, kept)
    })?;
    done.tables.extend(more.tables);
    Ok(done)
}

fn plot(ctx: &Context) -> Result<Vec<PathBuf>> {
    let mut figs = plot_scatter(ctx)?;
    let rows: Vec<PanelRow> = ctx.read("fig4_panels")?;
    let title = match rows.first() {
        Some(r) => format!(
            "Fig. 4(b, c): Protocol 1 packings (scale {}, N = {}), local order",
            r.scale, r.n
        ),
        None => "Fig. 4(b, c)".into(),
    };
    figs.push(gallery::draw(ctx, "fig4_panels", &title, 2, 700, |r| {
        format!(
            "seed {}: global S2 = {:.2}, C4 = {:.2}, φ_J = {:.3}",
            r.seed, r.s2, r.c4, r.phi
        )
    })?);
    Ok(figs)
}

fn plot_scatter(ctx: &Context) -> Result<Vec<PathBuf>> {
    scatter::plot_table(
        ctx,
        "fig4",
        "Fig. 4(a): nematic S2 and cubatic C4",
        vec![
            Panel {
                caption: "(a) S2 vs C4",
                x_desc: "cubatic C4",
                y_desc: "nematic S2",
                x: |r| r.c4,
                y: |r| r.s2,
                diagonal: false,
                legend: SeriesLabelPosition::UpperRight,
            },
            Panel {
                caption: "(a, inset) S2 vs β",
                x_desc: "reduced aspect ratio β",
                y_desc: "nematic S2",
                x: |r| r.beta,
                y: |r| r.s2,
                diagonal: false,
                legend: SeriesLabelPosition::UpperRight,
            },
        ],
    )
}
