//! Hard-particle NVT Monte Carlo in the cubic periodic box: Protocol 2's thermalisation
//! (section 2.2) for any supported shape.
//!
//! A trial move picks a particle uniformly at random and, with probability
//! `rotation_fraction`, rotates it about a uniformly random axis by an angle uniform in
//! [−δ_r, δ_r], or else translates it by a vector uniform in [−δ_t, δ_t]³. Both proposals are
//! symmetric, so accepting every move that creates no overlap samples the uniform (hard-particle)
//! distribution. A sweep is N trial moves. During the first `tune_sweeps` sweeps δ_t and δ_r are
//! adjusted towards `target_acceptance`; they are then frozen, so the production chain obeys
//! detailed balance.
//!
//! The overlap test is η ≥ 1, decided by the cheapest certain argument first: bounding spheres
//! (apart), inscribed spheres (overlap), the separating plane normal to the centre line
//! (η ≥ r·n/(h_i(−n) + h_j(n)) with n = r), and only then the contact solve with its certificate.
//! A pair is accepted as apart only when a certified lower bound of η is ≥ 1; a pair that the
//! solver cannot settle (its certified interval holds 1, or it fails) is counted in
//! [`McStats::unsettled_pairs`] and treated as overlapping.
//!
//! Pressure by virtual compression (Eppenga & Frenkel 1984; Brumby et al., Mol. Phys. 109, 169
//! (2011)): scaling the centres by s with the orientations fixed is, by homogeneity, scaling
//! every particle by 1/s, so pair ij first touches at the relative volume compression
//! x_ij = 1 − η_ij^{−3}. With n(ξ) the number of pairs with x_ij < ξ, βP/ρ = 1 + lim_{ξ→0}
//! ⟨n(ξ)⟩/(N ξ): the density of x at contact, per particle. Each sample histograms x over
//! [0, ξ_max) and extrapolates the bin densities linearly to ξ = 0; the error is from block
//! averages of the per-sample estimates.
//!
//! The chain is a pure function of its start, seed and parameters: one thread, a ChaCha8
//! stream of its own (stream 1 of the seed), and a checkpoint ([`McState`]) that holds the
//! generator's position, so a resumed chain continues bit for bit.

use crate::contact::broad_phase::obb_separation;
use crate::contact::{contact, SolverSettings};
use crate::geometry::{random_unit_vector, PeriodicBox, Pose, Shape, ShapeSpec};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// Monte Carlo settings (defaults as documented per field).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct McParams {
    /// Sweeps at the start of the chain during which the step sizes are tuned. Default 1000: a
    /// start made by compression holds a network of near-contacts that takes a few hundred
    /// sweeps to melt, and steps tuned there alone end far below the target.
    pub tune_sweeps: u64,
    /// Sweeps between two step-size updates while tuning. Default 10.
    pub tune_every: u64,
    /// Acceptance the tuning aims at, for translations and rotations separately. Default 0.3.
    pub target_acceptance: f64,
    /// Probability that a trial move is a rotation. Default 0.5; 0 for spheres
    /// ([`McParams::for_shape`]), whose rotations change nothing.
    pub rotation_fraction: f64,
    /// Production sweeps between two pressure samples (0: no pressure). Default 10.
    pub pressure_every: u64,
    /// Largest relative volume compression ξ of the virtual-compression histogram, at most
    /// 0.025. Default 0.02 (centre distances 0.7% closer): small enough that the density of x
    /// is linear there.
    pub pressure_xi_max: f64,
    /// Bins of that histogram. Default 10.
    pub pressure_bins: usize,
}

impl Default for McParams {
    fn default() -> Self {
        McParams {
            tune_sweeps: 1000,
            tune_every: 10,
            target_acceptance: 0.3,
            rotation_fraction: 0.5,
            pressure_every: 10,
            pressure_xi_max: 0.02,
            pressure_bins: 10,
        }
    }
}

impl McParams {
    /// The defaults for `shape`: no rotation moves for spheres.
    pub fn for_shape(shape: &Shape) -> McParams {
        McParams {
            rotation_fraction: if shape.is_sphere() { 0.0 } else { 0.5 },
            ..McParams::default()
        }
    }

    fn check(&self) -> Result<(), McError> {
        let ok = self.tune_every > 0
            && self.target_acceptance > 0.0
            && self.target_acceptance < 1.0
            && (0.0..=1.0).contains(&self.rotation_fraction)
            && self.pressure_xi_max > 0.0
            && self.pressure_xi_max <= 0.025
            && self.pressure_bins >= 2;
        if ok {
            Ok(())
        } else {
            Err(McError::BadParams(format!("{self:?}")))
        }
    }
}

