//! A packing as a GSD file (HOOMD-blue's binary format, read by HOOMD-blue, OVITO and the `gsd`
//! Python package): one frame in the `hoomd` schema, particle shapes in `particles/type_shapes`.
//!
//! # Frame (HOOMD schema 1.4)
//! | chunk                      | type    | N × M     | value                                      |
//! |----------------------------|---------|-----------|--------------------------------------------|
//! | `configuration/step`       | uint64  | 1 × 1     | 0                                          |
//! | `configuration/dimensions` | uint8   | 1 × 1     | 3                                          |
//! | `configuration/box`        | float32 | 6 × 1     | L, L, L, 0, 0, 0 (cube, no tilt)           |
//! | `particles/N`              | uint32  | 1 × 1     | N                                          |
//! | `particles/types`          | int8    | 1 × 3     | `"SE"`, NUL-terminated                     |
//! | `particles/typeid`         | uint32  | N × 1     | 0                                          |
//! | `particles/position`       | float32 | N × 3     | centres wrapped into [−L/2, L/2)³          |
//! | `particles/orientation`    | float32 | N × 4     | unit quaternions (w, x, y, z)              |
//! | `particles/type_shapes`    | int8    | 1 × len+1 | the shape as a NUL-terminated JSON string  |
//!
//! HOOMD's box is centred at the origin, so the centres are wrapped into [0, L)³ and shifted by
//! −L/2; its quaternion is, like ours, the active rotation of the body frame into the lab.
//! The shape ([`type_shape`]) is `{"type": "Ellipsoid", "a": .., "b": .., "c": ..}` (semi-axes)
//! for p = 1 and otherwise a `ConvexPolyhedron` whose vertices lie on the exact surface
//! (|x/a|^{2p} + |y/b|^{2p} + |z/c|^{2p} = 1 is convex for every p ≥ 1/2, so for the whole
//! supported range p ∈ [0.6, 4]): [`surface_mesh`], 1106 points. OVITO (3.17.2) shows the
//! ellipsoids and the convex hulls of the polyhedra without further steps
//! (`tests/crosscheck/ovito_formats.py`).
//!
//! **Float32 caveat:** GSD's HOOMD schema 1.x stores positions, orientations and the box as
//! float32: positions are rounded by up to half a float32 ulp (about 3e-8 L), quaternion
//! components by up to 3e-8. A GSD file is for viewing and for starting other simulations; the
//! packing JSON stays the exact record (f64, bit for bit). A box length that is not a normal
//! float32 is an error.
//!
//! # File layer (GSD 2.0, little-endian)
//! ```text
//! offset 0     header, 256 bytes: magic 0x65DF65DF65DF65DF (u64), index_location (u64),
//!              index_allocated_entries (u64), namelist_location (u64),
//!              namelist_allocated_entries (u64, in 64-byte units), schema_version (u32, 1.4 =
//!              1 << 16 | 4), gsd_version (u32, 2.0 = 2 << 16), application[64] ("superjam
//!              <engine version>"), schema[64] ("hoomd"), reserved[80] (zeros)
//! offset 256   index: one 32-byte entry per chunk, frame (u64, 0), N (u64), location (i64),
//!              M (u32), id (u16: the name's position in the namelist), type (u8: 1 uint8,
//!              3 uint32, 4 uint64, 5 int8, 9 float32), flags (u8, 0); sorted by (frame, id),
//!              then one all-zero entry that ends the list
//! then         namelist: the chunk names, each ended by a NUL, zero-padded to a multiple of
//!              64 bytes with at least one more NUL (the empty name that ends the list)
//! then         the chunks' data, row-major N × M, in index order, unpadded
//! ```
//! This is what the `gsd` package (5.0.1, `gsd.c` and `pygsd.py`) reads; its writer produces the
//! same blocks (header, index, namelist, data) with more room allocated for appending frames.

