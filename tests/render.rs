//! The renderer against closed forms: a particle's silhouette area is the area of its projection
//! (a superellipse for an unrotated superellipsoid seen down an axis), periodic images and cuts
//! fill the box, the picture does not depend on the thread count, and bad requests are refused.

use nalgebra::{UnitQuaternion, Vector3};
use superjam::geometry::shape::ln_gamma;
use superjam::geometry::{Pose, Shape};
use superjam::io::{Packing, ProtocolRecord};
use superjam::render::{render, Boundary, Coloring, Options, RenderError, RenderStats, View};

fn packing(shape: &Shape, l: f64, poses: &[Pose]) -> Packing {
    Packing::new(shape, l, 0, ProtocolRecord::new("test"), poses)
}

/// Area of the superellipse |x/a|^n + |y/b|^n ≤ 1: 4ab Γ(1 + 1/n)² / Γ(1 + 2/n).
fn superellipse_area(n: f64, a: f64, b: f64) -> f64 {
    4.0 * a * b * (2.0 * ln_gamma(1.0 + 1.0 / n) - ln_gamma(1.0 + 2.0 / n)).exp()
}

/// Image side of the area tests.
const SIDE: u32 = 1000;

/// The area (length units²) the particles of `pk` cover in a SIDE × SIDE picture, from the
/// covered pixels (box edges excluded) and the projection the render reports.
fn area_seen(
    pk: &Packing,
    view: View,
    boundary: Boundary,
    slab: Option<f64>,
) -> (f64, RenderStats) {
    let opts = Options {
        view,
        boundary,
        slab,
        width: SIDE,
        height: SIDE,
    };
    let out = render(pk, &Coloring::Uniform, &opts).unwrap();
    assert_eq!(out.stats.unconverged, 0);
    let s = out.stats.pixels_per_unit;
    (
        out.stats.coverage * (SIDE * SIDE) as f64 / (s * s),
        out.stats,
    )
}

#[test]
fn silhouettes_have_the_projected_area() {
    let l = 10.0;
    // Round, cube-like, sharp-tipped, and at the largest aspect ratio (ASPECT_MAX seen side-on):
    // the corners of the supported range.
    let thin = 4.0 / superjam::geometry::ASPECT_MAX;
    for (p, a, b, c) in [
        (1.0, 2.0, 2.0, 1.0),
        (4.0, 2.0, 2.0, 1.0),
        (0.6, 3.0, 2.0, 1.0),
        (2.5, 1.0, 3.0, 1.0),
        (4.0, 4.0, thin, thin),
        (0.6, 4.0, thin, 1.0),
    ] {
        let shape = Shape::new(p, [a, b, c]).unwrap();
        let pk = packing(&shape, l, &[Pose::at(Vector3::repeat(5.0))]);
        let (got, stats) = area_seen(&pk, View::Z, Boundary::Wrap, None);
        let want = superellipse_area(2.0 * p, a, b);
        // Rounding of the outline: the discrepancy is a fraction of the outline's length in
        // pixels (≤ 2π max(a, b) s) and averages out; 1/4 of it is a generous bound.
        let s = stats.pixels_per_unit;
        let outline_px = 2.0 * std::f64::consts::PI * a.max(b) * s;
        assert!(
            (got - want).abs() * s * s < 0.25 * outline_px,
            "p {p} ({a}, {b}): area {got}, want {want}"
        );
    }
}

#[test]
fn a_rotated_ellipsoid_projects_to_its_ellipse() {
    // An ellipsoid with semi-axes (3, 1, 1) rotated by 90° about z lies along y: seen down z it
    // is the ellipse of semi-axes 1 (x) and 3 (y), down x the ellipse 3 (y) by 1 (z), and down y
    // a circle of radius 1.
    let shape = Shape::new(1.0, [3.0, 1.0, 1.0]).unwrap();
    let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
    let pk = packing(&shape, 10.0, &[Pose::new(Vector3::repeat(5.0), q)]);
    for (view, want) in [
        (View::Z, std::f64::consts::PI * 3.0),
        (View::X, std::f64::consts::PI * 3.0),
        (View::Y, std::f64::consts::PI),
    ] {
        let (got, _) = area_seen(&pk, view, Boundary::Wrap, None);
        assert!(
            (got - want).abs() < 0.01 * want,
            "{view:?}: area {got}, want {want}"
        );
    }
}

