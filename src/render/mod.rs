//! Pictures of packings: the exact superellipsoid surfaces, ray cast.
//!
//! Why ray casting: the implicit function is exact and cheap, so each pixel gets the true surface
//! (flat faces of p = 4 cubes, the edges of p = 0.6 shapes) with no tessellation error, and the
//! same code cuts particles exactly where they cross the box. The cost stays near one exact test
//! per pixel: each particle image is rasterised over its bounding disc only, particles are drawn
//! front to back in tiles, and a pixel already covered nearer than a particle's bounding sphere
//! skips it ([`trace`] does the exact test).
//!
//! The camera is orthographic (sizes read the same everywhere in the picture). With
//! [`Boundary::Clip`] (the default) every periodic image that reaches into the box is drawn and
//! cut at the box faces, so the box is full and cut faces show where particles cross it; with
//! [`Boundary::Wrap`] each particle is drawn once, whole, at its centre wrapped into the box (what
//! OVITO shows for our XYZ export). Shading: diffuse and specular light, ambient, a depth cue
//! (farther is darker) and dark outlines where a nearer particle covers a farther one.

pub mod canvas;
pub mod trace;

pub use canvas::Canvas;

use crate::geometry::Shape;
use crate::io::Packing;
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;
use trace::{Body, Hit, TraceCounts};

/// Direction of view (also the `--view` values of `superjam render`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum View {
    /// Along −(1, 1, 1): the faces x = L, y = L and z = L face the camera, z up.
    Iso,
    /// Down the x axis from its positive side, z up.
    X,
    /// Down the y axis from its positive side, z up.
    Y,
    /// Down the z axis from its positive side, y up.
    Z,
}

/// How particles that cross the periodic box are drawn (`--boundary`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Boundary {
    /// Every periodic image that reaches into the box, cut exactly at its faces.
    Clip,
    /// Each particle once, whole, at its centre wrapped into [0, L)³.
    Wrap,
}

/// What the picture shows and how big it is.
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    pub view: View,
    pub boundary: Boundary,
    /// Only a slab of this width through the box centre, normal to the view: cut exactly with
    /// [`Boundary::Clip`]; with [`Boundary::Wrap`], the particles whose centres lie in it.
    pub slab: Option<f64>,
    pub width: u32,
    pub height: u32,
}

impl Default for Options {
    fn default() -> Options {
        Options {
            view: View::Iso,
            boundary: Boundary::Clip,
            slab: None,
            width: 1200,
            height: 1200,
        }
    }
}

/// The largest image side this renders (the canvas holds 3 bytes per pixel).
pub const MAX_SIDE: u32 = 16_384;

/// A colour per particle, and what it means.
#[derive(Clone, Debug, PartialEq)]
pub enum Coloring {
    /// One colour for every particle.
    Uniform,
    /// The lab direction of the nematic body axis as RGB (|x|, |y|, |z|).
    Orientation,
    /// A per-particle quantity on a colour scale; `None` (e.g. a particle without contacts) is
    /// drawn grey. A colour bar labelled `label` over `range` is drawn beside the packing.
    Values {
        values: Vec<Option<f64>>,
        range: (f64, f64),
        label: String,
    },
}

/// The colourings a user can ask for by name (`--color`).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum ColorKey {
    /// One colour.
    None,
    /// The lab direction of the nematic body axis as RGB.
    Orientation,
    /// Local nematic order S2_loc over contacting neighbours (eq. 11), as `analyze` computes it.
    LocalS2,
    /// Local cubatic order C4_loc (eq. 12, the standard normalisation).
    LocalC4,
    /// Number of contacts (η < 1) of each particle.
    Contacts,
}

