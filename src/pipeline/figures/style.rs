//! What the figures share: the paper's symbol for each shape family (its Fig. 4 legend), error
//! bars over seeds, and the line saying which scale made a figure.

use crate::pipeline::catalogue::Family;
use crate::pipeline::survey::{self, PackingRow, ShapeMean};
use crate::plot::{self, err, Glyph, Marker};
use anyhow::Result;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// Marker radius in pixels.
pub const MARKER_SIZE: f64 = 6.0;

/// The paper's symbol for a family (Fig. 4): filled squares, circles and up-triangles for the
/// oblate, prolate and self-dual ellipsoids, open down-triangles for general ellipsoids, open
/// diamonds for superballs, asterisks for nearly spherical shapes, and symbols "with lines" for
/// the p = 0.75, 0.85, 1.5 and 2 superellipsoids.
pub fn marker(f: Family) -> (Marker, RGBColor) {
    use Glyph::*;
    let m = Marker::new;
    match f {
        Family::Sphere => (m(Circle, true, false), plot::color(6)),
        Family::Oblate => (m(Square, true, false), plot::color(0)),
        Family::Prolate => (m(Circle, true, false), plot::color(1)),
        Family::SelfDual => (m(TriangleUp, true, false), plot::color(2)),
        Family::GeneralEllipsoid => (m(TriangleDown, false, false), plot::color(3)),
        Family::Superball => (m(Diamond, false, false), plot::color(4)),
        Family::NearSphere => (m(Asterisk, false, false), plot::color(5)),
        Family::P075 => (m(Square, false, true), plot::color(1)),
        Family::P085 => (m(Circle, false, true), plot::color(0)),
        Family::P15 => (m(TriangleUp, false, true), plot::color(2)),
        Family::P20 => (m(Pentagon, false, true), plot::color(3)),
    }
}

/// "scale quick: N = 128, 2 seed(s) per shape, Protocol 1" from the rows behind a figure.
pub fn scale_note(rows: &[PackingRow]) -> String {
    format!(
        "scale {}: N = {}, {} seed(s) per shape, Protocol 1",
        rows[0].scale,
        rows[0].n,
        survey::seeds_per_shape(rows)
    )
}

/// The axes of a linear chart in the shared style: tick labels, axis descriptions, no minor
/// grid.
pub fn axes<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    x_desc: &str,
    y_desc: &str,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(plot::text(16))
        .axis_desc_style(plot::text(18))
        .light_line_style(WHITE)
        .draw()
        .map_err(err)
}

/// Draws `items` at `at` with the symbol of their family (`None`: not drawn), one series and one
/// legend entry per family present, in the order of [`Family::ALL`].
pub fn draw_families<'a, DB, CT, T>(
    chart: &mut ChartContext<'a, DB, CT>,
    items: &[T],
    family: impl Fn(&T) -> Option<Family>,
    at: impl Fn(&T) -> (f64, f64),
    radius: f64,
) -> Result<()>
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
    CT: plotters::coord::CoordTranslate<From = (f64, f64)>,
{
    for fam in Family::ALL {
        let pts: Vec<&T> = items.iter().filter(|t| family(t) == Some(fam)).collect();
        if pts.is_empty() {
            continue;
        }
        let (mk, col) = marker(fam);
        chart
            .draw_series(pts.iter().map(|t| mk.element(at(t), radius, col)))
            .map_err(err)?
            .label(fam.label())
            .legend(move |(px, py)| mk.element((px + 10, py), radius, col));
    }
    Ok(())
}

/// Draws each shape's mean ± standard deviation over seeds (`y` picks φ or z) at `x`, with the
/// family's symbol (error bars first, markers over them); one legend entry per family present.
pub fn draw_means<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    means: &[ShapeMean],
    x: impl Fn(&ShapeMean) -> f64,
    y: impl Fn(&ShapeMean) -> (f64, f64),
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    chart
        .draw_series(means.iter().filter(|m| m.seeds > 1).map(|m| {
            let (v, s) = y(m);
            error_bar(x(m), v - s, v + s, marker(m.family).1)
        }))
        .map_err(err)?;
    draw_families(
        chart,
        means,
        |m| Some(m.family),
        |m| (x(m), y(m).0),
        MARKER_SIZE,
    )
}

/// A vertical error bar from `lo` to `hi` at `x` (a plain line: no centre mark under the
/// marker drawn over it).
pub fn error_bar(x: f64, lo: f64, hi: f64, color: RGBColor) -> PathElement<(f64, f64)> {
    PathElement::new(vec![(x, lo), (x, hi)], color.stroke_width(1))
}

/// A dashed line through `points` (data coordinates).
pub fn dashed<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    points: Vec<(f64, f64)>,
    color: RGBColor,
    dash: u32,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    chart
        .draw_series(DashedLineSeries::new(
            points,
            dash,
            dash,
            color.stroke_width(2),
        ))
        .map_err(err)?;
    Ok(())
}
