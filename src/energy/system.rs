//! A periodic packing and its total energy U = Σ_{i<j} U_ij with the exact gradient.
//!
//! Pairs come from the broad phase (`contact::broad_phase`), each solved with a warm start from
//! its previous solution. Pairs are solved in parallel (rayon) but reduced in the fixed order of
//! the pair list, so energy and gradient have the same bits for any number of threads.
//!
//! A pair proven apart (its boxes' separating axis, or the certificate from its last normal)
//! keeps the gap of that proof, and is skipped while its particles have travelled less than the
//! gap since (`Odometer`): an exact skip, which in a jammed (0.85, 0.7, 2) packing moved by 1e-6
//! to 1e-3 per coordinate between evaluations saved 13–25% of each evaluation.
//!
//! Coordinates: per particle the centre r (3) and, unless the particles are spheres, a rotation
//! vector ξ = ℓ θ scaled by a length ℓ (physics.md), applied in the lab frame:
//! q ← exp(θ/2) ⊗ q. The gradient is ∂U/∂r = −F and ∂U/∂ξ = −τ/ℓ.

use crate::contact::broad_phase::{obb_separation, quaternion_distance, NeighborList, PairImage};
use crate::contact::{
    certainly_apart, contact_spheres, contact_update, ContactError, SolverSettings, WarmStart,
};
use crate::energy::pair::{central_interaction, interaction, Interaction};
use crate::geometry::{PeriodicBox, Pose, Shape};
use nalgebra::{UnitQuaternion, Vector3};
use rayon::prelude::*;

/// A solved overlapping pair.
#[derive(Clone, Copy, Debug)]
pub struct PairContact {
    pub pair: PairImage,
    pub eta: f64,
    /// r_ij (minimum image used).
    pub r: Vector3<f64>,
    pub interaction: Interaction,
    pub point: Vector3<f64>,
    pub normal: Vector3<f64>,
}

/// Counters of the work done, for reports and timing tables.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Counters {
    /// Total energy (and gradient) evaluations.
    pub evaluations: u64,
    /// Pair contact solves.
    pub solves: u64,
    /// Solves that needed a fallback method (counted, not errors).
    pub fallbacks: u64,
    /// Neighbour-list rebuilds.
    pub rebuilds: u64,
    /// Candidate pairs skipped as still apart by their proven-apart limit (no box test, no
    /// certificate, no solve).
    pub apart_skips: u64,
    /// Gauss–Newton preconditioner factorisations (`energy::gauss_newton`).
    pub preconditioner_builds: u64,
    /// Of those, factorisations that failed (L-BFGS then used its γI).
    pub preconditioner_failures: u64,
}

/// N particles of one shape in a cubic periodic box.
#[derive(Clone, Debug)]
pub struct System {
    pub shape: Shape,
    pub pbc: PeriodicBox,
    pub centers: Vec<Vector3<f64>>,
    pub orientations: Vec<UnitQuaternion<f64>>,
    pub settings: SolverSettings,
    /// Length ℓ scaling rotation vectors (ξ = ℓθ); default: the smallest semi-axis (the paper's a).
    pub rot_length: f64,
    pub counters: Counters,
    /// Fewest candidate pairs for which an evaluation is split across threads; `None` for the
    /// measured default (`solve_pairs`). The results are the same bits either way; tests set
    /// `Some(0)` to run the parallel loop on small systems.
    pub parallel_min_pairs: Option<usize>,
    skin: f64,
    list: Option<NeighborList>,
    warm: Vec<Option<WarmStart>>,
    /// Odometers (`Odometer`): per particle, a bound on the path its points have travelled
    /// since the list was built.
    odometer: Odometer,
    /// Per list pair, where its particles' odometers may go before it must be tested again
    /// (0: test it): proven apart with a gap g when they read o_i, o_j, it stays apart while
    /// (o_i′ − o_i) + (o_j′ − o_j) < g, i.e. o_i′ + o_j′ < o_i + o_j + g. Reset with the list.
    apart: Vec<u64>,
    /// Reused buffers (no allocation per evaluation): poses, and per chunk of the pair list
    /// the overlapping pairs it found, in list order.
    poses: Vec<Pose>,
    chunks: Vec<Chunk>,
    /// The overlapping pairs of the last evaluation, in list order.
    found: Vec<PairContact>,
}