use super::packing::{wrap, Packing, PackingError};
use crate::geometry::ShapeSpec;
use serde_json::json;
use std::path::Path;

/// The GSD magic number at the start of every file.
pub const GSD_MAGIC: u64 = 0x65DF_65DF_65DF_65DF;
/// GSD file-layer version written (2.0: names of any length; 2.1 only adds a string type).
pub const GSD_VERSION: u32 = 2 << 16;
/// HOOMD schema version written (1.4: float32 particle data, `particles/type_shapes`).
pub const HOOMD_SCHEMA_VERSION: u32 = 1 << 16 | 4;
/// The name of the one particle type.
pub const GSD_TYPE_NAME: &str = "SE";
/// Surface points per quadrant of each superellipse in [`surface_mesh`]: 4q(2q − 1) + 2
/// vertices.
pub const SHAPE_QUADRANT_POINTS: usize = 12;

const HEADER_BYTES: usize = 256;
const INDEX_ENTRY_BYTES: usize = 32;
const NAME_BLOCK: usize = 64;

/// GSD chunk element types (`gsd.h`, `enum gsd_type`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
enum GsdType {
    U8 = 1,
    U32 = 3,
    U64 = 4,
    I8 = 5,
    F32 = 9,
}

impl GsdType {
    fn size(self) -> usize {
        match self {
            GsdType::U8 | GsdType::I8 => 1,
            GsdType::U32 | GsdType::F32 => 4,
            GsdType::U64 => 8,
        }
    }
}

/// One named N × M array of the frame, its elements already little-endian bytes.
struct Chunk {
    name: &'static str,
    ty: GsdType,
    n: u64,
    m: u32,
    data: Vec<u8>,
}

impl Chunk {
    fn new(name: &'static str, ty: GsdType, n: usize, m: usize, data: Vec<u8>) -> Chunk {
        assert_eq!(data.len(), n * m * ty.size(), "chunk {name}: size");
        Chunk {
            name,
            ty,
            n: n as u64,
            m: u32::try_from(m).expect("chunk columns fit u32"),
            data,
        }
    }

    fn f32s(name: &'static str, m: usize, values: &[f32]) -> Chunk {
        let data = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        Chunk::new(name, GsdType::F32, values.len() / m, m, data)
    }

    fn u32s(name: &'static str, values: &[u32]) -> Chunk {
        let data = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        Chunk::new(name, GsdType::U32, values.len(), 1, data)
    }

    /// Strings as HOOMD stores them: int8 rows, each NUL-padded to the longest string + 1.
    fn strings(name: &'static str, rows: &[&str]) -> Chunk {
        let width = rows.iter().map(|s| s.len()).max().unwrap_or(0) + 1;
        let mut data = Vec::with_capacity(rows.len() * width);
        for s in rows {
            assert!(!s.as_bytes().contains(&0), "chunk {name}: NUL in a string");
            data.extend_from_slice(s.as_bytes());
            data.resize(data.len() + width - s.len(), 0);
        }
        Chunk::new(name, GsdType::I8, rows.len(), width, data)
    }
}

