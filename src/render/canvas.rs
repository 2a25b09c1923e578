//! An RGB picture: pixels, pasting one picture into another, text and colour bars (drawn with
//! plotters in the bundled font), and atomic PNG writing.

use anyhow::{Context, Result};
use plotters::prelude::*;
use plotters::style::colors::colormaps::{ColorMap, ViridisRGB};
use std::path::Path;

/// An 8-bit RGB picture, row-major from the top left.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Canvas {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

/// The colour scale for per-particle values (viridis: perceptually uniform, readable in grey and
/// by colour-blind readers); `x` in [0, 1], clamped.
pub fn colormap(x: f64) -> [f64; 3] {
    let c = ViridisRGB.get_color_normalized(x.clamp(0.0, 1.0), 0.0, 1.0);
    [c.0, c.1, c.2].map(|v| v as f64 / 255.0)
}

impl Canvas {
    /// A canvas filled with `fill`.
    pub fn new(width: u32, height: u32, fill: [u8; 3]) -> Canvas {
        let mut rgb = Vec::with_capacity(3 * width as usize * height as usize);
        for _ in 0..width as usize * height as usize {
            rgb.extend_from_slice(&fill);
        }
        Canvas { width, height, rgb }
    }

    #[inline]
    pub fn set(&mut self, x: u32, y: u32, c: [u8; 3]) {
        let i = 3 * (y as usize * self.width as usize + x as usize);
        self.rgb[i..i + 3].copy_from_slice(&c);
    }

    pub fn get(&self, x: u32, y: u32) -> [u8; 3] {
        let i = 3 * (y as usize * self.width as usize + x as usize);
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    /// Pastes `src` with its top left at (x, y), cropped to this canvas.
    pub fn paste(&mut self, src: &Canvas, x: u32, y: u32) {
        for sy in 0..src.height {
            let ty = y + sy;
            if ty >= self.height {
                break;
            }
            for sx in 0..src.width.min(self.width.saturating_sub(x)) {
                self.set(x + sx, ty, src.get(sx, sy));
            }
        }
    }

    /// Draws on the canvas with plotters (text, lines), in the bundled font.
    pub fn draw(
        &mut self,
        f: impl FnOnce(&DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>) -> Result<()>,
    ) -> Result<()> {
        crate::plot::ensure_font();
        let (w, h) = (self.width, self.height);
        let root = BitMapBackend::with_buffer(&mut self.rgb, (w, h)).into_drawing_area();
        f(&root)?;
        root.present().map_err(crate::plot::err)?;
        Ok(())
    }

    /// Text with its top left at (x, y), `size` pixels high.
    pub fn text(&mut self, s: &str, x: i32, y: i32, size: u32) -> Result<()> {
        self.draw(|root| {
            root.draw_text(s, &crate::plot::text(size), (x, y))
                .map_err(crate::plot::err)
        })
    }

    /// A vertical colour bar in the strip right of column `x0`: the colour scale from `range.0`
    /// (bottom) to `range.1` (top), five ticks, and `label` above it.
    pub fn colorbar(&mut self, x0: u32, range: (f64, f64), label: &str) {
        let (w, h) = (self.width, self.height);
        let strip = w.saturating_sub(x0);
        let bar_w = (strip / 4).max(4);
        let bx = x0 + strip / 8;
        let top = h / 8;
        let bottom = h - h / 8;
        for y in top..bottom {
            let f = (bottom - 1 - y) as f64 / (bottom - 1 - top).max(1) as f64;
            let c = colormap(f).map(|v| (v * 255.0).round() as u8);
            for x in bx..(bx + bar_w).min(w) {
                self.set(x, y, c);
            }
        }
        let size = (h / 45).clamp(10, 28);
        let fmt = |v: f64| {
            if (v - v.round()).abs() < 1e-9 {
                format!("{v:.0}")
            } else {
                format!("{v:.2}")
            }
        };
        // Drawing text cannot fail on an in-memory buffer with the bundled font; a failure would
        // only lose the labels, never the picture, so it is ignored.
        let _ = self.draw(|root| {
            let style = crate::plot::text(size);
            for k in 0..=4 {
                let f = k as f64 / 4.0;
                let v = range.0 + f * (range.1 - range.0);
                let y = bottom as i32 - 1 - (f * (bottom - 1 - top) as f64) as i32;
                let x = (bx + bar_w) as i32;
                root.draw(&PathElement::new(vec![(x, y), (x + 6, y)], BLACK))
                    .map_err(crate::plot::err)?;
                root.draw_text(&fmt(v), &style, (x + 9, y - size as i32 / 2))
                    .map_err(crate::plot::err)?;
            }
            root.draw_text(
                label,
                &style,
                (bx as i32 - bar_w as i32 / 2, top as i32 - 2 * size as i32),
            )
            .map_err(crate::plot::err)?;
            Ok(())
        });
    }

    /// The picture as PNG bytes.
    pub fn png(&self) -> Result<Vec<u8>> {
        crate::plot::encode_png(&self.rgb, self.width, self.height)
    }

    /// Writes the picture as a PNG file, atomically.
    pub fn save_png(&self, path: &Path) -> Result<()> {
        crate::io::files::write_atomic(path, &self.png()?)
            .with_context(|| format!("writing {}", path.display()))
    }
}