/// Pairs per chunk of the parallel pair loop. The results do not depend on it: every pair is
/// solved independently and the chunks are joined in list order.
const CHUNK: usize = 256;

/// Fewest candidate pairs for which a superellipsoid evaluation is split across threads by
/// default (see `solve_pairs`).
const PARALLEL_MIN_PAIRS: usize = 4 * CHUNK;

/// Per particle, a bound on the path its points have travelled since the last reset, in fixed
/// point (units of 2⁻⁴⁰ length): each evaluation adds |Δr| + R π d (R the bounding radius,
/// d = min |q ∓ q′|, so that R π d ≥ R θ bounds the rotation's displacement of any point)
/// against the previous evaluation, rounded up. Integers add exactly, so a pair's travel since
/// its proof of separation is the exact difference of readings, and never underestimated.
#[derive(Clone, Debug, Default)]
struct Odometer {
    units: Vec<u64>,
    centers: Vec<Vector3<f64>>,
    orientations: Vec<UnitQuaternion<f64>>,
}

impl Odometer {
    /// Units per length: 2⁴⁰ (resolution 9e-13; a reading overflows only after 1.6e7 lengths).
    const SCALE: f64 = (1u64 << 40) as f64;
    /// Readings past this force a reset (with the list), far from overflow.
    const LIMIT: u64 = 1 << 62;

    /// All readings to zero at the current configuration.
    fn reset(&mut self, centers: &[Vector3<f64>], orient: &[UnitQuaternion<f64>]) {
        self.units.clear();
        self.units.resize(centers.len(), 0);
        self.centers.clear();
        self.centers.extend_from_slice(centers);
        self.orientations.clear();
        self.orientations.extend_from_slice(orient);
    }

    /// Adds each particle's move since the last call; false if a reading passed `LIMIT` (or the
    /// particle count changed): the caller then resets.
    fn advance(
        &mut self,
        centers: &[Vector3<f64>],
        orient: &[UnitQuaternion<f64>],
        radius: f64,
    ) -> bool {
        if centers.len() != self.units.len() {
            return false;
        }
        let mut ok = true;
        for k in 0..centers.len() {
            let d = (centers[k] - self.centers[k]).norm()
                + radius
                    * std::f64::consts::PI
                    * quaternion_distance(&orient[k], &self.orientations[k]);
            if d != 0.0 {
                // rounded up, one unit more for the rounding of d itself; a non-finite move
                // saturates, and the reset then tests every pair
                let step = if d.is_finite() {
                    ((d * Self::SCALE).ceil() as u64).saturating_add(1)
                } else {
                    u64::MAX
                };
                self.units[k] = self.units[k].saturating_add(step);
                ok &= self.units[k] < Self::LIMIT;
            }
        }
        self.centers.copy_from_slice(centers);
        self.orientations.copy_from_slice(orient);
        ok
    }

    /// A proven gap in units, rounded down, less its rounding (≈ 1e-12 of the pair's reach).
    fn gap_units(gap: f64, reach: f64) -> u64 {
        ((gap - 1e-12 * reach) * Self::SCALE).floor().max(0.0) as u64
    }
}

/// One chunk of the pair loop: the pairs, their warm starts and their apart limits.
type Job<'a> = (&'a [PairImage], &'a mut [Option<WarmStart>], &'a mut [u64]);

/// One chunk's outcome in an evaluation.
#[derive(Clone, Debug, Default)]
struct Chunk {
    contacts: Vec<PairContact>,
    solves: u64,
    fallbacks: u64,
    apart_skips: u64,
    error: Option<ContactError>,
}

impl System {
    pub fn new(
        shape: Shape,
        pbc: PeriodicBox,
        centers: Vec<Vector3<f64>>,
        orient: Vec<UnitQuaternion<f64>>,
    ) -> System {
        let a = shape.axes().min();
        System {
            shape,
            pbc,
            centers,
            orientations: orient,
            settings: SolverSettings::default(),
            rot_length: a,
            counters: Counters::default(),
            parallel_min_pairs: None,
            skin: 0.3 * a,
            list: None,
            warm: vec![],
            odometer: Odometer::default(),
            apart: vec![],
            poses: vec![],
            chunks: vec![],
            found: vec![],
        }
    }

