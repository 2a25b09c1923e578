//! Fig. 13 (Appendix B): global against local order for every Protocol 1 packing, (a) nematic
//! S2 against the mean local S2^loc (eq. 11), (b) cubatic C4 against the mean local C4^loc
//! (eq. 12, standard form), local values over the particles in contact. Dashed in (b): y = x.

use super::scatter::{self, Panel};
use crate::pipeline::catalogue;
use crate::pipeline::stage::{Computed, Context, Stage};
use crate::pipeline::survey;
use anyhow::Result;
use plotters::prelude::SeriesLabelPosition;
use std::path::PathBuf;

pub fn stage() -> Stage {
    Stage {
        name: "fig13",
        title: "global versus local orientational order (Appendix B)",
        seed: survey::SEED,
        compute,
        plot,
    }
}

fn compute(ctx: &Context) -> Result<Computed> {
    survey::compute_table(ctx, "fig13", &catalogue::at(ctx.scale))
}

fn plot(ctx: &Context) -> Result<Vec<PathBuf>> {
    scatter::plot_table(
        ctx,
        "fig13",
        "Fig. 13: global vs local order",
        vec![
            Panel {
                caption: "(a) S2 vs S2_loc",
                x_desc: "local nematic S2_loc (mean)",
                y_desc: "global nematic S2",
                x: |r| r.s2_local,
                y: |r| r.s2,
                // the local S2 of ~z neighbours sits on a high small-sample baseline (~0.3)
                diagonal: false,
                legend: SeriesLabelPosition::UpperLeft,
            },
            Panel {
                caption: "(b) C4 vs C4_loc",
                x_desc: "local cubatic C4_loc (mean)",
                y_desc: "global cubatic C4",
                x: |r| r.c4_local,
                y: |r| r.c4,
                diagonal: true,
                legend: SeriesLabelPosition::UpperLeft,
            },
        ],
    )
}