/// A one-frame GSD file of `chunks` (ids in the order given, which is the index order).
fn gsd_file(application: &str, schema: &str, schema_version: u32, chunks: &[Chunk]) -> Vec<u8> {
    assert!(chunks.len() < usize::from(u16::MAX), "chunk ids fit u16");
    let index_entries = chunks.len() + 1;
    let mut names: Vec<u8> = chunks
        .iter()
        .flat_map(|c| c.name.bytes().chain([0]))
        .collect();
    let namelist_len = (names.len() + 1).div_ceil(NAME_BLOCK) * NAME_BLOCK;
    names.resize(namelist_len, 0);
    let index_location = HEADER_BYTES;
    let namelist_location = index_location + INDEX_ENTRY_BYTES * index_entries;
    let data_location = namelist_location + namelist_len;
    let data_len: usize = chunks.iter().map(|c| c.data.len()).sum();

    let mut out = Vec::with_capacity(data_location + data_len);
    for v in [
        GSD_MAGIC,
        index_location as u64,
        index_entries as u64,
        namelist_location as u64,
        (namelist_len / NAME_BLOCK) as u64,
    ] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out.extend_from_slice(&schema_version.to_le_bytes());
    out.extend_from_slice(&GSD_VERSION.to_le_bytes());
    for text in [application, schema] {
        out.extend_from_slice(&fixed_string(text));
    }
    out.resize(HEADER_BYTES, 0); // reserved
    let mut location = data_location;
    for (id, c) in chunks.iter().enumerate() {
        out.extend_from_slice(&0u64.to_le_bytes()); // frame
        out.extend_from_slice(&c.n.to_le_bytes());
        out.extend_from_slice(&(location as i64).to_le_bytes());
        out.extend_from_slice(&c.m.to_le_bytes());
        out.extend_from_slice(&(id as u16).to_le_bytes());
        out.push(c.ty as u8);
        out.push(0); // flags
        location += c.data.len();
    }
    out.resize(namelist_location, 0); // the entry that ends the index
    out.extend_from_slice(&names);
    for c in chunks {
        out.extend_from_slice(&c.data);
    }
    debug_assert_eq!(out.len(), data_location + data_len);
    out
}

/// A header string field: at most 63 bytes (cut at a character boundary), NUL-padded to 64.
fn fixed_string(text: &str) -> [u8; NAME_BLOCK] {
    let mut end = text.len().min(NAME_BLOCK - 1);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let mut field = [0u8; NAME_BLOCK];
    field[..end].copy_from_slice(&text.as_bytes()[..end]);
    field
}

/// The `particles/type_shapes` entry of a shape: an `Ellipsoid` for p = 1, otherwise a
/// `ConvexPolyhedron` with the [`surface_mesh`].
pub fn type_shape(spec: &ShapeSpec) -> serde_json::Value {
    let [a, b, c] = spec.axes;
    if spec.p == 1.0 {
        json!({"type": "Ellipsoid", "a": a, "b": b, "c": c})
    } else {
        let vertices: Vec<[f64; 3]> = surface_mesh(spec, SHAPE_QUADRANT_POINTS).0;
        json!({"type": "ConvexPolyhedron", "rounding_radius": 0.0, "vertices": vertices})
    }
}

/// Points on the surface |x/a|^{2p} + |y/b|^{2p} + |z/c|^{2p} = 1 and a triangulation of them.
///
/// The surface is the spherical product of the superellipse |X|^{2p} + |Y|^{2p} = 1 with itself:
/// (x, y, z) = (a R X, b R Y, c Z) for (X, Y) on the "equator" curve and (R, Z) on the
/// "meridian" curve, each point given in all quadrants by signed coordinates. Each quadrant of the
/// curve is sampled at q + 1 points equally spaced in arc length plus half the tangent's turning
/// angle, so that the nearly flat faces and the rounded edges of a superball, and the sharp tips
/// of p < 1, are all sampled. The result: the two poles and 2q − 1 rings of 4q points,
/// 4q(2q − 1) + 2 vertices (south pole first, north pole last), and triangles wound
/// counterclockwise seen from outside.
pub fn surface_mesh(spec: &ShapeSpec, q: usize) -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
    assert!(q >= 2, "at least two points per quadrant");
    let [a, b, c] = spec.axes;
    let quad = superellipse_quadrant(spec.p, q);
    // the equator, counterclockwise from +x: each quadrant is the previous one turned by 90°
    let mut equator = Vec::with_capacity(4 * q);
    for turn in 0..4 {
        for &(x, y) in &quad[..q] {
            equator.push(match turn {
                0 => (x, y),
                1 => (-y, x),
                2 => (-x, -y),
                _ => (y, -x),
            });
        }
    }
    // the meridian from the south pole to the north pole, without the poles
    let meridian: Vec<(f64, f64)> = (1..2 * q)
        .map(|i| {
            if i <= q {
                let (r, z) = quad[q - i];
                (r, -z)
            } else {
                quad[i - q]
            }
        })
        .collect();
    let ring = 4 * q;
    let mut vertices = Vec::with_capacity(ring * meridian.len() + 2);
    vertices.push([0.0, 0.0, -c]);
    for &(r, z) in &meridian {
        for &(x, y) in &equator {
            vertices.push([a * r * x, b * r * y, c * z]);
        }
    }
    vertices.push([0.0, 0.0, c]);
    let north = vertices.len() - 1;
    let v = |i: usize, j: usize| 1 + i * ring + j % ring;
    let mut triangles = Vec::with_capacity(2 * ring * meridian.len());
    for j in 0..ring {
        triangles.push([0, v(0, j + 1), v(0, j)]);
    }
    for i in 0..meridian.len() - 1 {
        for j in 0..ring {
            triangles.push([v(i, j), v(i, j + 1), v(i + 1, j + 1)]);
            triangles.push([v(i, j), v(i + 1, j + 1), v(i + 1, j)]);
        }
    }
    let top = meridian.len() - 1;
    for j in 0..ring {
        triangles.push([v(top, j), v(top, j + 1), north]);
    }
    (vertices, triangles)
}