    pub fn n(&self) -> usize {
        self.centers.len()
    }
    /// Packing fraction φ = N V / L³.
    pub fn phi(&self) -> f64 {
        self.n() as f64 * self.shape.volume() / self.pbc.volume()
    }
    /// Tangent coordinates per particle: 3 for spheres (rotations are irrelevant), else 6.
    pub fn coords_per_particle(&self) -> usize {
        if self.shape.is_sphere() {
            3
        } else {
            6
        }
    }

    /// Moves along a tangent vector (translations, then scaled rotation vectors, per particle).
    pub fn retract(&mut self, delta: &[f64]) {
        let k = self.coords_per_particle();
        for (i, d) in delta.chunks_exact(k).enumerate() {
            self.centers[i] += Vector3::new(d[0], d[1], d[2]);
            if k == 6 {
                let theta = Vector3::new(d[3], d[4], d[5]) / self.rot_length;
                // renormalised: products of unit quaternions drift off the unit sphere by
                // rounding, and a non-orthonormal rotation breaks the contact certificate
                let mut q = UnitQuaternion::from_scaled_axis(theta) * self.orientations[i];
                q.renormalize();
                self.orientations[i] = q;
            }
        }
    }

    /// Sets the box to side `length`, scaling the centres affinely (compression).
    pub fn rescale_box(&mut self, length: f64) -> Result<(), crate::geometry::BoxError> {
        self.pbc = self.pbc.rescaled_positions(length, &mut self.centers)?;
        Ok(())
    }

    /// The configuration a fraction `t` of the way from `self` to `other` (t outside [0, 1]
    /// extrapolates), for a predictor step along a branch of packings: centres linear in
    /// box-scaled coordinates (minimum image), orientations along the geodesic
    /// q(t) = (q_b q_a⁻¹)^t q_a, the box side linear in t. Everything else (settings, counters,
    /// neighbour list, warm starts) is `self`'s.
    pub fn towards(&self, other: &System, t: f64) -> Result<System, crate::geometry::BoxError> {
        let (la, lb) = (self.pbc.length(), other.pbc.length());
        let length = la + t * (lb - la);
        let mut out = self.clone();
        out.pbc = PeriodicBox::new(length)?;
        for (k, c) in out.centers.iter_mut().enumerate() {
            let (ua, ub) = (self.centers[k] / la, other.centers[k] / lb);
            let d = ub - ua;
            let d = d - d.map(f64::round);
            *c = (ua + d * t) * length;
        }
        if self.coords_per_particle() == 6 {
            for (k, q) in out.orientations.iter_mut().enumerate() {
                let rel = other.orientations[k] * self.orientations[k].inverse();
                let mut r =
                    UnitQuaternion::from_scaled_axis(rel.scaled_axis() * t) * self.orientations[k];
                r.renormalize();
                *q = r;
            }
        }
        Ok(out)
    }

    /// Wraps the centres into the box (the neighbour list is rebuilt at the next evaluation).
    pub fn wrap_centers(&mut self) {
        for x in self.centers.iter_mut() {
            *x = self.pbc.wrap(x);
        }
        self.list = None;
        self.warm.clear();
        self.apart.clear();
    }

    fn ensure_list(&mut self) {
        let stale = match &self.list {
            None => true,
            Some(l) => l.needs_rebuild(&self.pbc, &self.centers, &self.orientations),
        };
        if !stale {
            // spheres prove no pair apart (their bounding spheres are exact), so their odometers
            // stay at zero and their limits at "test"
            let radius = self.shape.bounding_radius();
            if self.shape.is_sphere()
                || self
                    .odometer
                    .advance(&self.centers, &self.orientations, radius)
            {
                return;
            }
        }
        // The list's image shifts refer to the centres as they are (not wrapped), so that a
        // minimiser restoring an earlier state keeps them consistent.
        let new = NeighborList::build(
            &self.shape,
            &self.pbc,
            &self.centers,
            &self.orientations,
            self.skin,
        );
        // carry warm starts over by pair identity (both lists sorted)
        let mut warm = vec![None; new.pairs.len()];
        if let Some(old) = &self.list {
            let (mut a, mut b) = (0, 0);
            while a < old.pairs.len() && b < new.pairs.len() {
                match old.pairs[a].cmp(&new.pairs[b]) {
                    std::cmp::Ordering::Less => a += 1,
                    std::cmp::Ordering::Greater => b += 1,
                    std::cmp::Ordering::Equal => {
                        warm[b] = self.warm[a];
                        a += 1;
                        b += 1;
                    }
                }
            }
        }
        self.warm = warm;
        self.apart.clear();
        self.apart.resize(new.pairs.len(), 0);
        self.odometer.reset(&self.centers, &self.orientations);
        self.list = Some(new);
        self.counters.rebuilds += 1;
    }

