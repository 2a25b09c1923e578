//! Fig. 6: the coordination number at jamming onset z_J versus 𝒜 for (a) spheroids (z_iso = 10)
//! and (b) every other shape (z_iso = 12), Protocol 1. Dashed: z_iso; dotted: 𝒜 = 0.05, above
//! which z_J of spheroids plateaus.

use super::style;
use crate::pipeline::catalogue;
use crate::pipeline::stage::{Computed, Context, Stage};
use crate::pipeline::survey::{self, PackingRow, ShapeMean};
use crate::plot::{self, err, Figure};
use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::PathBuf;

pub fn stage() -> Stage {
    Stage {
        name: "fig6",
        title: "z_J versus asphericity A (Protocol 1)",
        seed: survey::SEED,
        compute,
        plot,
    }
}

fn compute(ctx: &Context) -> Result<Computed> {
    survey::compute_table(ctx, "fig6", &catalogue::at(ctx.scale))
}

fn plot(ctx: &Context) -> Result<Vec<PathBuf>> {
    let rows = survey::read_table(ctx, "fig6")?;
    ctx.draw("fig6", &Fig6 { rows })
}

struct Fig6 {
    rows: Vec<PackingRow>,
}

impl Figure for Fig6 {
    fn size(&self) -> (u32, u32) {
        (1500, 650)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let means = survey::by_shape(&self.rows);
        let a_max = means.iter().map(|m| m.asphericity).fold(0.1, f64::max) * 1.05;
        let title = format!(
            "Fig. 6: z_J vs asphericity ({})",
            style::scale_note(&self.rows)
        );
        let root = root.titled(&title, plot::text(20)).map_err(err)?;
        let panels = root.split_evenly((1, 2));
        let spheroids: Vec<ShapeMean> = means
            .iter()
            .filter(|m| m.family.is_spheroidal())
            .cloned()
            .collect();
        let others: Vec<ShapeMean> = means
            .iter()
            .filter(|m| !m.family.is_spheroidal())
            .cloned()
            .collect();
        for (area, set, z_iso, name) in [
            (&panels[0], spheroids, 10.0, "(a) spheroids"),
            (&panels[1], others, 12.0, "(b) all other shapes"),
        ] {
            let mut chart = ChartBuilder::on(area)
                .caption(name, plot::text(18))
                .margin(15)
                .x_label_area_size(50)
                .y_label_area_size(60)
                .build_cartesian_2d(0.0..a_max, 5.5..12.8)
                .map_err(err)?;
            style::axes(&mut chart, "asphericity A", "z_J")?;
            style::dashed(&mut chart, vec![(0.0, z_iso), (a_max, z_iso)], BLACK, 8)?;
            style::dashed(&mut chart, vec![(0.05, 5.5), (0.05, 12.8)], BLACK, 3)?;
            style::draw_means(&mut chart, &set, |m| m.asphericity, |m| m.z)?;
            plot::legend(&mut chart, SeriesLabelPosition::LowerRight, 14)?;
        }
        Ok(())
    }
}
