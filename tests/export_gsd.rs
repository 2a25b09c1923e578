//! The GSD export read back by a reader of its own (header, index, namelist, chunks, written
//! from the GSD 2.x file-layer specification, not from the writer): every chunk holds what the
//! packing says, to float32 where the HOOMD schema stores float32; bad input is an error that
//! writes nothing.

mod support;
use support::{random_packing, shapes};

use nalgebra::UnitQuaternion;
use superjam::geometry::{Pose, Shape};
use superjam::io::gsd::{surface_mesh, type_shape, SHAPE_QUADRANT_POINTS};
use superjam::io::{gsd_bytes, write_gsd, Packing, PackingError, ProtocolRecord};

/// One chunk of a GSD file as its index entry describes it.
#[derive(Debug)]
struct Chunk {
    name: String,
    frame: u64,
    n: u64,
    m: u32,
    ty: u8,
    data: Vec<u8>,
}

#[derive(Debug)]
struct GsdFile {
    gsd_version: u32,
    schema_version: u32,
    application: String,
    schema: String,
    chunks: Vec<Chunk>,
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().unwrap())
}
fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}
fn c_string(b: &[u8]) -> String {
    let end = b.iter().position(|&c| c == 0).expect("NUL-terminated");
    String::from_utf8(b[..end].to_vec()).unwrap()
}
fn type_size(ty: u8) -> usize {
    match ty {
        1 | 5 => 1,
        2 | 6 => 2,
        3 | 7 | 9 => 4,
        4 | 8 | 10 => 8,
        other => panic!("unknown GSD type {other}"),
    }
}

/// Parses a GSD 2.x file, checking the layout rules a reader relies on as it goes.
fn read_gsd(b: &[u8]) -> GsdFile {
    assert!(b.len() >= 256);
    assert_eq!(u64_at(b, 0), 0x65DF_65DF_65DF_65DF, "magic");
    let index_location = u64_at(b, 8) as usize;
    let index_entries = u64_at(b, 16) as usize;
    let namelist_location = u64_at(b, 24) as usize;
    let namelist_bytes = 64 * u64_at(b, 32) as usize;
    let schema_version = u32_at(b, 40);
    let gsd_version = u32_at(b, 44);
    let application = c_string(&b[48..112]);
    let schema = c_string(&b[112..176]);
    assert!(
        b[176..256].iter().all(|&c| c == 0),
        "reserved bytes are zero"
    );
    assert!(index_location + 32 * index_entries <= b.len());
    assert!(namelist_location + namelist_bytes <= b.len());

    // namelist: NUL-separated names, the first empty name ends it, the block ends in NUL
    let namelist = &b[namelist_location..namelist_location + namelist_bytes];
    assert_eq!(*namelist.last().unwrap(), 0);
    let mut names = Vec::new();
    let mut at = 0;
    while at < namelist.len() && namelist[at] != 0 {
        let name = c_string(&namelist[at..]);
        at += name.len() + 1;
        names.push(name);
    }

    // index: entries up to the first with location 0
    let mut chunks = Vec::new();
    let mut last_key = None;
    for k in 0..index_entries {
        let e = index_location + 32 * k;
        let location = u64_at(b, e + 16) as usize;
        if location == 0 {
            break;
        }
        let (frame, n, m) = (u64_at(b, e), u64_at(b, e + 8), u32_at(b, e + 24));
        let id = u16::from_le_bytes([b[e + 28], b[e + 29]]);
        let (ty, flags) = (b[e + 30], b[e + 31]);
        assert_eq!(flags, 0);
        assert!(m > 0);
        assert!((frame as usize) < index_entries);
        let key = (frame, id);
        assert!(
            last_key.is_none_or(|l| l < key),
            "index sorted by (frame, id)"
        );
        last_key = Some(key);
        let size = n as usize * m as usize * type_size(ty);
        assert!(location + size <= b.len(), "chunk inside the file");
        chunks.push(Chunk {
            name: names[id as usize].clone(),
            frame,
            n,
            m,
            ty,
            data: b[location..location + size].to_vec(),
        });
    }
    GsdFile {
        gsd_version,
        schema_version,
        application,
        schema,
        chunks,
    }
}

impl GsdFile {
    fn chunk(&self, name: &str) -> &Chunk {
        self.chunks.iter().find(|c| c.name == name).unwrap()
    }
}

