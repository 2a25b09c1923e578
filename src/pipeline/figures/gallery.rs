//! The paper's panels that are pictures of packings (Figs. 2, 4(b, c) and 8(b)): a table with one
//! row per panel (which packing, how it is coloured, what was measured on it), the packings
//! themselves kept beside it in `data/<table>/` (so the plot step redraws on a fresh clone
//! without the cache), and a grid of renderings with a caption under each.

use crate::geometry::order::global_order;
use crate::io::Packing;
use crate::pipeline::catalogue::Entry;
use crate::pipeline::stage::Context;
use crate::render::{render, Boundary, Canvas, ColorKey, Options, View};
use anyhow::{anyhow, Context as _, Result};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// One rendered panel.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PanelRow {
    pub scale: String,
    /// The paper's panel label, e.g. `a` or `b`.
    pub panel: String,
    pub protocol: u8,
    pub p: f64,
    pub w1: f64,
    pub w2: f64,
    pub n: usize,
    pub seed: u64,
    /// Protocol 2's N_s (empty for Protocol 1).
    pub mc_sweeps: Option<u64>,
    pub phi: f64,
    pub z: f64,
    pub s2: f64,
    pub c4: f64,
    pub color: ColorKey,
    /// What the caption says after the panel label, e.g. `oblate (1, 0.3, 1)`.
    pub caption: String,
    /// The packing file, relative to `data/`.
    pub packing: String,
}

impl PanelRow {
    /// The row of `packing` (of the shape `e`) shown as `panel`.
    pub fn new(
        ctx: &Context,
        table: &str,
        panel: &str,
        e: &Entry,
        packing: &Packing,
        color: ColorKey,
        caption: String,
    ) -> Result<PanelRow> {
        let s = packing
            .summary
            .as_ref()
            .ok_or_else(|| anyhow!("a packing without summary"))?;
        let orient: Vec<_> = packing.try_poses()?.iter().map(|q| q.orientation).collect();
        let (s2, c4) = global_order(&e.shape()?, &orient);
        let sweeps = packing
            .protocol
            .params
            .get("mc_sweeps")
            .and_then(|v| v.as_u64());
        Ok(PanelRow {
            scale: ctx.scale.to_string(),
            panel: panel.into(),
            protocol: if packing.protocol.name == "protocol2" {
                2
            } else {
                1
            },
            p: e.p,
            w1: e.w1,
            w2: e.w2,
            n: packing.n,
            seed: packing.seed,
            mc_sweeps: sweeps,
            phi: s.phi,
            z: s.z,
            s2,
            c4,
            color,
            caption,
            packing: format!("{table}/{panel}.json"),
        })
    }
}

/// Writes the panels' packing files (`data/<table>/<panel>.json`) and returns the rows, for
/// the stage to write as its table.
pub fn keep(ctx: &Context, panels: Vec<(PanelRow, &Packing)>) -> Result<Vec<PanelRow>> {
    panels
        .into_iter()
        .map(|(row, packing)| {
            packing.write(ctx.data_dir.join(&row.packing))?;
            Ok(row)
        })
        .collect()
}

/// The panels of `data/<table>.csv` with their packings.
pub fn read(ctx: &Context, table: &str) -> Result<Vec<(PanelRow, Packing)>> {
    let rows: Vec<PanelRow> = ctx.read(table)?;
    if rows.is_empty() {
        return Err(anyhow!("{} has no rows", ctx.table(table).display()));
    }
    rows.into_iter()
        .map(|r| {
            let path = ctx.data_dir.join(&r.packing);
            let p =
                Packing::read(&path).with_context(|| format!("panel {} of {table}", r.panel))?;
            Ok((r, p))
        })
        .collect()
}

/// Renders the panels of `data/<table>.csv` in a grid of `cols` columns, each `side` pixels,
/// captioned `(<panel>) <caption>` and `extra(row)`, under `title`; writes
/// `figures/<table>.png` and returns its path.
pub fn draw(
    ctx: &Context,
    table: &str,
    title: &str,
    cols: usize,
    side: u32,
    extra: impl Fn(&PanelRow) -> String,
) -> Result<PathBuf> {
    let panels = read(ctx, table)?;
    let rows = panels.len().div_ceil(cols);
    let title_h = side / 8;
    let caption_h = side / 7;
    let font = (side / 24).max(12);
    let mut canvas = Canvas::new(
        cols as u32 * side,
        title_h + rows as u32 * (side + caption_h),
        [255, 255, 255],
    );
    canvas.text(title, 12, (title_h / 3) as i32, font + 4)?;
    for (k, (row, packing)) in panels.iter().enumerate() {
        // Whole particles (wrapped centres) show the shapes best.
        let opts = Options {
            view: View::Iso,
            boundary: Boundary::Wrap,
            slab: None,
            width: side,
            height: side,
        };
        let coloring = row.color.coloring(packing)?;
        let tile = render(packing, &coloring, &opts)
            .with_context(|| format!("rendering panel {} of {table}", row.panel))?;
        let (x, y) = (
            (k % cols) as u32 * side,
            title_h + (k / cols) as u32 * (side + caption_h),
        );
        canvas.paste(&tile.canvas, x, y);
        let line1 = format!("({}) {}", row.panel, row.caption);
        canvas.text(&line1, x as i32 + 12, (y + side) as i32, font)?;
        canvas.text(
            &extra(row),
            x as i32 + 12,
            (y + side + font + font / 2) as i32,
            font,
        )?;
    }
    std::fs::create_dir_all(&ctx.figures_dir)?;
    let path = ctx.figures_dir.join(format!("{table}.png"));
    canvas.save_png(&path)?;
    Ok(path)
}