#[test]
fn periodic_images_are_cut_at_the_box() {
    // One sphere of radius 1 centred on a box corner: with Clip, its 8 images cut by the box
    // show, seen down z, as the four quarter discs at the corners of the square (area π);
    // with Wrap, one whole disc at the wrapped centre (0, 0, 0), half of it outside the box.
    let shape = Shape::sphere(1.0).unwrap();
    let pk = packing(&shape, 6.0, &[Pose::at(Vector3::new(0.0, 0.0, 0.0))]);
    let (area, stats) = area_seen(&pk, View::Z, Boundary::Clip, None);
    assert_eq!(stats.images, 8);
    assert!((area - std::f64::consts::PI).abs() < 0.02, "{area}");
    let (area, stats) = area_seen(&pk, View::Z, Boundary::Wrap, None);
    assert_eq!(stats.images, 1);
    assert!((area - std::f64::consts::PI).abs() < 0.02, "{area}");
    // A slab of width 1 through the box centre holds no part of the sphere.
    let (area, _) = area_seen(&pk, View::Z, Boundary::Clip, Some(1.0));
    assert_eq!(area, 0.0);
}

#[test]
fn the_picture_does_not_depend_on_the_thread_count() {
    let shape = Shape::new(1.5, [1.0, 0.8, 1.3]).unwrap();
    let mut poses = Vec::new();
    let l = 6.0;
    for k in 0..27 {
        let c = Vector3::new((k % 3) as f64, ((k / 3) % 3) as f64, (k / 9) as f64) * 2.0
            + Vector3::repeat(0.7);
        let q = UnitQuaternion::from_euler_angles(0.3 * k as f64, 0.7, 0.1 * k as f64);
        poses.push(Pose::new(c, q));
    }
    let pk = packing(&shape, l, &poses);
    let opts = Options {
        width: 300,
        height: 260,
        ..Options::default()
    };
    let coloring = Coloring::Values {
        values: (0..27).map(|k| (k % 4 != 0).then_some(k as f64)).collect(),
        range: (0.0, 26.0),
        label: "k".into(),
    };
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| render(&pk, &coloring, &opts).unwrap())
    };
    let (a, b) = (run(1), run(3));
    assert_eq!(a.canvas, b.canvas);
    assert_eq!(a.stats, b.stats);
    assert!(a.stats.images > 27);
}

#[test]
fn bad_requests_are_refused() {
    let shape = Shape::sphere(1.0).unwrap();
    let pk = packing(&shape, 5.0, &[Pose::at(Vector3::repeat(2.0))]);
    let opts = |w, h, slab| Options {
        width: w,
        height: h,
        slab,
        ..Options::default()
    };
    assert!(matches!(
        render(&pk, &Coloring::Uniform, &opts(0, 100, None)),
        Err(RenderError::Size { .. })
    ));
    assert!(matches!(
        render(&pk, &Coloring::Uniform, &opts(100, 100_000, None)),
        Err(RenderError::Size { .. })
    ));
    assert!(matches!(
        render(&pk, &Coloring::Uniform, &opts(100, 100, Some(-1.0))),
        Err(RenderError::Slab(_))
    ));
    let wrong = Coloring::Values {
        values: vec![Some(1.0); 3],
        range: (0.0, 1.0),
        label: String::new(),
    };
    assert!(matches!(
        render(&pk, &wrong, &opts(100, 100, None)),
        Err(RenderError::Values { got: 3, n: 1 })
    ));
    let bad_range = Coloring::Values {
        values: vec![Some(1.0)],
        range: (1.0, 1.0),
        label: String::new(),
    };
    assert!(matches!(
        render(&pk, &bad_range, &opts(100, 100, None)),
        Err(RenderError::Range(_))
    ));
}
