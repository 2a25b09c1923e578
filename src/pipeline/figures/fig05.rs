//! Fig. 5: the packing fraction at jamming onset φ_J versus the asphericity A for the shapes of
//! Fig. 4 (Protocol 1). The vertical dashed line marks 𝒜_c ≈ 0.05, near the peak of φ_J(𝒜).

use super::style;
use crate::pipeline::catalogue;
use crate::pipeline::stage::{Computed, Context, Stage};
use crate::pipeline::survey::{self, PackingRow};
use crate::plot::{self, err, Figure};
use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::PathBuf;

/// 𝒜_c of the paper: the asphericity near the peak of φ_J(𝒜).
pub const A_C: f64 = 0.05;

pub fn stage() -> Stage {
    Stage {
        name: "fig5",
        title: "φ_J versus asphericity A (Protocol 1)",
        seed: survey::SEED,
        compute,
        plot,
    }
}

fn compute(ctx: &Context) -> Result<Computed> {
    survey::compute_table(ctx, "fig5", &catalogue::at(ctx.scale))
}

fn plot(ctx: &Context) -> Result<Vec<PathBuf>> {
    let rows = survey::read_table(ctx, "fig5")?;
    ctx.draw("fig5", &Fig5 { rows })
}

struct Fig5 {
    rows: Vec<PackingRow>,
}

impl Figure for Fig5 {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let means = survey::by_shape(&self.rows);
        let a_max = means.iter().map(|m| m.asphericity).fold(0.1, f64::max);
        let (lo, hi) = means.iter().fold((0.62f64, 0.72f64), |(lo, hi), m| {
            (lo.min(m.phi.0 - m.phi.1), hi.max(m.phi.0 + m.phi.1))
        });
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "Fig. 5: φ_J vs asphericity ({})",
                    style::scale_note(&self.rows)
                ),
                plot::text(20),
            )
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..a_max * 1.05, (lo - 0.01)..(hi + 0.01))
            .map_err(err)?;
        style::axes(&mut chart, "asphericity A", "φ_J")?;
        let y = (lo - 0.01, hi + 0.01);
        style::dashed(&mut chart, vec![(A_C, y.0), (A_C, y.1)], BLACK, 8)?;
        style::draw_means(&mut chart, &means, |m| m.asphericity, |m| m.phi)?;
        plot::legend(&mut chart, SeriesLabelPosition::UpperRight, 14)?;
        Ok(())
    }
}