impl ColorKey {
    /// The colouring of `packing` for this key, with the analysis it needs.
    pub fn coloring(self, packing: &Packing) -> Result<Coloring, RenderError> {
        let local = |f: fn(&crate::analysis::order::LocalOrder) -> &Vec<Option<f64>>,
                     label: &str|
         -> Result<Coloring, RenderError> {
            let (order, _) = crate::analysis::order::packing_order_and_neighbors(packing)?;
            Ok(Coloring::Values {
                values: f(&order.local).clone(),
                range: (0.0, 1.0),
                label: label.into(),
            })
        };
        match self {
            ColorKey::None => Ok(Coloring::Uniform),
            ColorKey::Orientation => Ok(Coloring::Orientation),
            ColorKey::LocalS2 => local(|l| &l.s2, "local S2"),
            ColorKey::LocalC4 => local(|l| &l.c4, "local C4"),
            ColorKey::Contacts => {
                let (_, nb) = crate::analysis::order::packing_order_and_neighbors(packing)?;
                let max = nb.iter().map(Vec::len).max().unwrap_or(0).max(1);
                Ok(Coloring::Values {
                    values: nb.iter().map(|v| Some(v.len() as f64)).collect(),
                    range: (0.0, max as f64),
                    label: "contacts".into(),
                })
            }
        }
    }
}