/// Why a chain could not be started or resumed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum McError {
    #[error("the start has {overlaps} overlapping and {unsettled} unsettled pairs: a hard-particle chain needs an overlap-free start")]
    Overlapping { overlaps: usize, unsettled: usize },
    #[error("box side {length} is less than 2.02 times the reach 2R = {reach} of a pair: a particle could meet two images of another (use more particles or a lower packing fraction)")]
    BoxTooSmall { length: f64, reach: f64 },
    #[error("need at least 2 particles, got {0}")]
    TooFew(usize),
    #[error("the hard-particle compression stalled at φ = {phi:.4} after {sweeps} sweeps, short of φ = {target:.4}: that is at or above jamming for this shape (choose φ below the shape's Protocol 1 φ_J)")]
    Stalled { phi: f64, target: f64, sweeps: u64 },
    #[error("invalid Monte Carlo parameters: {0}")]
    BadParams(String),
    #[error("invalid Monte Carlo state: {0}")]
    BadState(String),
    #[error(transparent)]
    Shape(#[from] crate::geometry::ShapeError),
}

/// Counts of the production chain (the sweeps after tuning), and its pressure samples.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct McStats {
    pub translation_trials: u64,
    pub translation_accepted: u64,
    pub rotation_trials: u64,
    pub rotation_accepted: u64,
    /// Pairs met (in moves and pressure samples) that the solver could not settle.
    pub unsettled_pairs: u64,
    /// Contact solves (pairs that no cheaper argument decided).
    pub solves: u64,
    /// Per-sample estimates of βP/ρ − 1 (module docs).
    pub pressure_samples: Vec<f64>,
}

/// A checkpoint of a chain: everything needed to continue it bit for bit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct McState {
    pub shape: ShapeSpec,
    pub box_length: f64,
    pub centers: Vec<[f64; 3]>,
    pub quat_wxyz: Vec<[f64; 4]>,
    pub seed: u64,
    /// Position of the chain's ChaCha8 stream.
    pub rng_word_pos: u128,
    /// Sweeps done, tuning included.
    pub sweeps: u64,
    pub step_translation: f64,
    pub step_rotation: f64,
    /// Trials and acceptances (translation, rotation) of the current tuning window.
    pub window: [u64; 4],
    pub stats: McStats,
    /// The pairs' last contact normals (i < j, from j toward i), in increasing (i, j).
    pub normals: Vec<(u32, u32, [f64; 3])>,
}

/// What the overlap test knows of a pair.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Verdict {
    Apart,
    Overlap,
    Unsettled,
}

/// The pair tests for one shape in one box.
#[derive(Clone, Debug)]
struct PairTest {
    shape: Shape,
    pbc: PeriodicBox,
    /// 2R: no pair farther apart can overlap.
    reach: f64,
    /// Twice the inscribed radius: every pair closer overlaps.
    core: f64,
    settings: SolverSettings,
}

/// Relative margin on a separating-plane bound: it proves η ≥ 1 only with this much to spare,
/// far above the rounding of the two support values and above the band (certificate gap
/// 1e-12) where the contact solve would call the pair unsettled, so a plane proof never
/// decides a pair the solve would not.
const PLANE_MARGIN: f64 = 1e-9;

impl PairTest {
    fn new(shape: Shape, pbc: PeriodicBox) -> PairTest {
        let a = shape.axes().min();
        let p = shape.p();
        // the superball of radius a_min lies inside the particle; its inscribed radius is
        // a_min for p ≥ 1 and 3^{1/2 − 1/(2p)} a_min for p < 1 (closest along the diagonal)
        let r_in = if p >= 1.0 {
            a
        } else {
            a * 3f64.powf(0.5 - 0.5 / p)
        };
        PairTest {
            shape,
            pbc,
            // rounded up: the bounding radius carries the rounding of its powers
            reach: 2.0 * shape.bounding_radius() * (1.0 + 1e-12),
            core: 2.0 * r_in * (1.0 - 1e-12),
            settings: SolverSettings::default(),
        }
    }

    /// η of the pair if it is below `eta_max`, `Ok(None)` if η ≥ `eta_max` is certain, and
    /// `Err(())` if the solver failed. `d` = c_i − c_j (minimum image). A returned η is the
    /// solver's, inside a certified interval of relative width `tolerance` (also returned).
    /// `normal` is the pair's last contact normal (from j toward i), tried as a separating
    /// plane before a solve, and replaced by the solve's.
    fn eta_below(
        &self,
        pi: &Pose,
        pj: &Pose,
        d: &Vector3<f64>,
        eta_max: f64,
        normal: &mut Option<Vector3<f64>>,
        solves: &mut u64,
    ) -> Result<Option<(f64, f64)>, ()> {
        let r2 = d.norm_squared();
        if r2 >= (self.reach * eta_max).powi(2) {
            return Ok(None);
        }
        if self.shape.is_sphere() {
            let eta = r2.sqrt() / self.reach;
            return Ok((eta < eta_max).then_some((eta, 4.0 * f64::EPSILON)));
        }
        // separated bounding boxes of the particles scaled by eta_max (no powers)
        let half = self.shape.axes() * eta_max;
        if obb_separation(&half, pi.rotation(), &half, pj.rotation(), d).is_some() {
            return Ok(None);
        }
        // a separating plane: normal to the pair's last contact normal if it has one (after a
        // small move it still separates most pairs that are apart), else to the centre line
        let n = normal.unwrap_or(*d);
        if self.plane_bound(pi, pj, d, &n) >= eta_max * (1.0 + PLANE_MARGIN) {
            return Ok(None);
        }
        *solves += 1;
        let image = pi.with_center(pj.center + d);
        match contact(&self.shape, &image, &self.shape, pj, &self.settings, None) {
            Ok(c) => {
                *normal = Some(c.normal);
                let tol = c.diagnostics.tolerance;
                let lower = c.eta * (1.0 - tol) - 32.0 * f64::EPSILON;
                Ok((lower < eta_max).then_some((c.eta, tol)))
            }
            Err(_) => Err(()),
        }
    }