impl Chunk {
    fn f32s(&self) -> Vec<f32> {
        assert_eq!(self.ty, 9, "{}: float32", self.name);
        self.data
            .chunks(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect()
    }
    fn u32s(&self) -> Vec<u32> {
        assert_eq!(self.ty, 3, "{}: uint32", self.name);
        self.data
            .chunks(4)
            .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
            .collect()
    }
    /// int8 rows of NUL-padded strings.
    fn strings(&self) -> Vec<String> {
        assert_eq!(self.ty, 5, "{}: int8", self.name);
        self.data
            .chunks(self.m as usize)
            .map(|row| {
                let s = c_string(row);
                assert!(row[s.len()..].iter().all(|&c| c == 0), "NUL padding");
                s
            })
            .collect()
    }
}

/// The expected position of a centre: wrapped into [0, L), shifted by −L/2, in float32, with
/// float32's L/2 (reachable by rounding) taken as its periodic image −L/2.
fn expected_position(x: f64, l: f64) -> f32 {
    let w = x.rem_euclid(l);
    let w = if w >= l { w - l } else { w };
    let v = (w - l / 2.0) as f32;
    let half = l as f32 / 2.0;
    if v >= half {
        -half
    } else {
        v
    }
}

#[test]
fn every_chunk_holds_what_the_packing_says() {
    let dir = tempfile::tempdir().unwrap();
    for (i, shape) in shapes().into_iter().enumerate() {
        let l = 7.25 + 0.1 * i as f64;
        let p = random_packing(shape, 40, 10 + i as u64, l, 0.2);
        let path = dir.path().join(format!("p{i}.gsd"));
        write_gsd(&p, &path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(bytes, gsd_bytes(&p).unwrap(), "deterministic");
        let f = read_gsd(&bytes);
        assert_eq!(f.gsd_version, 2 << 16, "GSD 2.0");
        assert_eq!(f.schema, "hoomd");
        assert_eq!(f.schema_version, 1 << 16 | 4, "HOOMD schema 1.4");
        assert_eq!(
            f.application,
            format!("superjam {}", superjam::ENGINE_VERSION)
        );
        let names: Vec<&str> = f.chunks.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "configuration/step",
                "configuration/dimensions",
                "configuration/box",
                "particles/N",
                "particles/types",
                "particles/typeid",
                "particles/position",
                "particles/orientation",
                "particles/type_shapes",
            ]
        );
        assert!(f.chunks.iter().all(|c| c.frame == 0));
        // the chunks fill the end of the file, in index order, without gaps
        let data: usize = f.chunks.iter().map(|c| c.data.len()).sum();
        let tail: Vec<u8> = f.chunks.iter().flat_map(|c| c.data.clone()).collect();
        assert_eq!(&bytes[bytes.len() - data..], tail.as_slice());

        let step = f.chunk("configuration/step");
        assert_eq!((step.ty, step.n, step.m), (4, 1, 1));
        assert_eq!(step.data, 0u64.to_le_bytes());
        let dims = f.chunk("configuration/dimensions");
        assert_eq!(
            (dims.ty, dims.n, dims.m, dims.data.as_slice()),
            (1, 1, 1, &[3u8][..])
        );
        let lf = l as f32;
        let b = f.chunk("configuration/box");
        assert_eq!((b.n, b.m), (6, 1));
        assert_eq!(b.f32s(), [lf, lf, lf, 0.0, 0.0, 0.0]);
        assert_eq!(f.chunk("particles/N").u32s(), [40]);
        let types = f.chunk("particles/types");
        assert_eq!((types.n, types.m), (1, 3));
        assert_eq!(types.strings(), ["SE"]);
        let typeid = f.chunk("particles/typeid");
        assert_eq!((typeid.n, typeid.m), (40, 1));
        assert_eq!(typeid.u32s(), vec![0; 40]);

        let poses = p.poses();
        let pos = f.chunk("particles/position");
        assert_eq!((pos.n, pos.m), (40, 3));
        let pos = pos.f32s();
        let expected: Vec<f32> = poses
            .iter()
            .flat_map(|q| q.center.iter().map(|&x| expected_position(x, l)))
            .collect();
        assert_eq!(pos, expected);
        assert!(pos.iter().all(|&x| (-lf / 2.0..lf / 2.0).contains(&x)));
        // within float32 rounding of the exact wrapped centre
        for (x, pose) in pos.chunks(3).zip(&poses) {
            for k in 0..3 {
                let d = (x[k] as f64 - (pose.center[k] - l / 2.0)).rem_euclid(l);
                assert!(d.min(l - d) < 5e-7, "{x:?} vs {:?}", pose.center);
            }
        }
        let ori = f.chunk("particles/orientation");
        assert_eq!((ori.n, ori.m), (40, 4));
        let expected: Vec<f32> = poses
            .iter()
            .flat_map(|q| q.wxyz().map(|v| v as f32))
            .collect();
        assert_eq!(ori.f32s(), expected, "(w, x, y, z)");
        for q in ori.f32s().chunks(4) {
            let norm: f32 = q.iter().map(|v| v * v).sum::<f32>().sqrt();
            assert!((norm - 1.0).abs() < 1e-6);
        }

        let shapes = f.chunk("particles/type_shapes");
        assert_eq!(shapes.n, 1);
        let json = &shapes.strings()[0];
        assert_eq!(
            shapes.m as usize,
            json.len() + 1,
            "one NUL, no more padding"
        );
        let v: serde_json::Value = serde_json::from_str(json).unwrap();
        assert_eq!(v, type_shape(&p.shape));
        let [a, bb, c] = p.shape.axes;
        if p.shape.p == 1.0 {
            assert_eq!(
                v,
                serde_json::json!({"type": "Ellipsoid", "a": a, "b": bb, "c": c})
            );
        } else {
            assert_eq!(v["type"], "ConvexPolyhedron");
            assert_eq!(v["rounding_radius"], 0.0);
            let vertices: Vec<[f64; 3]> = serde_json::from_value(v["vertices"].clone()).unwrap();
            let q = SHAPE_QUADRANT_POINTS;
            assert_eq!(vertices.len(), 4 * q * (2 * q - 1) + 2);
            assert_eq!(vertices, surface_mesh(&p.shape, q).0, "exact f64 in JSON");
            for x in &vertices {
                let f = shape.f(&(*x).into());
                assert!((f - 1.0).abs() < 1e-13, "{x:?}: f = {f}");
            }
            for (k, semi) in [a, bb, c].into_iter().enumerate() {
                let reach = vertices.iter().map(|x| x[k].abs()).fold(0.0, f64::max);
                assert_eq!(reach, semi, "axis {k}");
            }
        }
    }
}