/// Why a picture could not be made.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("image size {w}x{h} is out of range: each side must be in 16..={MAX_SIDE}")]
    Size { w: u32, h: u32 },
    #[error("slab width {0} must be positive and finite")]
    Slab(f64),
    #[error("{got} colour values for {n} particles")]
    Values { got: usize, n: usize },
    #[error("colour range {0:?} must be finite and increasing")]
    Range((f64, f64)),
    #[error(transparent)]
    Packing(#[from] crate::io::PackingError),
    #[error(transparent)]
    Shape(#[from] crate::geometry::ShapeError),
    #[error("analysing the packing for its colours: {0}")]
    Analysis(#[from] crate::analysis::AnalysisError),
}

/// What a render did.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct RenderStats {
    /// Particle images drawn (periodic copies included).
    pub images: usize,
    /// Exact ray–particle tests, Newton iterations and grazing rays that hit the iteration cap.
    pub tests: u64,
    pub newton_steps: u64,
    pub unconverged: u64,
    /// Fraction of the packing's image area covered by particles.
    pub coverage: f64,
    /// The projection: pixels per length unit, and the pixel (x right, y down) where the box
    /// centre falls, so that other tools (an OVITO camera, annotations) can match the picture.
    pub pixels_per_unit: f64,
    pub center_px: [f64; 2],
}

/// A rendered packing.
pub struct Rendered {
    pub canvas: Canvas,
    pub stats: RenderStats,
}

const BACKGROUND: [u8; 3] = [255, 255, 255];
const UNIFORM: [f64; 3] = [0.36, 0.55, 0.80];
const NO_VALUE: [f64; 3] = [0.62, 0.62, 0.62];
const EDGE: [f64; 3] = [0.15, 0.15, 0.15];
/// Fraction of the image side left empty around the packing.
const MARGIN: f64 = 0.04;
/// Side of the square tiles that are rendered in parallel.
const TILE: usize = 32;

/// Orthonormal camera: `f` into the scene, `r` right and `u` up on the screen.
#[derive(Clone, Copy, Debug)]
struct Camera {
    f: Vector3<f64>,
    r: Vector3<f64>,
    u: Vector3<f64>,
}

impl Camera {
    fn new(view: View) -> Camera {
        let (f, up) = match view {
            View::Iso => (-Vector3::new(1.0, 1.0, 1.0).normalize(), Vector3::z()),
            View::X => (-Vector3::x(), Vector3::z()),
            View::Y => (-Vector3::y(), Vector3::z()),
            View::Z => (-Vector3::z(), Vector3::y()),
        };
        let r = f.cross(&up).normalize();
        let u = r.cross(&f);
        Camera { f, r, u }
    }

    /// Screen coordinates (right, up) and depth of a point relative to `c`.
    fn project(&self, x: &Vector3<f64>, c: &Vector3<f64>) -> [f64; 3] {
        let v = x - c;
        [self.r.dot(&v), self.u.dot(&v), self.f.dot(&v)]
    }
}

/// One drawn copy of a particle.
struct Image {
    particle: usize,
    center: Vector3<f64>,
    /// Body → lab rotation.
    rot: Matrix3<f64>,
    /// Screen position (right, up) and depth of the centre.
    screen: [f64; 3],
}

/// Pixel ↔ screen coordinates and the clip region along each ray.
struct Frame {
    cam: Camera,
    center: Vector3<f64>,
    /// Pixels per length unit, and the screen coordinates of the area's centre.
    scale: f64,
    mid: [f64; 2],
    /// The packing's area in the image: width and height in pixels.
    w: usize,
    h: usize,
    /// Clip region: the box [0, L]³ (Clip) or everything (Wrap), cut to the slab.
    clip_box: Option<f64>,
    slab: Option<f64>,
    /// Depth range of the box, for the depth cue.
    depth: (f64, f64),
}

impl Frame {
    /// Ray origin (on the plane through the centre normal to the view) of pixel (x, y).
    fn screen(&self, x: usize, y: usize) -> [f64; 2] {
        [
            self.mid[0] + (x as f64 + 0.5 - self.w as f64 / 2.0) / self.scale,
            self.mid[1] - (y as f64 + 0.5 - self.h as f64 / 2.0) / self.scale,
        ]
    }

    fn origin(&self, s: [f64; 2]) -> Vector3<f64> {
        self.center + s[0] * self.cam.r + s[1] * self.cam.u
    }

    /// The depth range of the ray from `o` inside the clip region, and the outward normal of the
    /// face where it enters (None when it enters nowhere, i.e. the region is unbounded there).
    fn clip(&self, o: &Vector3<f64>) -> Option<(f64, f64, Option<Vector3<f64>>)> {
        let d = self.cam.f;
        let (mut lo, mut hi, mut face) = (f64::NEG_INFINITY, f64::INFINITY, None);
        if let Some(l) = self.clip_box {
            for k in 0..3 {
                if d[k].abs() < 1e-12 {
                    if o[k] < 0.0 || o[k] > l {
                        return None;
                    }
                    continue;
                }
                let (t0, t1) = ((0.0 - o[k]) / d[k], (l - o[k]) / d[k]);
                let (near, far) = (t0.min(t1), t0.max(t1));
                if near > lo {
                    lo = near;
                    let mut n = Vector3::zeros();
                    n[k] = -d[k].signum();
                    face = Some(n);
                }
                hi = hi.min(far);
            }
            if let Some(w) = self.slab {
                if -w / 2.0 > lo {
                    lo = -w / 2.0;
                    face = Some(-d);
                }
                hi = hi.min(w / 2.0);
            }
        }
        (lo < hi).then_some((lo, hi, face))
    }
}

/// Per-pixel result of the visibility pass.
#[derive(Clone, Copy)]
struct Sample {
    depth: f64,
    /// Index into the image list, or `u32::MAX` for background.
    image: u32,
    /// Outward normal of the cut face when the visible point is on one.
    cut: Option<Vector3<f64>>,
}

const EMPTY: Sample = Sample {
    depth: f64::INFINITY,
    image: u32::MAX,
    cut: None,
};

/// Renders `packing` coloured by `coloring`. The picture is the same bits for any thread count
/// (each pixel depends only on the fixed drawing order of its tile).
pub fn render(
    packing: &Packing,
    coloring: &Coloring,
    opts: &Options,
) -> Result<Rendered, RenderError> {
    let (w, h) = (opts.width, opts.height);
    if !(16..=MAX_SIDE).contains(&w) || !(16..=MAX_SIDE).contains(&h) {
        return Err(RenderError::Size { w, h });
    }
    if let Some(s) = opts.slab {
        if !(s.is_finite() && s > 0.0) {
            return Err(RenderError::Slab(s));
        }
    }
    packing.validate()?;
    let shape = packing.shape()?;
    let poses = packing.try_poses()?;
    let colors = particle_colors(&shape, &poses, coloring)?;

    // Room for the colour bar on the right.
    let bar = matches!(coloring, Coloring::Values { .. });
    let area_w = if bar {
        (w as f64 * 0.84) as usize
    } else {
        w as usize
    };
    let l = packing.box_length;
    let cam = Camera::new(opts.view);
    let center = Vector3::repeat(l / 2.0);
    let radius = shape.bounding_radius();
    let images = images(packing, &poses, &cam, &center, radius, opts);

    // Fit the box (and, when wrapping, the particles that stick out of it) into the area.
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for k in 0..8 {
        let corner = Vector3::new(
            (k & 1) as f64 * l,
            ((k >> 1) & 1) as f64 * l,
            ((k >> 2) & 1) as f64 * l,
        );
        let s = cam.project(&corner, &center);
        for a in 0..3 {
            lo[a] = lo[a].min(s[a]);
            hi[a] = hi[a].max(s[a]);
        }
    }
    if opts.boundary == Boundary::Wrap {
        for im in &images {
            for a in 0..2 {
                lo[a] = lo[a].min(im.screen[a] - radius);
                hi[a] = hi[a].max(im.screen[a] + radius);
            }
        }
    }
    let usable = |px: usize| px as f64 * (1.0 - 2.0 * MARGIN);
    let scale = (usable(area_w) / (hi[0] - lo[0])).min(usable(h as usize) / (hi[1] - lo[1]));
    let frame = Frame {
        cam,
        center,
        scale,
        mid: [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0],
        w: area_w,
        h: h as usize,
        clip_box: (opts.boundary == Boundary::Clip).then_some(l),
        slab: if opts.boundary == Boundary::Clip {
            opts.slab
        } else {
            None
        },
        depth: (lo[2] - radius, hi[2] + radius),
    };

    let body = Body::new(shape.p(), shape.axes().into());
    let (samples, counts) = visibility(&frame, &images, &body, radius);

    let mut canvas = Canvas::new(w, h, BACKGROUND);
    shade(
        &frame,
        &images,
        &body,
        &samples,
        &colors,
        radius,
        &mut canvas,
    );
    draw_box_edges(&frame, l, &samples, &mut canvas);
    if let Coloring::Values { range, label, .. } = coloring {
        canvas.colorbar(area_w as u32, *range, label);
    }
    let covered = samples.iter().filter(|s| s.image != u32::MAX).count();
    Ok(Rendered {
        canvas,
        stats: RenderStats {
            images: images.len(),
            tests: counts.tests,
            newton_steps: counts.newton_steps,
            unconverged: counts.unconverged,
            coverage: covered as f64 / samples.len() as f64,
            pixels_per_unit: frame.scale,
            center_px: [
                frame.w as f64 / 2.0 - frame.mid[0] * frame.scale,
                frame.h as f64 / 2.0 + frame.mid[1] * frame.scale,
            ],
        },
    })
}

/// The particle copies to draw, sorted front to back by the near side of their bounding sphere.
fn images(
    packing: &Packing,
    poses: &[crate::geometry::Pose],
    cam: &Camera,
    center: &Vector3<f64>,
    radius: f64,
    opts: &Options,
) -> Vec<Image> {
    let l = packing.box_length;
    let mut out = Vec::new();
    for (i, pose) in poses.iter().enumerate() {
        let c0 = pose.center.map(|x| crate::io::packing::wrap(x, l));
        let mut push = |c: Vector3<f64>| {
            out.push(Image {
                particle: i,
                center: c,
                rot: *pose.rotation(),
                screen: cam.project(&c, center),
            })
        };
        match opts.boundary {
            Boundary::Wrap => {
                let depth = cam.f.dot(&(c0 - center));
                if opts.slab.is_none_or(|s| depth.abs() <= s / 2.0) {
                    push(c0);
                }
            }
            Boundary::Clip => {
                for k in 0..27 {
                    let shift = Vector3::new(
                        (k % 3) as f64 - 1.0,
                        ((k / 3) % 3) as f64 - 1.0,
                        (k / 9) as f64 - 1.0,
                    );
                    let c = c0 + shift * l;
                    // The bounding sphere reaches into the box (and the slab).
                    let outside: f64 = (0..3).map(|a| (c[a] - c[a].clamp(0.0, l)).powi(2)).sum();
                    let in_slab = opts
                        .slab
                        .is_none_or(|s| cam.f.dot(&(c - center)).abs() <= s / 2.0 + radius);
                    if outside < radius * radius && in_slab {
                        push(c);
                    }
                }
            }
        }
    }
    out.sort_by(|a, b| {
        a.screen[2]
            .total_cmp(&b.screen[2])
            .then(a.particle.cmp(&b.particle))
    });
    out
}

/// The nearest visible surface of every pixel of the packing's area, tile by tile in parallel.
fn visibility(
    frame: &Frame,
    images: &[Image],
    body: &Body,
    radius: f64,
) -> (Vec<Sample>, TraceCounts) {
    let tiles_x = frame.w.div_ceil(TILE);
    let tiles_y = frame.h.div_ceil(TILE);
    // Which images touch which tile (in the global front-to-back order).
    let mut bins: Vec<Vec<u32>> = vec![Vec::new(); tiles_x * tiles_y];
    let rpx = radius * frame.scale;
    for (k, im) in images.iter().enumerate() {
        let cx = (im.screen[0] - frame.mid[0]) * frame.scale + frame.w as f64 / 2.0;
        let cy = (frame.mid[1] - im.screen[1]) * frame.scale + frame.h as f64 / 2.0;
        let x0 = ((cx - rpx).floor().max(0.0) as usize).min(frame.w) / TILE;
        let x1 = ((cx + rpx).ceil().max(0.0) as usize).min(frame.w.saturating_sub(1)) / TILE;
        let y0 = ((cy - rpx).floor().max(0.0) as usize).min(frame.h) / TILE;
        let y1 = ((cy + rpx).ceil().max(0.0) as usize).min(frame.h.saturating_sub(1)) / TILE;
        if cx + rpx < 0.0 || cy + rpx < 0.0 {
            continue;
        }
        for ty in y0..=y1.min(tiles_y - 1) {
            for tx in x0..=x1.min(tiles_x - 1) {
                bins[ty * tiles_x + tx].push(k as u32);
            }
        }
    }
    let tiles: Vec<(Vec<Sample>, TraceCounts)> = (0..tiles_x * tiles_y)
        .into_par_iter()
        .map(|t| {
            trace_tile(
                frame,
                images,
                body,
                radius,
                &bins[t],
                t % tiles_x,
                t / tiles_x,
            )
        })
        .collect();
    let mut samples = vec![EMPTY; frame.w * frame.h];
    let mut counts = TraceCounts::default();
    for (t, (tile, c)) in tiles.into_iter().enumerate() {
        let (tx, ty) = (t % tiles_x, t / tiles_x);
        let x0 = tx * TILE;
        let y0 = ty * TILE;
        let tw = TILE.min(frame.w - x0);
        for (j, row) in tile.chunks(tw).enumerate() {
            let start = (y0 + j) * frame.w + x0;
            samples[start..start + tw].copy_from_slice(row);
        }
        counts.tests += c.tests;
        counts.newton_steps += c.newton_steps;
        counts.unconverged += c.unconverged;
    }
    (samples, counts)
}

fn trace_tile(
    frame: &Frame,
    images: &[Image],
    body: &Body,
    radius: f64,
    bin: &[u32],
    tx: usize,
    ty: usize,
) -> (Vec<Sample>, TraceCounts) {
    let x0 = tx * TILE;
    let y0 = ty * TILE;
    let tw = TILE.min(frame.w - x0);
    let th = TILE.min(frame.h - y0);
    let mut out = vec![EMPTY; tw * th];
    let mut counts = TraceCounts::default();
    // The clip range of each pixel's ray.
    let clips: Vec<_> = (0..tw * th)
        .map(|k| {
            let s = frame.screen(x0 + k % tw, y0 + k / tw);
            (s, frame.clip(&frame.origin(s)))
        })
        .collect();
    let d = frame.cam.f;
    for &k in bin {
        let im = &images[k as usize];
        let rt = im.rot.transpose();
        let d_b = rt * d;
        let base = rt * (frame.center - im.center);
        let (dr, du) = (rt * frame.cam.r, rt * frame.cam.u);
        for (idx, (s, clip)) in clips.iter().enumerate() {
            let Some((t_min, t_max, face)) = *clip else {
                continue;
            };
            let ds = [s[0] - im.screen[0], s[1] - im.screen[1]];
            let q = radius * radius - ds[0] * ds[0] - ds[1] * ds[1];
            if q <= 0.0 {
                continue;
            }
            // The near side of the bounding sphere lies behind what this pixel already shows.
            let sphere_front = im.screen[2] - q.sqrt();
            if sphere_front >= out[idx].depth || sphere_front > t_max {
                continue;
            }
            let o_b = base + s[0] * dr + s[1] * du;
            let hit = body.trace(&o_b, &d_b, t_min, t_max, &mut counts);
            let (t, cut) = match hit {
                Hit::Surface(t) => (t, None),
                Hit::Cut(t) => (t, face),
                Hit::Miss => continue,
            };
            if t < out[idx].depth {
                out[idx] = Sample {
                    depth: t,
                    image: k,
                    cut,
                };
            }
        }
    }
    (out, counts)
}

/// The base colour of every particle.
fn particle_colors(
    shape: &Shape,
    poses: &[crate::geometry::Pose],
    coloring: &Coloring,
) -> Result<Vec<[f64; 3]>, RenderError> {
    let n = poses.len();
    Ok(match coloring {
        Coloring::Uniform => vec![UNIFORM; n],
        Coloring::Orientation => {
            let axis = crate::geometry::order::nematic_axis(shape);
            poses
                .iter()
                .map(|p| {
                    let e = p.rotation().column(axis).into_owned();
                    [0, 1, 2].map(|k| 0.2 + 0.8 * e[k].abs())
                })
                .collect()
        }
        Coloring::Values { values, range, .. } => {
            if values.len() != n {
                return Err(RenderError::Values {
                    got: values.len(),
                    n,
                });
            }
            if !(range.0.is_finite() && range.1.is_finite() && range.0 < range.1) {
                return Err(RenderError::Range(*range));
            }
            values
                .iter()
                .map(|v| match v {
                    Some(x) => canvas::colormap((x - range.0) / (range.1 - range.0)),
                    None => NO_VALUE,
                })
                .collect()
        }
    })
}

/// Light, depth cue and outlines.
fn shade(
    frame: &Frame,
    images: &[Image],
    body: &Body,
    samples: &[Sample],
    colors: &[[f64; 3]],
    radius: f64,
    canvas: &mut Canvas,
) {
    let cam = &frame.cam;
    // Light from the upper left, in front of the packing.
    let light = (-cam.f * 1.0 + cam.u * 0.7 - cam.r * 0.5).normalize();
    let half = (light - cam.f).normalize();
    let (d0, d1) = frame.depth;
    let (w, h) = (frame.w, frame.h);
    let outline_gap = 0.05 * radius;
    let rows: Vec<Vec<[u8; 3]>> = (0..h)
        .into_par_iter()
        .map(|y| {
            (0..w)
                .map(|x| {
                    let s = samples[y * w + x];
                    if s.image == u32::MAX {
                        return BACKGROUND;
                    }
                    let im = &images[s.image as usize];
                    let n = match s.cut {
                        Some(face) => face,
                        None => {
                            let o = frame.origin(frame.screen(x, y)) + s.depth * cam.f;
                            let xb = im.rot.transpose() * (o - im.center);
                            (im.rot * body.normal(&xb)).normalize()
                        }
                    };
                    let n = if n.dot(&cam.f) > 0.0 { -n } else { n };
                    let diffuse = n.dot(&light).max(0.0);
                    let spec = n.dot(&half).max(0.0).powi(40);
                    let cue = 1.0 - 0.45 * ((s.depth - d0) / (d1 - d0)).clamp(0.0, 1.0);
                    let base = colors[im.particle];
                    // Cut faces read as a section: lighter, flat, no highlight.
                    let mut c = if s.cut.is_some() {
                        base.map(|b| (0.75 * b + 0.25) * (0.7 + 0.3 * diffuse) * cue)
                    } else {
                        base.map(|b| (b * (0.28 + 0.72 * diffuse) + 0.35 * spec) * cue)
                    };
                    // A nearer particle's silhouette over this one, or the background's.
                    let covered_by_nearer =
                        [(0i64, 1i64), (1, 0), (0, -1), (-1, 0)]
                            .iter()
                            .any(|&(dx, dy)| {
                                let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                                if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                                    return false;
                                }
                                let m = samples[ny as usize * w + nx as usize];
                                m.image == u32::MAX
                                    || (m.image != s.image && m.depth < s.depth - outline_gap)
                            });
                    if covered_by_nearer {
                        c = [0, 1, 2].map(|k| 0.35 * c[k] + 0.65 * EDGE[k]);
                    }
                    c.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
                })
                .collect()
        })
        .collect();
    for (y, row) in rows.into_iter().enumerate() {
        for (x, c) in row.into_iter().enumerate() {
            canvas.set(x as u32, y as u32, c);
        }
    }
}