    /// The minimum image of the difference of two wrapped positions (each component in
    /// (−L, L)): two comparisons instead of a rounding call.
    #[inline]
    fn min_image(&self, d: &Vector3<f64>) -> Vector3<f64> {
        let l = self.pbc.length();
        d.map(|x| {
            if x > 0.5 * l {
                x - l
            } else if x < -0.5 * l {
                x + l
            } else {
                x
            }
        })
    }

    /// The lower bound η ≥ d·n / (h_i(−n) + h_j(n)) of the plane normal to `n` (any length,
    /// from j toward i); 0 when n does not point from j toward i.
    #[inline]
    fn plane_bound(&self, pi: &Pose, pj: &Pose, d: &Vector3<f64>, n: &Vector3<f64>) -> f64 {
        let dn = d.dot(n);
        if dn <= 0.0 {
            return 0.0;
        }
        let hi = self.shape.support(&pi.to_body(&-n));
        let hj = self.shape.support(&pj.to_body(n));
        dn / (hi + hj)
    }

    /// Whether particles at `pi` and `pj` overlap (η < 1), certainly (`normal` as for
    /// [`PairTest::eta_below`]).
    fn verdict(
        &self,
        pi: &Pose,
        pj: &Pose,
        normal: &mut Option<Vector3<f64>>,
        solves: &mut u64,
    ) -> Verdict {
        let d = self.min_image(&(pi.center - pj.center));
        if d.norm_squared() < self.core * self.core {
            return Verdict::Overlap;
        }
        match self.eta_below(pi, pj, &d, 1.0, normal, solves) {
            Ok(None) => Verdict::Apart,
            Ok(Some((eta, tol))) => {
                let slack = 32.0 * f64::EPSILON;
                if eta * (1.0 + tol) + slack < 1.0 {
                    Verdict::Overlap
                } else if eta * (1.0 - tol) - slack >= 1.0 {
                    Verdict::Apart
                } else {
                    Verdict::Unsettled
                }
            }
            Err(()) => Verdict::Unsettled,
        }
    }
}

/// The largest η the grid's neighbourhoods are complete for: every pair with η below it is in
/// adjacent cells (cells are at least GRID_ETA · reach wide), which covers the pressure
/// histogram (ξ_max ≤ 0.025: η < 1.0085).
const GRID_ETA: f64 = 1.01;

/// A cell grid over the box with cells at least the reach wide (one cell, all particles, when
/// fewer than three fit a side); each cell's members in increasing order.
#[derive(Clone, Debug)]
struct Grid {
    m: usize,
    cell: f64,
    members: Vec<Vec<u32>>,
    of: Vec<usize>,
    /// The cells within one of each cell.
    near: Vec<Vec<u32>>,
}

impl Grid {
    fn new(length: f64, reach: f64, centers: &[Vector3<f64>]) -> Grid {
        // wide enough for the pressure histogram's pairs (η < GRID_ETA), and no more cells
        // than a few per particle (a dilute box would otherwise allocate m³ empty cells)
        let most = (2.0 * (centers.len() as f64).cbrt()).ceil().max(3.0) as usize;
        let m = ((length / (reach * GRID_ETA)).floor() as usize).min(most);
        let m = if m >= 3 { m } else { 1 };
        let mut g = Grid {
            m,
            cell: length / m as f64,
            members: vec![vec![]; m * m * m],
            of: vec![0; centers.len()],
            near: vec![],
        };
        g.near = (0..m * m * m)
            .map(|k| g.cells_around(k).map(|c| c as u32).collect())
            .collect();
        for (i, c) in centers.iter().enumerate() {
            let k = g.cell_of(c);
            g.members[k].push(i as u32);
            g.of[i] = k;
        }
        g
    }

    /// Cell of a wrapped position.
    fn cell_of(&self, x: &Vector3<f64>) -> usize {
        let ix = |v: f64| ((v / self.cell) as usize).min(self.m - 1);
        (ix(x.x) * self.m + ix(x.y)) * self.m + ix(x.z)
    }