/// q + 1 points (X, Y) of the superellipse |X|^{2p} + |Y|^{2p} = 1 in the first quadrant, from
/// (1, 0) to (0, 1), equally spaced in s + θ/2 (s the arc length, θ the tangent's turning angle).
/// Every point is exact: the radial projection onto the curve of a point of the unit square's
/// boundary, whose position along the boundary is interpolated from a fine polyline of the curve.
fn superellipse_quadrant(p: f64, q: usize) -> Vec<(f64, f64)> {
    // t ∈ [0, 2] runs along the square's boundary from (1, 0) through (1, 1) to (0, 1)
    let on_curve = |t: f64| -> (f64, f64) {
        let (x, y) = if t <= 1.0 { (1.0, t) } else { (2.0 - t, 1.0) };
        let r = (x.powf(2.0 * p) + y.powf(2.0 * p)).powf(1.0 / (2.0 * p));
        (x / r, y / r)
    };
    const FINE: usize = 8192;
    let fine: Vec<(f64, f64)> = (0..=FINE)
        .map(|k| on_curve(2.0 * k as f64 / FINE as f64))
        .collect();
    // the measure s + θ/2 accumulated along the polyline (θ from the segments' directions)
    let mut measure = vec![0.0; FINE + 1];
    let mut heading = f64::NAN;
    for k in 1..=FINE {
        let (dx, dy) = (fine[k].0 - fine[k - 1].0, fine[k].1 - fine[k - 1].1);
        let h = dy.atan2(dx);
        let turn = if heading.is_nan() {
            0.0
        } else {
            (h - heading).abs()
        };
        heading = h;
        measure[k] = measure[k - 1] + dx.hypot(dy) + 0.5 * turn;
    }
    let total = measure[FINE];
    let mut k = 0;
    (0..=q)
        .map(|i| {
            if i == 0 {
                return (1.0, 0.0);
            }
            if i == q {
                return (0.0, 1.0);
            }
            let target = total * i as f64 / q as f64;
            while measure[k + 1] < target {
                k += 1;
            }
            let w = (target - measure[k]) / (measure[k + 1] - measure[k]);
            on_curve(2.0 * (k as f64 + w) / FINE as f64)
        })
        .collect()
}