    /// Solves every candidate pair into the reusable buffer (list order), updating warm starts.
    fn solve_pairs(&mut self) -> Result<(), ContactError> {
        self.ensure_list();
        let list = self.list.as_ref().expect("built above");
        let l = self.pbc.length();
        let shape = &self.shape;
        let settings = &self.settings;
        let half = shape.axes();
        let reach = 2.0 * shape.bounding_radius();
        let sphere = shape.is_sphere();
        let closed_sphere = sphere && settings.special_cases;
        let radius = half.x;
        self.poses.clear();
        if !closed_sphere {
            self.poses.extend(
                self.centers
                    .iter()
                    .zip(&self.orientations)
                    .map(|(c, q)| Pose::new(*c, *q)),
            );
        }
        let poses = &self.poses;
        let centers = &self.centers;
        let odo = &self.odometer.units;
        // Solves one pair, updating its warm start and its apart limit in place; an overlapping
        // pair goes to `out`.
        let solve = |p: &PairImage,
                     w: &mut Option<WarmStart>,
                     apart: &mut u64,
                     out: &mut Chunk|
         -> Result<(), ContactError> {
            let (i, j) = (p.i as usize, p.j as usize);
            let cj = centers[j] + p.offset(l);
            let r = centers[i] - cj;
            if r.norm_squared() >= reach * reach {
                return Ok(());
            }
            // superellipsoids: a pair proven apart by a gap larger than its particles have moved
            // since is still apart (`apart`); then the boxes (except pairs in contact at the last
            // solve, which they would rarely reject) and the certificate from the last normal,
            // whose gaps renew the limit. (Spheres: the bounding spheres are exact.)
            let travelled = odo[i] + odo[j];
            if travelled < *apart {
                out.apart_skips += 1;
                return Ok(());
            }
            *apart = 0;
            let mut proven =
                |gap: f64| *apart = travelled.saturating_add(Odometer::gap_units(gap, reach));
            let touching = w.as_ref().is_some_and(|ws| ws.eta < 1.0);
            if !sphere && !touching {
                if let Some(gap) = obb_separation(
                    &half,
                    poses[i].rotation(),
                    &half,
                    poses[j].rotation(),
                    &(-r),
                ) {
                    proven(gap);
                    return Ok(());
                }
            }
            let c = if closed_sphere {
                // from the centres alone: no poses, and no warm start to keep
                contact_spheres(radius, &centers[i], radius, &cj)
            } else {
                let pj = poses[j].with_center(cj);
                // exact skip: a pair that was apart and whose previous normal still proves it
                // apart (η ≥ 1) needs no solve; pairs in contact go straight to the solver
                if let Some(ws) = w {
                    if !sphere && ws.eta >= 1.0 {
                        if let Some(gap) = certainly_apart(shape, &poses[i], shape, &pj, ws) {
                            proven(gap);
                            return Ok(());
                        }
                    }
                }
                contact_update(shape, &poses[i], shape, &pj, settings, w)
            };
            out.solves += 1;
            let c = c?;
            out.fallbacks += (c.diagnostics.fallbacks > 0) as u64;
            if c.eta < 1.0 {
                out.contacts.push(PairContact {
                    pair: *p,
                    eta: c.eta,
                    r,
                    interaction: if closed_sphere {
                        central_interaction(&c)
                    } else {
                        interaction(&c, &centers[i], &cj)
                    },
                    point: c.point,
                    normal: c.normal,
                });
            }
            Ok(())
        };
        // Every pair is solved even after an error (the first one in list order is returned),
        // so the warm starts left behind do not depend on how the list was split.
        let run = |(pairs, warm, apart): Job, out: &mut Chunk| {
            out.contacts.clear();
            out.solves = 0;
            out.fallbacks = 0;
            out.apart_skips = 0;
            out.error = None;
            for ((p, w), a) in pairs.iter().zip(warm.iter_mut()).zip(apart.iter_mut()) {
                if let Err(e) = solve(p, w, a, out) {
                    out.error.get_or_insert(e);
                }
            }
        };
        // In parallel only where it pays (benches/system.rs, two threads against one; the
        // timings are in docs/decisions/0006): never for the closed sphere form, whose pairs
        // cost less than rayon's hand-off, and for superellipsoid lists of ≥ 4 chunks only.
        let min_pairs = self.parallel_min_pairs.unwrap_or(if closed_sphere {
            usize::MAX
        } else {
            PARALLEL_MIN_PAIRS
        });
        let parallel = rayon::current_num_threads() > 1 && list.pairs.len() >= min_pairs;
        if parallel {
            let n_chunks = list.pairs.len().div_ceil(CHUNK);
            self.chunks.resize_with(n_chunks, Chunk::default);
            list.pairs
                .par_chunks(CHUNK)
                .zip(self.warm.par_chunks_mut(CHUNK))
                .zip(self.apart.par_chunks_mut(CHUNK))
                .zip(self.chunks.par_iter_mut())
                .for_each(|(((p, w), a), out)| run((p, w, a), out));
        } else {
            // sequential: one chunk in a plain loop, whose contacts become `found` without a copy
            self.chunks.resize_with(1, Chunk::default);
            run(
                (&list.pairs, &mut self.warm, &mut self.apart),
                &mut self.chunks[0],
            );
        }
        if let [one] = &mut self.chunks[..] {
            std::mem::swap(&mut self.found, &mut one.contacts);
        } else {
            self.found.clear();
            for c in &self.chunks {
                self.found.extend_from_slice(&c.contacts);
            }
        }
        for c in &self.chunks {
            self.counters.solves += c.solves;
            self.counters.fallbacks += c.fallbacks;
            self.counters.apart_skips += c.apart_skips;
        }
        match self.chunks.iter().find_map(|c| c.error.as_ref()) {
            Some(err) => Err(err.clone()),
            None => Ok(()),
        }
    }