    /// Cells within one of cell `k` (27 distinct ones, or the one cell).
    fn around(&self, k: usize) -> impl Iterator<Item = usize> + '_ {
        self.near[k].iter().map(|&c| c as usize)
    }

    fn cells_around(&self, k: usize) -> impl Iterator<Item = usize> + '_ {
        let m = self.m;
        let (x, y, z) = (k / (m * m), (k / m) % m, k % m);
        let offs: &[isize] = if m == 1 { &[0] } else { &[-1, 0, 1] };
        offs.iter().flat_map(move |&dx| {
            offs.iter().flat_map(move |&dy| {
                offs.iter().map(move |&dz| {
                    let w = |a: usize, o: isize| (a as isize + o).rem_euclid(m as isize) as usize;
                    (w(x, dx) * m + w(y, dy)) * m + w(z, dz)
                })
            })
        })
    }

    fn relocate(&mut self, i: usize, to: usize) {
        let from = self.of[i];
        if from != to {
            // members stay sorted, so the grid (and the order pairs are tested in) is a
            // function of the configuration alone: a resumed chain counts as the original
            let list = &mut self.members[from];
            let pos = list
                .binary_search(&(i as u32))
                .expect("a particle is in its cell");
            list.remove(pos);
            let list = &mut self.members[to];
            let pos = list.binary_search(&(i as u32)).unwrap_err();
            list.insert(pos, i as u32);
            self.of[i] = to;
        }
    }
}

/// A hard-particle Monte Carlo chain.
#[derive(Clone, Debug)]
pub struct HardMc {
    test: PairTest,
    poses: Vec<Pose>,
    grid: Grid,
    rng: ChaCha8Rng,
    seed: u64,
    params: McParams,
    sweeps: u64,
    step_translation: f64,
    step_rotation: f64,
    window: [u64; 4],
    stats: McStats,
    /// The last contact normal of each pair that needed a solve, keyed by [`pair_key`], from
    /// the higher index toward the lower: a separating plane to try first next time. Part of
    /// the chain's state (checkpointed), so a resumed chain proves the same pairs the same way.
    normals: HashMap<u64, Vector3<f64>>,
}

/// The key of pair (i, j) in [`HardMc::normals`], and the sign that turns the stored normal
/// into the one from j toward i.
fn pair_key(i: usize, j: usize) -> (u64, f64) {
    if i < j {
        (((i as u64) << 32) | j as u64, 1.0)
    } else {
        (((j as u64) << 32) | i as u64, -1.0)
    }
}

impl HardMc {
    /// A chain from an overlap-free configuration (checked from scratch, certified).
    pub fn new(
        shape: Shape,
        box_length: f64,
        centers: &[Vector3<f64>],
        orient: &[UnitQuaternion<f64>],
        seed: u64,
        params: McParams,
    ) -> Result<HardMc, McError> {
        params.check()?;
        if centers.len() < 2 {
            return Err(McError::TooFew(centers.len()));
        }
        if centers.len() != orient.len() {
            return Err(McError::BadState(format!(
                "{} centres but {} orientations",
                centers.len(),
                orient.len()
            )));
        }
        let pbc = PeriodicBox::new(box_length)
            .map_err(|_| McError::BadState(format!("box side {box_length}")))?;
        let test = PairTest::new(shape, pbc);
        if box_length < 2.0 * test.reach * GRID_ETA {
            return Err(McError::BoxTooSmall {
                length: box_length,
                reach: test.reach,
            });
        }
        let poses: Vec<Pose> = centers
            .iter()
            .zip(orient)
            .map(|(c, q)| Pose::new(pbc.wrap(c), *q))
            .collect();
        if poses
            .iter()
            .any(|p| !p.center.iter().all(|x| x.is_finite()))
        {
            return Err(McError::BadState("a centre is not finite".into()));
        }
        let wrapped: Vec<Vector3<f64>> = poses.iter().map(|p| p.center).collect();
        let grid = Grid::new(box_length, test.reach, &wrapped);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(1);
        let a = shape.axes().min();
        let mc = HardMc {
            test,
            poses,
            grid,
            rng,
            seed,
            params,
            sweeps: 0,
            step_translation: 0.1 * a,
            step_rotation: 0.1,
            window: [0; 4],
            stats: McStats::default(),
            normals: HashMap::new(),
        };
        let (overlaps, unsettled) = mc.overlaps_from_scratch();
        if overlaps + unsettled > 0 {
            return Err(McError::Overlapping {
                overlaps,
                unsettled,
            });
        }
        Ok(mc)
    }

