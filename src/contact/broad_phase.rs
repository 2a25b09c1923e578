//! Broad phase: which pairs of a periodic packing can touch.
//!
//! A Verlet list with a skin: pairs are found with a cell list on the centres (cells at least the
//! interaction cutoff 2R + skin wide, R the bounding radius) and kept if their oriented bounding
//! boxes, inflated by half the skin each, overlap (separating-axis test). The box [−a, a] × [−b, b]
//! × [−c, c] contains the superellipsoid for every p, and for elongated or flattened particles it
//! rejects most pairs the bounding spheres admit. Where the cell search would visit every cell
//! from every particle (a box of three or fewer cells a side, such as N = 400 particles of
//! aspect ratio 3) and the cutoff is below half the box, each pair is tested once at its
//! nearest image instead: the same tests, so the same list, without the cell walk (a quarter
//! less time per build). Each pair carries its periodic image shift, so
//! boxes smaller than twice the cutoff (several images in range) are handled exactly. The list
//! stays valid while no point of any particle has moved by more than half the skin:
//! |Δr| + R |Δθ| ≤ skin/2.

use crate::geometry::{PeriodicBox, Shape};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// A pair (i ≤ j) and the image of j it interacts with: r_ij = r_i − (r_j + shift L).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct PairImage {
    pub i: u32,
    pub j: u32,
    pub shift: [i8; 3],
}

impl PairImage {
    /// The lattice vector shift · L.
    #[inline]
    pub fn offset(&self, length: f64) -> Vector3<f64> {
        Vector3::new(
            self.shift[0] as f64,
            self.shift[1] as f64,
            self.shift[2] as f64,
        ) * length
    }
}

/// Whether two oriented boxes overlap: half-extents `ha`, `hb`, rotations (body → lab) `ra`, `rb`,
/// centre of b minus centre of a `t` ([`obb_separation`] finds no separating axis).
pub fn obb_overlap(
    ha: &Vector3<f64>,
    ra: &Matrix3<f64>,
    hb: &Vector3<f64>,
    rb: &Matrix3<f64>,
    t: &Vector3<f64>,
) -> bool {
    obb_separation(ha, ra, hb, rb, t).is_none()
}

/// The 15-axis separating-axis test of two oriented boxes (Gottschalk et al. 1996), with a small
/// absolute tolerance against parallel edges: `None` if they overlap, otherwise a lower bound on
/// their distance, the gap along the first separating axis found (for the edge axes a_i × b_j,
/// of length ≤ 1, the unnormalised gap, which is smaller).
pub fn obb_separation(
    ha: &Vector3<f64>,
    ra: &Matrix3<f64>,
    hb: &Vector3<f64>,
    rb: &Matrix3<f64>,
    t: &Vector3<f64>,
) -> Option<f64> {
    // b's axes and t in a's frame
    let c = ra.transpose() * rb;
    let tt = ra.transpose() * t;
    let eps = 1e-12 * (ha.max() + hb.max());
    let ac = c.map(|x| x.abs() + 1e-12);
    let gap = |d: f64, reach: f64| {
        let g = d.abs() - (reach + eps);
        (g > 0.0).then_some(g)
    };
    // a's axes
    for i in 0..3 {
        let rb_proj = hb[0] * ac[(i, 0)] + hb[1] * ac[(i, 1)] + hb[2] * ac[(i, 2)];
        if let Some(g) = gap(tt[i], ha[i] + rb_proj) {
            return Some(g);
        }
    }
    // b's axes
    for j in 0..3 {
        let ra_proj = ha[0] * ac[(0, j)] + ha[1] * ac[(1, j)] + ha[2] * ac[(2, j)];
        let tj = tt[0] * c[(0, j)] + tt[1] * c[(1, j)] + tt[2] * c[(2, j)];
        if let Some(g) = gap(tj, ra_proj + hb[j]) {
            return Some(g);
        }
    }
    // cross products a_i × b_j
    for i in 0..3 {
        let (i1, i2) = ((i + 1) % 3, (i + 2) % 3);
        for j in 0..3 {
            let (j1, j2) = ((j + 1) % 3, (j + 2) % 3);
            let ra_proj = ha[i1] * ac[(i2, j)] + ha[i2] * ac[(i1, j)];
            let rb_proj = hb[j1] * ac[(i, j2)] + hb[j2] * ac[(i, j1)];
            let d = tt[i2] * c[(i1, j)] - tt[i1] * c[(i2, j)];
            if let Some(g) = gap(d, ra_proj + rb_proj) {
                return Some(g);
            }
        }
    }
    None
}