/// The GSD bytes of a packing (module docs).
pub fn gsd_bytes(packing: &Packing) -> Result<Vec<u8>, PackingError> {
    packing.validate()?;
    let l = packing.box_length;
    let lf = l as f32;
    if !lf.is_normal() {
        return Err(PackingError::BoxNotFloat32(l));
    }
    let n = u32::try_from(packing.n).map_err(|_| PackingError::TooManyParticles {
        n: packing.n,
        max: u32::MAX as usize,
    })?;
    let poses = packing.try_poses()?;
    let half = lf / 2.0; // exact: a power-of-two scaling
    let mut position = Vec::with_capacity(3 * poses.len());
    let mut orientation = Vec::with_capacity(4 * poses.len());
    for pose in &poses {
        for x in pose.center.iter() {
            // wrap(x) − L/2 ∈ [−L/2, L/2) in f64; rounding to f32 is monotone, so the result is
            // in [−L/2, L/2] with f32's L, and L/2 itself is the periodic image of −L/2
            let v = (wrap(*x, l) - 0.5 * l) as f32;
            position.push(if v >= half { -half } else { v });
        }
        orientation.extend(pose.wxyz().map(|v| v as f32));
    }
    let shape = type_shape(&packing.shape).to_string();
    let chunks = [
        Chunk::new(
            "configuration/step",
            GsdType::U64,
            1,
            1,
            0u64.to_le_bytes().to_vec(),
        ),
        Chunk::new("configuration/dimensions", GsdType::U8, 1, 1, vec![3]),
        Chunk::f32s("configuration/box", 1, &[lf, lf, lf, 0.0, 0.0, 0.0]),
        Chunk::u32s("particles/N", &[n]),
        Chunk::strings("particles/types", &[GSD_TYPE_NAME]),
        Chunk::u32s("particles/typeid", &vec![0; poses.len()]),
        Chunk::f32s("particles/position", 3, &position),
        Chunk::f32s("particles/orientation", 4, &orientation),
        Chunk::strings("particles/type_shapes", &[&shape]),
    ];
    let application = format!("superjam {}", crate::ENGINE_VERSION);
    Ok(gsd_file(
        &application,
        "hoomd",
        HOOMD_SCHEMA_VERSION,
        &chunks,
    ))
}

