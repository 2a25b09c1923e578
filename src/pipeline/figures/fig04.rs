//! Fig. 4(a): global nematic S2 against cubatic C4 for every Protocol 1 packing, and (the
//! paper's inset) S2 against the reduced aspect ratio β. C4 is the standard normalised cubatic
//! form (physics.md; the paper's literal wording is the `c4_literal` column). Panels (b) and (c)
//! of the paper are renderings of single packings (export one with `superjam pack --format xyz`
//! and open it in OVITO); they are not drawn here.

use super::scatter::{self, Panel};
use crate::pipeline::catalogue;
use crate::pipeline::stage::{Computed, Context, Stage};
use crate::pipeline::survey;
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

fn compute(ctx: &Context) -> Result<Computed> {
    survey::compute_table(ctx, "fig4", &catalogue::at(ctx.scale))
}

fn plot(ctx: &Context) -> Result<Vec<PathBuf>> {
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