    /// Solves every candidate pair; returns the overlapping ones in list order.
    pub fn contacts(&mut self) -> Result<Vec<PairContact>, ContactError> {
        self.solve_pairs()?;
        Ok(self.found.clone())
    }

    /// The overlapping pairs found by the last evaluation (no new solve), in list order.
    pub fn last_contacts(&self) -> &[PairContact] {
        &self.found
    }

    /// Total energy and its gradient in tangent coordinates (length `n · coords_per_particle`).
    pub fn energy_grad(&mut self, grad: &mut [f64]) -> Result<f64, ContactError> {
        let k = self.coords_per_particle();
        assert_eq!(
            grad.len(),
            k * self.n(),
            "gradient buffer of the wrong length"
        );
        self.solve_pairs()?;
        self.counters.evaluations += 1;
        grad.iter_mut().for_each(|g| *g = 0.0);
        let mut u = 0.0;
        // the layout of `pair_gradient`, written out: this loop is a fifth of a sphere
        // packing's evaluation, and going through the index arrays cost 20% of its wall time
        // (the test `energy_grad_is_the_sum_of_pair_gradients` keeps the two the same)
        let il = 1.0 / self.rot_length;
        for c in &self.found {
            let it = &c.interaction;
            u += it.energy;
            let (i, j) = (c.pair.i as usize, c.pair.j as usize);
            for a in 0..3 {
                grad[k * i + a] -= it.force_i[a];
                grad[k * j + a] -= it.force_j[a];
                if k == 6 {
                    grad[k * i + 3 + a] -= it.torque_i[a] * il;
                    grad[k * j + 3 + a] -= it.torque_j[a] * il;
                }
            }
        }
        Ok(u)
    }

    /// The gradient of one contact's energy in tangent coordinates: the first 2k entries of
    /// (indices, values), k = `coords_per_particle`: −F_i (and −τ_i/ℓ), then −F_j (and −τ_j/ℓ).
    #[inline]
    pub fn pair_gradient(&self, c: &PairContact) -> ([usize; 12], [f64; 12]) {
        let k = self.coords_per_particle();
        let it = &c.interaction;
        let (i, j) = (c.pair.i as usize, c.pair.j as usize);
        let il = 1.0 / self.rot_length;
        let (mut idx, mut g) = ([0usize; 12], [0.0; 12]);
        for a in 0..3 {
            idx[a] = k * i + a;
            g[a] = -it.force_i[a];
            idx[k + a] = k * j + a;
            g[k + a] = -it.force_j[a];
            if k == 6 {
                idx[3 + a] = k * i + 3 + a;
                g[3 + a] = -it.torque_i[a] * il;
                idx[9 + a] = k * j + 3 + a;
                g[9 + a] = -it.torque_j[a] * il;
            }
        }
        (idx, g)
    }