/// d = min |q ∓ q0| of two unit quaternions: the rotation between them turns by
/// θ = 4 asin(d/2) ≤ π d.
pub fn quaternion_distance(q: &UnitQuaternion<f64>, q0: &UnitQuaternion<f64>) -> f64 {
    let (a, b) = (q.quaternion().coords, q0.quaternion().coords);
    (a - b).norm().min((a + b).norm())
}

/// The pair list of a packing, with the reference state it is valid around.
#[derive(Clone, Debug)]
pub struct NeighborList {
    pub pairs: Vec<PairImage>,
    skin: f64,
    radius: f64,
    length: f64,
    ref_centers: Vec<Vector3<f64>>,
    ref_orient: Vec<UnitQuaternion<f64>>,
}

impl NeighborList {
    /// Builds the list for particles of `shape` at `centers` (anywhere; they are assigned to cells
    /// by their wrapped positions) with orientations `orient`, in `pbc`, with `skin` (length).
    pub fn build(
        shape: &Shape,
        pbc: &PeriodicBox,
        centers: &[Vector3<f64>],
        orient: &[UnitQuaternion<f64>],
        skin: f64,
    ) -> NeighborList {
        let radius = shape.bounding_radius();
        let l = pbc.length();
        let cutoff = 2.0 * radius + skin;
        let ncell = ((l / cutoff).floor() as i64).clamp(1, 1 << 10);
        let cell = l / ncell as f64;
        let m = (cutoff / cell).ceil() as i64;
        let wrapped: Vec<Vector3<f64>> = centers.iter().map(|x| pbc.wrap(x)).collect();
        let cell_of = |x: &Vector3<f64>| -> [i64; 3] {
            let f = |v: f64| ((v / cell).floor() as i64).clamp(0, ncell - 1);
            [f(x.x), f(x.y), f(x.z)]
        };
        let half = shape.axes().add_scalar(0.5 * skin);
        let rots: Vec<Matrix3<f64>> = orient
            .iter()
            .map(|q| q.to_rotation_matrix().into_inner())
            .collect();
        let mut pairs = vec![];
        // j's image `shift` (in box lengths) as a candidate partner of i
        let mut consider = |i: usize, j: usize, shift: [i8; 3]| {
            let off = Vector3::new(shift[0] as f64, shift[1] as f64, shift[2] as f64) * l;
            let t = (wrapped[j] + off) - wrapped[i];
            if t.norm() >= cutoff {
                return;
            }
            if obb_overlap(&half, &rots[i], &half, &rots[j], &t) {
                // stored relative to the caller's (possibly unwrapped) centres
                let fix = (wrapped[j] - centers[j]) - (wrapped[i] - centers[i]);
                let s = (off + fix).map(|v| (v / l).round() as i8);
                pairs.push(PairImage {
                    i: i as u32,
                    j: j as u32,
                    shift: [s.x, s.y, s.z],
                });
            }
        };
        if 2 * m + 1 >= ncell && cutoff < 0.5 * l {
            // The search would visit every cell from every particle (a small box: N = 400
            // elongated particles), and a pair has at most one image in range, the nearest one
            // (cutoff < l/2), which the cell search also tests: every pair i < j is tested
            // directly at that image (the same t, so the same list) without the cell walk. The
            // cell search's other images of a pair, and its self-images, are out of range.
            let nearest = |d: f64| -> i8 { (d > 0.5 * l) as i8 - (d < -0.5 * l) as i8 };
            // a prefilter on the nearest-image distance, with a margin far above its rounding,
            // before the exact test of `consider`
            let reach2 = cutoff * cutoff * (1.0 + 1e-9);
            for (i, wi) in wrapped.iter().enumerate() {
                for (j, wj) in wrapped.iter().enumerate().skip(i + 1) {
                    let d = wi - wj;
                    let a = d.map(|v| {
                        let v = v.abs();
                        v.min(l - v)
                    });
                    // (a non-finite centre goes on to `consider`, as in the cell search)
                    let r2 = a.norm_squared();
                    if r2 <= reach2 || r2.is_nan() {
                        consider(i, j, [nearest(d.x), nearest(d.y), nearest(d.z)]);
                    }
                }
            }
        } else {
            let nc = ncell as usize;
            let mut heads: Vec<Vec<u32>> = vec![vec![]; nc * nc * nc];
            for (k, x) in wrapped.iter().enumerate() {
                let c = cell_of(x);
                heads[(c[0] as usize * nc + c[1] as usize) * nc + c[2] as usize].push(k as u32);
            }
            for (i, wi) in wrapped.iter().enumerate() {
                let ci = cell_of(wi);
                for dx in -m..=m {
                    for dy in -m..=m {
                        for dz in -m..=m {
                            let c = [ci[0] + dx, ci[1] + dy, ci[2] + dz];
                            let cw = c.map(|v| v.rem_euclid(ncell));
                            let shift = [0, 1, 2].map(|a| c[a].div_euclid(ncell) as i8);
                            let index =
                                (cw[0] as usize * nc + cw[1] as usize) * nc + cw[2] as usize;
                            for &j in &heads[index] {
                                let j = j as usize;
                                // each interaction once: i < j, or a self-image with a positive
                                // shift
                                if j < i || (j == i && shift <= [0, 0, 0]) {
                                    continue;
                                }
                                consider(i, j, shift);
                            }
                        }
                    }
                }
            }
        }
        pairs.sort_unstable();
        NeighborList {
            pairs,
            skin,
            radius,
            length: l,
            ref_centers: centers.to_vec(),
            ref_orient: orient.to_vec(),
        }
    }