    /// Resumes a chain from a checkpoint (its configuration re-checked from scratch).
    pub fn resume(state: &McState, params: McParams) -> Result<HardMc, McError> {
        let shape = Shape::try_from(state.shape)?;
        let centers: Vec<Vector3<f64>> = state.centers.iter().map(|c| Vector3::from(*c)).collect();
        // taken as stored, not renormalised: a renormalisation can move the last bit, and the
        // resumed chain would drift from the original
        let mut orient = Vec::with_capacity(state.quat_wxyz.len());
        for &[w, x, y, z] in &state.quat_wxyz {
            let norm = (w * w + x * x + y * y + z * z).sqrt();
            if (norm - 1.0).abs() >= 1e-12 || norm.is_nan() {
                return Err(McError::BadState(format!(
                    "quaternion [{w}, {x}, {y}, {z}] is not of unit length"
                )));
            }
            orient.push(UnitQuaternion::new_unchecked(Quaternion::new(w, x, y, z)));
        }
        let mut mc = HardMc::new(
            shape,
            state.box_length,
            &centers,
            &orient,
            state.seed,
            params,
        )?;
        if !(state.step_translation > 0.0 && state.step_rotation > 0.0) {
            return Err(McError::BadState("step sizes must be positive".into()));
        }
        mc.rng.set_word_pos(state.rng_word_pos);
        mc.sweeps = state.sweeps;
        mc.step_translation = state.step_translation;
        mc.step_rotation = state.step_rotation;
        mc.window = state.window;
        mc.stats = state.stats.clone();
        mc.normals = state
            .normals
            .iter()
            .map(|&(i, j, n)| (pair_key(i as usize, j as usize).0, Vector3::from(n)))
            .collect();
        Ok(mc)
    }

    /// The checkpoint of the chain now.
    pub fn state(&self) -> McState {
        McState {
            shape: self.test.shape.spec(),
            box_length: self.test.pbc.length(),
            centers: self.poses.iter().map(|p| p.center.into()).collect(),
            quat_wxyz: self.poses.iter().map(Pose::wxyz).collect(),
            seed: self.seed,
            rng_word_pos: self.rng.get_word_pos(),
            sweeps: self.sweeps,
            step_translation: self.step_translation,
            step_rotation: self.step_rotation,
            window: self.window,
            stats: self.stats.clone(),
            normals: {
                let mut v: Vec<(u32, u32, [f64; 3])> = self
                    .normals
                    .iter()
                    .map(|(&k, n)| ((k >> 32) as u32, k as u32, (*n).into()))
                    .collect();
                v.sort_unstable_by_key(|&(i, j, _)| (i, j));
                v
            },
        }
    }

    pub fn n(&self) -> usize {
        self.poses.len()
    }
    pub fn shape(&self) -> &Shape {
        &self.test.shape
    }
    pub fn box_length(&self) -> f64 {
        self.test.pbc.length()
    }
    pub fn poses(&self) -> &[Pose] {
        &self.poses
    }
    pub fn sweeps(&self) -> u64 {
        self.sweeps
    }
    pub fn stats(&self) -> &McStats {
        &self.stats
    }
    pub fn params(&self) -> &McParams {
        &self.params
    }
    /// Current step sizes (δ_t in length units, δ_r in radians).
    pub fn steps(&self) -> (f64, f64) {
        (self.step_translation, self.step_rotation)
    }
    /// Packing fraction N V / L³.
    pub fn phi(&self) -> f64 {
        self.n() as f64 * self.test.shape.volume() / self.test.pbc.volume()
    }

    /// Runs sweeps until `sweeps` have been done in all, calling `each` after every sweep
    /// (progress, checkpoints).
    pub fn run_to(&mut self, sweeps: u64, mut each: impl FnMut(&HardMc)) {
        while self.sweeps < sweeps {
            self.sweep();
            each(self);
        }
    }

    /// One sweep: N trial moves, then the tuning update or the pressure sample it is due for.
    pub fn sweep(&mut self) {
        let tuning = self.sweeps < self.params.tune_sweeps;
        for _ in 0..self.n() {
            self.trial(tuning);
        }
        self.sweeps += 1;
        self.prune_normals();
        if tuning {
            if self.sweeps.is_multiple_of(self.params.tune_every)
                || self.sweeps == self.params.tune_sweeps
            {
                self.retune();
            }
        } else if self.params.pressure_every > 0
            && (self.sweeps - self.params.tune_sweeps).is_multiple_of(self.params.pressure_every)
        {
            let y = self.pressure_sample();
            self.stats.pressure_samples.push(y);
        }
    }