    /// Total energy only.
    pub fn energy(&mut self) -> Result<f64, ContactError> {
        self.solve_pairs()?;
        self.counters.evaluations += 1;
        Ok(self.found.iter().map(|c| c.interaction.energy).sum())
    }

    /// Pressure from the virial, P = (1/3V) Σ_{pairs} r_ij · F_i (repulsive contacts: P > 0).
    pub fn pressure(contacts: &[PairContact], volume: f64) -> f64 {
        contacts
            .iter()
            .map(|c| c.r.dot(&c.interaction.force_i))
            .sum::<f64>()
            / (3.0 * volume)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::random_orientation;
    use rand::{RngExt, SeedableRng};

    fn dense_system(p: f64, axes: [f64; 3], n: usize, l: f64, seed: u64) -> System {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let shape = Shape::new(p, axes).unwrap();
        let centers = (0..n)
            .map(|_| {
                Vector3::new(
                    rng.random::<f64>(),
                    rng.random::<f64>(),
                    rng.random::<f64>(),
                ) * l
            })
            .collect();
        let orient = (0..n).map(|_| random_orientation(&mut rng)).collect();
        System::new(shape, PeriodicBox::new(l).unwrap(), centers, orient)
    }

    /// The gradient is the exact derivative of the energy along random tangent directions
    /// (central differences, step 1e-6: truncation ~1e-12 relative, rounding ~1e-16·U/1e-6).
    #[test]
    fn gradient_matches_finite_differences() {
        for (p, axes) in [
            (1.0, [1.0; 3]),
            (1.5, [0.6, 1.0, 1.8]),
            (0.85, [1.0, 0.7, 1.4]),
        ] {
            let mut s = dense_system(p, axes, 30, 7.0, 11);
            let k = s.coords_per_particle();
            let mut g = vec![0.0; k * s.n()];
            let u = s.energy_grad(&mut g).unwrap();
            assert!(u > 0.0, "test needs overlaps");
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
            for _ in 0..4 {
                let d: Vec<f64> = (0..g.len()).map(|_| rng.random::<f64>() - 0.5).collect();
                let h = 1e-6;
                let mut sp = s.clone();
                sp.retract(&d.iter().map(|x| x * h).collect::<Vec<_>>());
                let mut sm = s.clone();
                sm.retract(&d.iter().map(|x| -x * h).collect::<Vec<_>>());
                let fd = (sp.energy().unwrap() - sm.energy().unwrap()) / (2.0 * h);
                let an: f64 = g.iter().zip(&d).map(|(a, b)| a * b).sum();
                let scale = g.iter().map(|x| x.abs()).sum::<f64>() * 0.5;
                assert!(
                    (fd - an).abs() < 1e-6 * scale,
                    "p={p}: fd {fd} vs analytic {an}"
                );
            }
        }
    }

    /// `energy_grad` accumulates exactly the layout `pair_gradient` states (the Gauss–Newton
    /// preconditioner builds on the latter): the same bits, spheres (k = 3) and not (k = 6).
    #[test]
    fn energy_grad_is_the_sum_of_pair_gradients() {
        for (p, axes) in [(1.0, [1.0; 3]), (1.5, [0.6, 1.0, 1.8])] {
            let mut s = dense_system(p, axes, 30, 7.0, 11);
            let k = s.coords_per_particle();
            let mut g = vec![0.0; k * s.n()];
            s.energy_grad(&mut g).unwrap();
            assert!(s.last_contacts().len() > 5, "test needs contacts");
            let mut sum = vec![0.0; g.len()];
            for c in s.last_contacts() {
                let (idx, gc) = s.pair_gradient(c);
                for (&a, &v) in idx.iter().zip(&gc).take(2 * k) {
                    sum[a] += v;
                }
            }
            assert_eq!(sum, g, "p = {p}");
        }
    }

    /// Orientations stay unit quaternions over many rotation steps (rounding drift would make
    /// the rotation matrices non-orthonormal and break the contact certificate).
    #[test]
    fn orientations_stay_normalised() {
        let mut s = dense_system(1.5, [0.6, 1.0, 1.8], 4, 20.0, 2);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        for _ in 0..100_000 {
            let d: Vec<f64> = (0..24)
                .map(|_| 1e-2 * (rng.random::<f64>() - 0.5))
                .collect();
            s.retract(&d);
        }
        for q in &s.orientations {
            assert!((q.quaternion().norm() - 1.0).abs() < 4.0 * f64::EPSILON);
        }
    }

    /// The proven-apart limits skip only pairs that are apart: along a random walk of small
    /// steps (translations and rotations, as a minimiser's), with a return to an earlier state
    /// every 10 steps (a line search's) and a compression halfway (the list is rebuilt), a system
    /// that keeps its list, warm starts and limits finds the same overlapping pairs as a fresh
    /// system at every step, and the same energy to the solver's tolerance (the skipped
    /// certificates would have moved the power anchors, so the bits may differ), while many
    /// candidate pairs are skipped. The pair loop runs in parallel chunks (`parallel_min_pairs`).
    #[test]
    fn apart_budgets_skip_only_pairs_that_are_apart() {
        for (p, axes) in [(0.85, [1.0, 0.7, 1.4]), (1.0, [0.8, 1.0, 1.25])] {
            let mut s = dense_system(p, axes, 60, 9.5, 5);
            s.parallel_min_pairs = Some(0);
            let k = s.coords_per_particle();
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
            let mut skips = 0;
            let mut saved = (s.centers.clone(), s.orientations.clone());
            for step in 0..60 {
                if step == 30 {
                    s.rescale_box(0.995 * s.pbc.length()).unwrap();
                }
                if step % 10 == 5 {
                    (s.centers, s.orientations) = saved.clone();
                } else {
                    let d: Vec<f64> = (0..k * s.n())
                        .map(|_| 2e-3 * (rng.random::<f64>() - 0.5))
                        .collect();
                    s.retract(&d);
                }
                if step % 10 == 0 {
                    saved = (s.centers.clone(), s.orientations.clone());
                }
                let before = s.counters.apart_skips;
                let u = s.energy().unwrap();
                skips += s.counters.apart_skips - before;
                let mut fresh =
                    System::new(s.shape, s.pbc, s.centers.clone(), s.orientations.clone());
                let u_fresh = fresh.energy().unwrap();
                let pairs = |sys: &System| {
                    let mut v: Vec<_> = sys.last_contacts().iter().map(|c| c.pair).collect();
                    v.sort_unstable();
                    v
                };
                assert_eq!(pairs(&s), pairs(&fresh), "p = {p}, step {step}");
                assert!(
                    (u - u_fresh).abs() <= 1e-9 * u_fresh,
                    "p = {p}: {u} vs {u_fresh}"
                );
            }
            let tested = s.counters.solves + skips;
            // of the pairs that were solved or skipped (not counting those the boxes or the
            // certificate rejected), well over half are skipped on these paths; a third catches
            // limits that are lost (reset by every evaluation, or never renewed)
            assert!(skips * 3 > tested, "p = {p}: {skips} skips of {tested}");
        }
    }

    /// Same bits for 1 and 2 threads.
    #[test]
    fn energy_is_deterministic_across_thread_counts() {
        let run = |t| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .unwrap()
                .install(|| {
                    let mut s = dense_system(1.5, [0.6, 1.0, 1.8], 60, 9.0, 4);
                    s.parallel_min_pairs = Some(0);
                    let mut g = vec![0.0; 6 * 60];
                    let u = s.energy_grad(&mut g).unwrap();
                    (
                        u.to_bits(),
                        g.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                    )
                })
        };
        assert_eq!(run(1), run(2));
    }

    /// The default threshold: a dense N = 400 superellipsoid system goes parallel (its list is
    /// longer), an N = 60 one and spheres do not; the bits agree either way (test above).
    #[test]
    fn parallel_threshold_is_met_by_n400_superellipsoids() {
        let mut s = dense_system(1.5, [0.6, 1.0, 1.8], 400, 17.0, 4);
        s.energy().unwrap();
        let pairs = s.list.as_ref().unwrap().pairs.len();
        assert!(pairs >= PARALLEL_MIN_PAIRS, "{pairs} pairs");
        let mut small = dense_system(1.5, [0.6, 1.0, 1.8], 60, 9.0, 4);
        small.energy().unwrap();
        assert!(small.list.as_ref().unwrap().pairs.len() < PARALLEL_MIN_PAIRS);
    }
}
