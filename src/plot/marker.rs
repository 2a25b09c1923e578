//! Point markers in the style of the paper's figures: squares, circles, triangles, diamonds,
//! pentagons and asterisks, filled or open, optionally "with lines" (a cross inside, the paper's
//! symbol for the p ≠ 1 superellipsoid families).

use plotters::element::{ComposedElement, EmptyElement, PathElement, Polygon};
type BackendCoord = (i32, i32);
use plotters::prelude::*;

/// The outline of a marker.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Glyph {
    Square,
    Circle,
    TriangleUp,
    TriangleDown,
    Diamond,
    Pentagon,
    Asterisk,
}

/// A marker: glyph, filled or open, with or without an inner cross.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Marker {
    pub glyph: Glyph,
    pub filled: bool,
    pub cross: bool,
}

type Pts = Vec<(i32, i32)>;

/// The element type of a marker (a filled polygon, its outline and inner strokes).
pub type MarkerElement<C, DB> = ComposedElement<
    C,
    DB,
    Polygon<BackendCoord>,
    ComposedElement<BackendCoord, DB, PathElement<BackendCoord>, PathElement<BackendCoord>>,
>;

impl Marker {
    pub const fn new(glyph: Glyph, filled: bool, cross: bool) -> Marker {
        Marker {
            glyph,
            filled,
            cross,
        }
    }

    /// Outline vertices (closed polygon) for radius `r` pixels, and for the asterisk its strokes.
    fn outline(&self, r: f64) -> Pts {
        let poly = |k: usize, phase: f64, scale: f64| -> Pts {
            (0..k)
                .map(|i| {
                    let t = phase + std::f64::consts::TAU * i as f64 / k as f64;
                    (
                        (scale * r * t.cos()).round() as i32,
                        (-scale * r * t.sin()).round() as i32,
                    )
                })
                .collect()
        };
        use std::f64::consts::FRAC_PI_2;
        match self.glyph {
            Glyph::Square => poly(4, FRAC_PI_2 / 2.0, 1.15),
            Glyph::Circle => poly(20, 0.0, 1.0),
            Glyph::TriangleUp => poly(3, FRAC_PI_2, 1.25),
            Glyph::TriangleDown => poly(3, -FRAC_PI_2, 1.25),
            Glyph::Diamond => poly(4, 0.0, 1.25),
            Glyph::Pentagon => poly(5, FRAC_PI_2, 1.15),
            Glyph::Asterisk => Vec::new(),
        }
    }

    /// The marker as one drawable element at `at` (data or backend coordinates), radius `r`
    /// pixels.
    pub fn element<C, DB: DrawingBackend>(
        &self,
        at: C,
        r: f64,
        color: RGBColor,
    ) -> MarkerElement<C, DB> {
        let pts = self.outline(r);
        let fill: Pts = if self.filled && !pts.is_empty() {
            pts.clone()
        } else {
            vec![(0, 0)]
        };
        let fill_style = if self.filled {
            color.filled()
        } else {
            TRANSPARENT.filled()
        };
        let mut edge = pts.clone();
        if let Some(&first) = pts.first() {
            edge.push(first);
        }
        let d = (0.7 * r).round() as i32;
        let inner: Pts = match (self.glyph, self.cross) {
            (Glyph::Asterisk, _) => {
                let (a, b) = (r.round() as i32, (0.7 * r).round() as i32);
                vec![
                    (-a, 0),
                    (a, 0),
                    (0, 0),
                    (0, -a),
                    (0, a),
                    (0, 0),
                    (-b, -b),
                    (b, b),
                    (0, 0),
                    (-b, b),
                    (b, -b),
                ]
            }
            (_, true) => vec![(-d, 0), (d, 0), (0, 0), (0, -d), (0, d)],
            _ => Vec::new(),
        };
        let stroke = ShapeStyle {
            color: color.to_rgba(),
            filled: false,
            stroke_width: 2,
        };
        EmptyElement::at(at)
            + Polygon::new(fill, fill_style)
            + PathElement::new(edge, stroke)
            + PathElement::new(inner, stroke)
    }
}