    fn trial(&mut self, tuning: bool) {
        let i = self.rng.random_range(0..self.n());
        let rotate = self.rng.random::<f64>() < self.params.rotation_fraction;
        let old = self.poses[i];
        let trial = if rotate {
            let axis = random_unit_vector(&mut self.rng);
            let angle = self.step_rotation * (2.0 * self.rng.random::<f64>() - 1.0);
            let mut q = UnitQuaternion::from_scaled_axis(axis * angle) * old.orientation;
            q.renormalize();
            Pose::new(old.center, q)
        } else {
            let mut u = || self.step_translation * (2.0 * self.rng.random::<f64>() - 1.0);
            let d = Vector3::new(u(), u(), u());
            old.with_center(self.test.pbc.wrap(&(old.center + d)))
        };
        let cell = self.grid.cell_of(&trial.center);
        let accepted = self.fits(i, &trial, cell);
        if accepted {
            self.poses[i] = trial;
            self.grid.relocate(i, cell);
        }
        let k = if rotate { 2 } else { 0 };
        if tuning {
            self.window[k] += 1;
            self.window[k + 1] += accepted as u64;
        } else if rotate {
            self.stats.rotation_trials += 1;
            self.stats.rotation_accepted += accepted as u64;
        } else {
            self.stats.translation_trials += 1;
            self.stats.translation_accepted += accepted as u64;
        }
    }

    /// Whether particle i fits at `trial` (in cell `cell`) without overlapping any other.
    fn fits(&mut self, i: usize, trial: &Pose, cell: usize) -> bool {
        for k in self.grid.around(cell) {
            for &j in &self.grid.members[k] {
                let j = j as usize;
                if j == i {
                    continue;
                }
                let (key, sign) = pair_key(i, j);
                let mut normal = self.normals.get(&key).map(|n| n * sign);
                let verdict =
                    self.test
                        .verdict(trial, &self.poses[j], &mut normal, &mut self.stats.solves);
                if let Some(n) = normal {
                    self.normals.insert(key, n * sign);
                }
                match verdict {
                    Verdict::Apart => {}
                    Verdict::Overlap => return false,
                    Verdict::Unsettled => {
                        self.stats.unsettled_pairs += 1;
                        return false;
                    }
                }
            }
        }
        true
    }

    /// Compresses the box to side `length` by hard-particle Monte Carlo, from the current
    /// (more dilute) state: a sweep (steps tuned as in the tuning phase), then the centres
    /// scaled by s = 1 − (1 − 1/η_min)/2 with η_min a certified lower bound of the pairs' η,
    /// which at least halves the closest pair's gap (scaling the
    /// centres by s scales every η by s), until the box reaches `length`. These sweeps come
    /// before the chain's own (they are not counted in [`HardMc::sweeps`]); the fluid is close
    /// to equilibrium at every density on the way, with step sizes to match. Returns the
    /// sweeps it took. Fails when the compression stalls (a cycle that gains less than 1e-7
    /// in length, 200 times in a row: the state is jamming below the target) or takes more
    /// than `max_sweeps`.
    pub fn compress_to(&mut self, length: f64, max_sweeps: u64) -> Result<u64, McError> {
        if !(length > 0.0 && length <= self.box_length()) {
            return Err(McError::BadParams(format!(
                "compression to box side {length} from {}",
                self.box_length()
            )));
        }
        if length < 2.0 * self.test.reach * GRID_ETA {
            return Err(McError::BoxTooSmall {
                length,
                reach: self.test.reach,
            });
        }
        let target_phi = self.phi() * (self.box_length() / length).powi(3);
        let mut sweeps = 0;
        let mut stalled = 0;
        while self.box_length() > length {
            if sweeps >= max_sweeps || stalled >= 200 {
                return Err(McError::Stalled {
                    phi: self.phi(),
                    target: target_phi,
                    sweeps,
                });
            }
            for _ in 0..self.n() {
                self.trial(true);
            }
            sweeps += 1;
            if sweeps.is_multiple_of(self.params.tune_every) {
                self.retune();
            }
            // with a margin: a pair at η = cap would touch after the full compression
            let cap = self.box_length() / length * (1.0 + 4e-12);
            let eta_min = self.eta_min_bound(cap);
            let l = self.box_length();
            // every pair certainly apart at the target: straight there; else s·η_min =
            // (η_min + 1)/2 ≥ 1 + 1e-12 for every pair, and no compression when that cannot
            // be kept
            let next = if eta_min >= cap {
                length
            } else if eta_min < 1.0 + 2e-12 {
                l
            } else {
                ((1.0 - 0.5 * (1.0 - 1.0 / eta_min)) * l).max(length)
            };
            stalled = if 1.0 - next / l < 1e-7 {
                stalled + 1
            } else {
                0
            };
            if next < l {
                self.rescale(next);
            }
            self.prune_normals();
        }
        self.window = [0; 4];
        Ok(sweeps)
    }