/// A centre whose shifted coordinate rounds up to float32's L/2 is written as −L/2, its image.
#[test]
fn a_coordinate_rounding_to_half_the_box_becomes_its_periodic_image() {
    let shape = Shape::sphere(0.1).unwrap();
    let l = 1.0;
    let poses = [
        Pose::new(
            [1.0 - 1e-12, -1e-300, 0.5].into(),
            UnitQuaternion::identity(),
        ),
        Pose::new([0.25, 2.0, -0.75].into(), UnitQuaternion::identity()),
    ];
    let p = Packing::new(&shape, l, 1, ProtocolRecord::new("protocol1"), &poses);
    let f = read_gsd(&gsd_bytes(&p).unwrap());
    assert_eq!(
        f.chunk("particles/position").f32s(),
        [-0.5, -0.5, 0.0, -0.25, -0.5, -0.25]
    );
}

#[test]
fn bad_input_is_an_error_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let good = random_packing(Shape::new(1.5, [1.0, 1.0, 1.0]).unwrap(), 5, 1, 6.0, 0.2);
    let path = dir.path().join("bad.gsd");
    let check = |p: &Packing, want: fn(&PackingError) -> bool| {
        let err = write_gsd(p, &path).unwrap_err();
        assert!(want(&err), "{err}");
        assert!(!path.exists());
    };
    let mut p = good.clone();
    p.n = 6;
    check(&p, |e| {
        matches!(e, PackingError::CountMismatch { n: 6, .. })
    });
    let mut p = good.clone();
    p.particles[2].center[1] = f64::NAN;
    check(&p, |e| {
        matches!(e, PackingError::NonFiniteCenter { index: 2, .. })
    });
    let mut p = good.clone();
    p.particles[4].quat_wxyz = [0.0; 4];
    check(&p, |e| {
        matches!(e, PackingError::BadQuaternion { index: 4, .. })
    });
    let mut p = good.clone();
    p.shape.p = 5.0;
    check(&p, |e| matches!(e, PackingError::Shape(_)));
    // valid packings whose box float32 cannot hold
    for l in [1e39, 1e-39, 1e-50] {
        let mut p = good.clone();
        p.box_length = l;
        check(&p, |e| matches!(e, PackingError::BoxNotFloat32(_)));
    }
}