    /// True if some particle has moved (|Δr| + R|Δθ|) by more than half the skin since the build,
    /// or the box changed: the list may then miss a pair.
    pub fn needs_rebuild(
        &self,
        pbc: &PeriodicBox,
        centers: &[Vector3<f64>],
        orient: &[UnitQuaternion<f64>],
    ) -> bool {
        if pbc.length() != self.length || centers.len() != self.ref_centers.len() {
            return true;
        }
        centers
            .iter()
            .zip(&self.ref_centers)
            .zip(orient.iter().zip(&self.ref_orient))
            .any(|((x, x0), (q, q0))| {
                let dx = (x - x0).norm();
                // the rotation angle is θ = 4 asin(d/2) ≤ π d, d = min |q ∓ q0|: the exact
                // angle (an atan2) only when the cheap bound cannot decide
                let d = quaternion_distance(q, q0);
                dx + self.radius * std::f64::consts::PI * d > 0.5 * self.skin
                    && dx + self.radius * q.angle_to(q0) > 0.5 * self.skin
            })
    }

    pub fn skin(&self) -> f64 {
        self.skin
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::{contact, SolverSettings};
    use crate::geometry::{random_orientation, Pose};
    use rand::{RngExt, SeedableRng};

    /// The list is exactly the pairs whose nearest-image centres are within the cutoff and
    /// whose inflated boxes overlap, found by brute force over all pairs and images: in a box
    /// of 2.5 and 3.2 cutoffs (the direct pair loop; the cell search would test two images of each
    /// pair in the first, one in the second) and of 6.3 (the cell search), with centres
    /// left unwrapped by up to a box length (their shifts refer to the centres as given).
    #[test]
    fn list_is_the_brute_force_list_by_either_search() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let shape = Shape::new(0.85, [0.7, 1.0, 2.0]).unwrap();
        let skin = 0.21;
        let cutoff = 2.0 * shape.bounding_radius() + skin;
        for (length, n) in [
            (2.5 * cutoff, 150),
            (3.2 * cutoff, 300),
            (6.3 * cutoff, 700),
        ] {
            let pbc = PeriodicBox::new(length).unwrap();
            let centers: Vec<Vector3<f64>> = (0..n)
                .map(|_| Vector3::from_fn(|_, _| (rng.random::<f64>() * 3.0 - 1.0) * length))
                .collect();
            let orient: Vec<_> = (0..n).map(|_| random_orientation(&mut rng)).collect();
            let list = NeighborList::build(&shape, &pbc, &centers, &orient, skin);
            let wrapped: Vec<_> = centers.iter().map(|x| pbc.wrap(x)).collect();
            let half = shape.axes().add_scalar(0.5 * skin);
            let rot = |k: usize| orient[k].to_rotation_matrix().into_inner();
            let mut expected = vec![];
            for i in 0..n {
                for j in i + 1..n {
                    for sx in -1i8..=1 {
                        for sy in -1i8..=1 {
                            for sz in -1i8..=1 {
                                let off = Vector3::new(sx as f64, sy as f64, sz as f64) * length;
                                let t = (wrapped[j] + off) - wrapped[i];
                                if t.norm() < cutoff
                                    && obb_overlap(&half, &rot(i), &half, &rot(j), &t)
                                {
                                    let fix = (wrapped[j] - centers[j]) - (wrapped[i] - centers[i]);
                                    let s = (off + fix).map(|v| (v / length).round() as i8);
                                    expected.push(PairImage {
                                        i: i as u32,
                                        j: j as u32,
                                        shift: [s.x, s.y, s.z],
                                    });
                                }
                            }
                        }
                    }
                }
            }
            expected.sort_unstable();
            assert!(
                expected.len() > n,
                "{} pairs for {n} particles",
                expected.len()
            );
            assert_eq!(list.pairs, expected, "box {length}");
        }
    }