/// The twelve edges of the box, hidden where particles are in front.
fn draw_box_edges(frame: &Frame, l: f64, samples: &[Sample], canvas: &mut Canvas) {
    let width = (frame.w.min(frame.h) as f64 / 500.0).max(1.0);
    let tol = 0.01 * l;
    let to_px = |p: &Vector3<f64>| {
        let s = frame.cam.project(p, &frame.center);
        (
            (s[0] - frame.mid[0]) * frame.scale + frame.w as f64 / 2.0,
            (frame.mid[1] - s[1]) * frame.scale + frame.h as f64 / 2.0,
            s[2],
        )
    };
    for a in 0..3 {
        for k in 0..4 {
            let (b, c) = ((a + 1) % 3, (a + 2) % 3);
            let mut p0 = Vector3::zeros();
            p0[b] = (k & 1) as f64 * l;
            p0[c] = (k >> 1) as f64 * l;
            let mut p1 = p0;
            p1[a] = l;
            let (x0, y0, z0) = to_px(&p0);
            let (x1, y1, z1) = to_px(&p1);
            let steps = ((x1 - x0).hypot(y1 - y0) * 2.0).ceil().max(1.0) as usize;
            for i in 0..=steps {
                let f = i as f64 / steps as f64;
                let (x, y, z) = (x0 + f * (x1 - x0), y0 + f * (y1 - y0), z0 + f * (z1 - z0));
                let r = width / 2.0;
                for py in (y - r).floor() as i64..=(y + r).ceil() as i64 {
                    for px in (x - r).floor() as i64..=(x + r).ceil() as i64 {
                        if px < 0 || py < 0 || px >= frame.w as i64 || py >= frame.h as i64 {
                            continue;
                        }
                        if (px as f64 + 0.5 - x).hypot(py as f64 + 0.5 - y) > r + 0.5 {
                            continue;
                        }
                        let s = samples[py as usize * frame.w + px as usize];
                        if s.image == u32::MAX || z <= s.depth + tol {
                            canvas.set(px as u32, py as u32, [40, 40, 40]);
                        }
                    }
                }
            }
        }
    }
}