/// Writes [`gsd_bytes`] atomically to `path`.
pub fn write_gsd(packing: &Packing, path: impl AsRef<Path>) -> Result<(), PackingError> {
    let path = path.as_ref();
    let bytes = gsd_bytes(packing)?;
    crate::io::files::write_atomic(path, &bytes).map_err(|cause| PackingError::Write {
        path: path.to_path_buf(),
        cause,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Shape;
    use nalgebra::Vector3;

    fn spec(p: f64, axes: [f64; 3]) -> ShapeSpec {
        Shape::new(p, axes).unwrap().spec()
    }

    #[test]
    fn quadrant_points_lie_on_the_superellipse_in_order() {
        for p in [0.6, 0.75, 1.0, 1.5, 2.5, 4.0] {
            let pts = superellipse_quadrant(p, SHAPE_QUADRANT_POINTS);
            assert_eq!(pts.len(), SHAPE_QUADRANT_POINTS + 1);
            assert_eq!(pts[0], (1.0, 0.0));
            assert_eq!(*pts.last().unwrap(), (0.0, 1.0));
            for w in pts.windows(2) {
                assert!(w[1].0 < w[0].0 && w[1].1 > w[0].1, "p = {p}: {w:?}");
            }
            for &(x, y) in &pts {
                let f = x.powf(2.0 * p) + y.powf(2.0 * p);
                assert!((f - 1.0).abs() < 1e-14, "p = {p}: f = {f}");
            }
        }
    }

    #[test]
    fn superball_edges_and_faces_are_both_sampled() {
        // p = 4: without the turning-angle term the corner (|x| ≈ |y|) would get few points
        let pts = superellipse_quadrant(4.0, SHAPE_QUADRANT_POINTS);
        let corner = pts
            .iter()
            .filter(|(x, y)| x.min(*y) > 0.8 * x.max(*y))
            .count();
        let face = pts.iter().filter(|(x, y)| x.min(*y) < 0.5).count();
        assert!(corner >= 3, "{pts:?}");
        assert!(face >= 5, "{pts:?}");
        let gaps: Vec<f64> = pts
            .windows(2)
            .map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1))
            .collect();
        let (lo, hi) = gaps
            .iter()
            .fold((f64::MAX, 0.0f64), |(l, h), &g| (l.min(g), h.max(g)));
        assert!(hi < 0.25 && hi / lo < 4.0, "{gaps:?}");
    }

    /// Vertices on the surface, the mesh closed, outward-wound and close to the body's volume.
    #[test]
    fn surface_mesh_is_closed_outward_and_exact() {
        for s in [
            spec(0.6, [1.0, 1.0, 1.0]),
            spec(1.5, [0.8, 1.0, 1.25]),
            spec(4.0, [1.0, 1.0, 1.0]),
            spec(0.75, [1.0, 1.0, 3.0]),
        ] {
            let shape = Shape::try_from(s).unwrap();
            let q = SHAPE_QUADRANT_POINTS;
            let (v, t) = surface_mesh(&s, q);
            assert_eq!(v.len(), 4 * q * (2 * q - 1) + 2);
            assert_eq!(t.len(), 8 * q * (2 * q - 1));
            for x in &v {
                let f = shape.f(&Vector3::from(*x));
                assert!((f - 1.0).abs() < 1e-13, "p = {}: f = {f} at {x:?}", s.p);
            }
            // closed: every edge is used once in each direction
            let mut edges = std::collections::HashMap::new();
            for tri in &t {
                for k in 0..3 {
                    *edges.entry((tri[k], tri[(k + 1) % 3])).or_insert(0) += 1;
                }
            }
            for (&(i, j), &count) in &edges {
                assert_eq!(count, 1);
                assert_eq!(edges.get(&(j, i)), Some(&1), "edge {i}-{j} unmatched");
            }
            // outward: each triangle's normal points away from the centre (the body is convex)
            let mut volume = 0.0;
            for tri in &t {
                let [a, b, c] = tri.map(|i| Vector3::from(v[i]));
                let normal = (b - a).cross(&(c - a));
                assert!(
                    normal.dot(&(a + b + c)) > 0.0,
                    "p = {}: inward {tri:?}",
                    s.p
                );
                volume += a.dot(&b.cross(&c)) / 6.0;
            }
            let rel = volume / shape.volume() - 1.0;
            assert!(rel < 0.0 && rel > -0.02, "p = {}: volume off by {rel}", s.p);
        }
    }

    #[test]
    fn type_shape_is_an_ellipsoid_for_p_1_else_a_convex_polyhedron() {
        let e = type_shape(&spec(1.0, [0.3, 1.0, 1.0]));
        assert_eq!(
            e,
            json!({"type": "Ellipsoid", "a": 0.3, "b": 1.0, "c": 1.0})
        );
        let s = spec(1.5, [0.8, 1.0, 1.25]);
        let c = type_shape(&s);
        assert_eq!(c["type"], "ConvexPolyhedron");
        assert_eq!(c["rounding_radius"], 0.0);
        let vertices: Vec<[f64; 3]> = serde_json::from_value(c["vertices"].clone()).unwrap();
        assert_eq!(vertices, surface_mesh(&s, SHAPE_QUADRANT_POINTS).0);
        assert_eq!(c.as_object().unwrap().len(), 3);
    }

    #[test]
    fn header_strings_are_cut_to_63_bytes_at_a_character_boundary() {
        assert_eq!(&fixed_string("hoomd")[..6], b"hoomd\0");
        let long = "é".repeat(40); // 80 bytes
        let f = fixed_string(&long);
        assert_eq!(&f[..62], "é".repeat(31).as_bytes());
        assert_eq!(&f[62..], &[0, 0]);
    }
}