    /// A certified lower bound of the smallest η over all pairs, or `cap` if every pair is
    /// certainly above it: per pair the best of its separating-plane bounds (the centre line,
    /// its last contact normal) and, where those leave it a candidate for the smallest, its
    /// contact solve (whose normal is kept). A pair the solver cannot settle counts as touching (η = 1), counted.
    fn eta_min_bound(&mut self, cap: f64) -> f64 {
        let mut best = cap.min(self.horizon());
        for i in 0..self.n() {
            let pi = self.poses[i];
            for k in self.grid.around(self.grid.of[i]) {
                for &j in &self.grid.members[k] {
                    let j = j as usize;
                    if j <= i {
                        continue;
                    }
                    let pj = &self.poses[j];
                    let d = self.test.min_image(&(pi.center - pj.center));
                    if d.norm_squared() >= (self.test.reach * best).powi(2) {
                        continue;
                    }
                    if self.test.shape.is_sphere() {
                        best = best.min(d.norm() / self.test.reach);
                        continue;
                    }
                    let (key, sign) = pair_key(i, j);
                    let cached = self.normals.get(&key).map(|n| n * sign);
                    let mut lb = self.test.plane_bound(&pi, pj, &d, &d);
                    if let Some(n) = cached {
                        lb = lb.max(self.test.plane_bound(&pi, pj, &d, &n));
                    }
                    lb *= 1.0 - PLANE_MARGIN;
                    // only a pair that could be the closest needs its exact η
                    if lb < best {
                        let mut normal = cached;
                        match self.test.eta_below(
                            &pi,
                            pj,
                            &d,
                            best,
                            &mut normal,
                            &mut self.stats.solves,
                        ) {
                            Ok(None) => lb = best,
                            Ok(Some((eta, tol))) => lb = eta * (1.0 - tol) - 32.0 * f64::EPSILON,
                            Err(()) => {
                                self.stats.unsettled_pairs += 1;
                                lb = 1.0;
                            }
                        }
                        if let Some(n) = normal {
                            self.normals.insert(key, n * sign);
                        }
                    }
                    best = best.min(lb);
                }
            }
        }
        best
    }

    /// The η up to which the grid's neighbourhoods hold every pair: pairs in cells that are not
    /// adjacent are at least a cell apart, and with one cell the minimum image is the only image
    /// within half the box.
    fn horizon(&self) -> f64 {
        let reach = self.test.reach;
        if self.grid.m >= 3 {
            self.grid.cell / reach
        } else {
            0.5 * self.box_length() / reach
        }
    }

    /// Sets the box side to `length`, scaling the centres (and rebuilding the grid).
    fn rescale(&mut self, length: f64) {
        let s = length / self.box_length();
        self.test.pbc = PeriodicBox::new(length).expect("a positive box side");
        for p in &mut self.poses {
            *p = p.with_center(self.test.pbc.wrap(&(p.center * s)));
        }
        let centers: Vec<Vector3<f64>> = self.poses.iter().map(|p| p.center).collect();
        self.grid = Grid::new(length, self.test.reach, &centers);
    }

    /// Forgets the normals of pairs that have moved out of reach once there are more than 16
    /// per particle (a function of the state, so resumed chains prune alike).
    fn prune_normals(&mut self) {
        if self.normals.len() > 16 * self.n() {
            let (poses, pbc, reach) = (&self.poses, &self.test.pbc, self.test.reach);
            self.normals.retain(|&k, _| {
                let (i, j) = ((k >> 32) as usize, (k & 0xffff_ffff) as usize);
                pbc.min_image(&(poses[i].center - poses[j].center)).norm() < reach
            });
        }
    }

    /// Multiplies each step size by acceptance/target (within [1/2, 2]) and starts a new window.
    fn retune(&mut self) {
        let target = self.params.target_acceptance;
        let factor = |trials: u64, acc: u64| {
            if trials == 0 {
                1.0
            } else {
                (acc as f64 / trials as f64 / target).clamp(0.5, 2.0)
            }
        };
        let [tt, ta, rt, ra] = self.window;
        self.step_translation =
            (self.step_translation * factor(tt, ta)).min(0.25 * self.test.pbc.length());
        self.step_rotation = (self.step_rotation * factor(rt, ra)).min(std::f64::consts::PI);
        self.window = [0; 4];
    }

    /// Pairs that overlap and pairs that cannot be settled, over all pairs (O(N²), from
    /// scratch: the check that a written state is hard).
    pub fn overlaps_from_scratch(&self) -> (usize, usize) {
        let mut solves = 0;
        let (mut overlaps, mut unsettled) = (0, 0);
        for i in 0..self.n() {
            for j in i + 1..self.n() {
                match self
                    .test
                    .verdict(&self.poses[i], &self.poses[j], &mut None, &mut solves)
                {
                    Verdict::Apart => {}
                    Verdict::Overlap => overlaps += 1,
                    Verdict::Unsettled => unsettled += 1,
                }
            }
        }
        (overlaps, unsettled)
    }

