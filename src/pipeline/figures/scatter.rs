//! Per-packing scatter figures from a survey table (Figs. 4 and 13): one panel per pair of
//! columns, one point per packing with its family's symbol.

use super::style;
use crate::pipeline::stage::Context;
use crate::pipeline::survey::{self, PackingRow};
use crate::plot::{self, err, Figure};
use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::PathBuf;

/// One panel: a caption, axis descriptions, the two columns, whether to draw y = x, and the
/// legend's corner.
pub struct Panel {
    pub caption: &'static str,
    pub x_desc: &'static str,
    pub y_desc: &'static str,
    pub x: fn(&PackingRow) -> f64,
    pub y: fn(&PackingRow) -> f64,
    pub diagonal: bool,
    /// Where the legend goes (a corner the points leave free).
    pub legend: SeriesLabelPosition,
}

/// Panels side by side under one title (the figure's name; the scale is appended).
pub struct Scatter {
    pub title: &'static str,
    pub rows: Vec<PackingRow>,
    pub panels: Vec<Panel>,
}

/// The plot step of a scatter stage: reads the survey table `name`, draws `figures/<name>`.
pub fn plot_table(
    ctx: &Context,
    name: &str,
    title: &'static str,
    panels: Vec<Panel>,
) -> Result<Vec<PathBuf>> {
    let rows = survey::read_table(ctx, name)?;
    ctx.draw(
        name,
        &Scatter {
            title,
            rows,
            panels,
        },
    )
}

/// Axis range covering `values` from 0 (order parameters are non-negative up to rounding), with
/// a 5% margin.
fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((0.0f64, 0.1f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

impl Figure for Scatter {
    fn size(&self) -> (u32, u32) {
        (700 * self.panels.len() as u32 + 100, 650)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let title = format!("{} ({})", self.title, style::scale_note(&self.rows));
        let root = root.titled(&title, plot::text(20)).map_err(err)?;
        let areas = root.split_evenly((1, self.panels.len()));
        for (area, p) in areas.iter().zip(&self.panels) {
            let xr = range(self.rows.iter().map(p.x));
            let yr = range(self.rows.iter().map(p.y));
            let mut chart = ChartBuilder::on(area)
                .caption(p.caption, plot::text(18))
                .margin(15)
                .x_label_area_size(50)
                .y_label_area_size(60)
                .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
                .map_err(err)?;
            style::axes(&mut chart, p.x_desc, p.y_desc)?;
            if p.diagonal {
                let hi = xr.1.min(yr.1);
                style::dashed(&mut chart, vec![(0.0, 0.0), (hi, hi)], BLACK, 6)?;
            }
            style::draw_families(
                &mut chart,
                &self.rows,
                |r| Some(r.family()),
                |r| ((p.x)(r), (p.y)(r)),
                style::MARKER_SIZE,
            )?;
            plot::legend(&mut chart, p.legend.clone(), 13)?;
        }
        Ok(())
    }
}