    /// Every pair with η < 1 (found by brute force over all images) is in the list, for
    /// elongated particles in a box smaller than twice their length (several images in range).
    #[test]
    fn list_contains_every_overlapping_pair_including_multiple_images() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let shape = Shape::new(1.5, [0.5, 0.5, 4.0]).unwrap();
        let pbc = PeriodicBox::new(9.0).unwrap();
        let n = 24;
        let centers: Vec<Vector3<f64>> = (0..n)
            .map(|_| {
                Vector3::new(
                    rng.random::<f64>() * 9.0,
                    rng.random::<f64>() * 9.0,
                    rng.random::<f64>() * 9.0 - 9.0,
                )
            })
            .collect();
        let orient: Vec<_> = (0..n).map(|_| random_orientation(&mut rng)).collect();
        let list = NeighborList::build(&shape, &pbc, &centers, &orient, 0.3);
        let s = SolverSettings::default();
        let mut found = 0;
        for i in 0..n {
            for j in i..n {
                for sx in -2i8..=2 {
                    for sy in -2i8..=2 {
                        for sz in -2i8..=2 {
                            let shift = [sx, sy, sz];
                            if i == j && shift <= [0, 0, 0] {
                                continue;
                            }
                            let p = PairImage {
                                i: i as u32,
                                j: j as u32,
                                shift,
                            };
                            let cj = centers[j] + p.offset(9.0);
                            let c = contact(
                                &shape,
                                &Pose::new(centers[i], orient[i]),
                                &shape,
                                &Pose::new(cj, orient[j]),
                                &s,
                                None,
                            )
                            .unwrap();
                            if c.eta < 1.0 {
                                found += 1;
                                assert!(list.pairs.contains(&p), "missing {p:?} (eta {})", c.eta);
                            }
                        }
                    }
                }
            }
        }
        assert!(found > 10, "test too easy: {found} overlaps");
        assert!(
            list.pairs.len() < n * n,
            "list not selective: {}",
            list.pairs.len()
        );
    }

    #[test]
    fn obb_separation() {
        let i = Matrix3::identity();
        let h = Vector3::new(1.0, 1.0, 1.0);
        assert!(obb_overlap(&h, &i, &h, &i, &Vector3::new(1.9, 0.0, 0.0)));
        assert!(!obb_overlap(&h, &i, &h, &i, &Vector3::new(2.1, 0.0, 0.0)));
        // rotated 45° about z: corner reaches √2
        let r =
            *nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_4)
                .matrix();
        assert!(obb_overlap(&h, &i, &h, &r, &Vector3::new(2.3, 0.0, 0.0)));
        assert!(!obb_overlap(&h, &i, &h, &r, &Vector3::new(2.5, 0.0, 0.0)));
    }
}