    /// One estimate of βP/ρ − 1: the linear extrapolation to ξ = 0 of the per-particle density
    /// of the pairs' contact compressions x = 1 − η^{−3} over [0, ξ_max) (module docs).
    fn pressure_sample(&mut self) -> f64 {
        let bins = self.params.pressure_bins;
        let xi_max = self.params.pressure_xi_max;
        let width = xi_max / bins as f64;
        let eta_max = (1.0 - xi_max).powf(-1.0 / 3.0);
        let mut counts = vec![0u64; bins];
        for i in 0..self.n() {
            let pi = self.poses[i];
            for k in self.grid.around(self.grid.of[i]) {
                for &j in &self.grid.members[k] {
                    let j = j as usize;
                    if j <= i {
                        continue;
                    }
                    let pj = &self.poses[j];
                    let d = self.test.min_image(&(pi.center - pj.center));
                    let (key, sign) = pair_key(i, j);
                    let mut normal = self.normals.get(&key).map(|n| n * sign);
                    let eta = self.test.eta_below(
                        &pi,
                        pj,
                        &d,
                        eta_max,
                        &mut normal,
                        &mut self.stats.solves,
                    );
                    if let Some(n) = normal {
                        self.normals.insert(key, n * sign);
                    }
                    match eta {
                        Ok(None) => {}
                        Ok(Some((eta, _))) => {
                            let x = (1.0 - eta.powi(-3)).max(0.0);
                            let b = (x / width) as usize;
                            if b < bins {
                                counts[b] += 1;
                            }
                        }
                        Err(()) => self.stats.unsettled_pairs += 1,
                    }
                }
            }
        }
        extrapolate_to_zero(&counts, width, self.n())
    }

    /// βP/ρ and its standard error from the pressure samples (20 blocks; `None` with fewer
    /// than 20 samples).
    pub fn compressibility(&self) -> Option<(f64, f64)> {
        let (mean, err) = block_mean(&self.stats.pressure_samples, 20)?;
        Some((1.0 + mean, err))
    }
}

/// Least-squares intercept at ξ = 0 of the bin densities counts[k]/(N width) at the bin centres.
fn extrapolate_to_zero(counts: &[u64], width: f64, n: usize) -> f64 {
    let b = counts.len() as f64;
    let xs: Vec<f64> = (0..counts.len())
        .map(|k| (k as f64 + 0.5) * width)
        .collect();
    let ys: Vec<f64> = counts
        .iter()
        .map(|&c| c as f64 / (n as f64 * width))
        .collect();
    let (mx, my) = (xs.iter().sum::<f64>() / b, ys.iter().sum::<f64>() / b);
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    my - sxy / sxx * mx
}

/// Mean of `xs` and its standard error from `blocks` contiguous block means (`None` if there
/// are fewer samples than blocks).
pub fn block_mean(xs: &[f64], blocks: usize) -> Option<(f64, f64)> {
    if blocks < 2 || xs.len() < blocks {
        return None;
    }
    let per = xs.len() / blocks;
    let means: Vec<f64> = xs
        .chunks_exact(per)
        .take(blocks)
        .map(|c| c.iter().sum::<f64>() / per as f64)
        .collect();
    let m = means.iter().sum::<f64>() / blocks as f64;
    let var = means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (blocks - 1) as f64;
    Some((m, (var / blocks as f64).sqrt()))
}

/// The Carnahan–Starling compressibility factor of hard spheres, βP/ρ = (1 + φ + φ² − φ³)/(1 − φ)³.
pub fn carnahan_starling(phi: f64) -> f64 {
    (1.0 + phi + phi * phi - phi.powi(3)) / (1.0 - phi).powi(3)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extrapolation_of_a_linear_density_is_exact() {
        // densities 3 − 10 ξ at the bin centres, N = 100, width 0.002
        let (n, w) = (100usize, 0.002);
        let counts: Vec<u64> = (0..10)
            .map(|k| {
                let x = (k as f64 + 0.5) * w;
                ((3.0 - 10.0 * x) * n as f64 * w * 1e6).round() as u64
            })
            .collect();
        let y = extrapolate_to_zero(&counts, w, n) / 1e6;
        assert!((y - 3.0).abs() < 1e-6, "{y}");
    }

    #[test]
    fn grid_neighbourhood_covers_27_distinct_cells() {
        let lattice: Vec<Vector3<f64>> = (0..64)
            .map(|k| Vector3::new((k % 4) as f64, ((k / 4) % 4) as f64, (k / 16) as f64) * 2.5)
            .collect();
        // cells at least 1.01 reach wide: 10 / 2.02 → 4 a side
        let g = Grid::new(10.0, 2.0, &lattice);
        assert_eq!(g.m, 4);
        assert_eq!(g.members.iter().map(Vec::len).sum::<usize>(), 64);
        // a dilute box: no more than 2 N^(1/3) cells a side (3 at least)
        let g = Grid::new(1000.0, 2.0, &[Vector3::new(0.1, 0.1, 0.1)]);
        assert_eq!(g.m, 3);
        let mut cells: Vec<usize> = g.around(0).collect();
        cells.sort_unstable();
        cells.dedup();
        assert_eq!(cells.len(), 27);
        let g1 = Grid::new(5.0, 2.0, &[Vector3::new(0.1, 0.1, 0.1)]);
        assert_eq!(g1.around(0).count(), 1);
    }
}
