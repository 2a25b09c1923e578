//! Eigenmodes of the dynamical matrix and the two counts of quartic modes (section 3.2).
//!
//! - [`Spectrum`]: eigenvalues λ_i and unit eigenvectors ê_i (faer, symmetric), the
//!   translational fraction T_i = Σ_j Σ_{γ∈x,y,z} \[ê_i\]²_{jγ} (eq. 8), and the three global
//!   translations, identified by their overlap with the uniform translations (not by the size of
//!   λ, which for quartic modes can be as small).
//! - (a) [`quartic_by_perturbation`]: ΔU(δ) along each low mode (Fig. 10a); quadratic modes keep
//!   ΔU ∝ δ², quartic ones rise as δ⁴ past δ*. The rule is in [`PerturbationSettings`].
//! - (b) [`quartic_by_rank`]: N_q = (d_f N′ − 3) − rank J with J the contact Jacobian of η;
//!   the rank threshold is derived from the packing's own force-balance residual.

use super::state::State;
use super::AnalysisError;
use faer::{Mat, Side};
use rayon::prelude::*;
use serde::Serialize;

/// Eigen-decomposition of M with the mode diagnostics.
pub struct Spectrum {
    /// Eigenvalues, ascending.
    pub values: Vec<f64>,
    /// Unit eigenvectors as columns (reduced coordinates).
    pub vectors: Mat<f64>,
    /// T_i (eq. 8) of each mode.
    pub translational: Vec<f64>,
    /// Indices of the three global translations.
    pub trivial: [usize; 3],
    /// Weight of each of those modes in the uniform-translation subspace (≈ 1).
    pub trivial_overlap: [f64; 3],
    /// The shift σ of the deflation (the matrix decomposed is M + σ Σ_a t_a t_aᵀ): eigenpairs
    /// are accurate to rounding relative to ‖M‖ + |σ|.
    pub deflation_shift: f64,
}

impl Spectrum {
    /// Indices of the non-trivial modes in ascending order of λ (d_f N′ − 3 of them).
    pub fn nontrivial(&self) -> Vec<usize> {
        (0..self.values.len())
            .filter(|i| !self.trivial.contains(i))
            .collect()
    }
}

/// Symmetric eigendecomposition of `m` (d_f coordinates per particle, translations first).
pub fn spectrum(m: &Mat<f64>, dof: usize) -> Result<Spectrum, AnalysisError> {
    let n = m.nrows();
    if n < 3 || !n.is_multiple_of(dof) {
        return Err(AnalysisError::Input(format!(
            "dynamical matrix of dimension {n} for d_f = {dof}"
        )));
    }
    let np = n / dof;
    // Deflation: the uniform translations t_a (entries 1/√N′ on coordinate a of every particle)
    // are exact zero modes of M, but near jamming onset the quartic eigenvalues (∝ pressure)
    // reach the finite-difference noise (~1e-10), and a plain decomposition mixes them with the
    // translations. Adding σ Σ_a t_a t_aᵀ with σ below the whole spectrum splits the translations
    // off exactly, leaving every other eigenvector orthogonal to them; their λ are then the
    // Rayleigh quotients t_aᵀ M t_a of the original matrix (≈ 0, the residual of its
    // translational invariance).
    let bound = (0..n)
        .map(|r| (0..n).map(|c| m[(r, c)].abs()).sum::<f64>())
        .fold(0.0, f64::max);
    // below −ρ(M) (the largest absolute row sum bounds the spectral radius)
    let sigma = -(1.0 + bound);
    let mut md = m.to_owned();
    for a in 0..3 {
        for p in 0..np {
            for q in 0..np {
                md[(p * dof + a, q * dof + a)] += sigma / np as f64;
            }
        }
    }
    fixed_parallelism();
    let evd = md
        .self_adjoint_eigen(Side::Lower)
        .map_err(|e| AnalysisError::Numerical(format!("eigendecomposition: {e:?}")))?;
    let s = evd.S();
    let u = evd.U();
    // the three lowest are the translations (at ≈ σ); their λ from the original matrix
    let rayleigh = |k: usize| -> f64 {
        let v: Vec<f64> = (0..n).map(|r| u[(r, k)]).collect();
        (0..n)
            .map(|r| v[r] * (0..n).map(|c| m[(r, c)] * v[c]).sum::<f64>())
            .sum()
    };
    let raw: Vec<f64> = (0..n)
        .map(|i| if i < 3 { rayleigh(i) } else { s[i] })
        .collect();
    let mut idx: Vec<usize> = (0..n).collect();
    idx.sort_by(|&a, &b| raw[a].total_cmp(&raw[b]));
    let values: Vec<f64> = idx.iter().map(|&i| raw[i]).collect();
    let vectors = Mat::from_fn(n, n, |r, c| u[(r, idx[c])]);
    let translational = (0..n)
        .map(|i| {
            (0..np)
                .map(|p| {
                    (0..3)
                        .map(|a| vectors[(p * dof + a, i)].powi(2))
                        .sum::<f64>()
                })
                .sum()
        })
        .collect();
    // overlap with span{uniform x, y, z translations}: Σ_a (t_a · e)², t_a = e_a/√N′ per particle
    let overlap: Vec<f64> = (0..n)
        .map(|i| {
            (0..3)
                .map(|a| {
                    let d: f64 = (0..np).map(|p| vectors[(p * dof + a, i)]).sum();
                    d * d / np as f64
                })
                .sum()
        })
        .collect();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| overlap[b].total_cmp(&overlap[a]));
    let mut trivial = [order[0], order[1], order[2]];
    trivial.sort_unstable();
    Ok(Spectrum {
        values,
        vectors,
        translational,
        trivial,
        trivial_overlap: trivial.map(|i| overlap[i]),
        deflation_shift: sigma,
    })
}

/// Settings and classification rule of the perturbation count (a).
///
/// For each probed mode ê, ΔU(δ) = [U(ξ₀ + δê) + U(ξ₀ − δê)]/2 − U(ξ₀) on a log grid of δ (the
/// even part: it cancels the residual gradient and the cubic term), both for the total energy
/// (saved for Fig. 10a) and for the energy of the jammed state's contacts only
/// ([`network_energy`]). With the contacts' overlaps changing as Δη = Jêδ + O(δ²), a quadratic
/// mode (Jê ≠ 0) keeps ΔU ∝ δ², while a quartic mode (Jê = 0) has ΔU = ½λδ² + O(δ⁴) whose δ⁴
/// term wins past δ* ~ √λ.
///
/// **Rule:** on the points where at most `max_open_fraction` (½) of the jammed network's
/// contacts have opened, a mode is quartic when both
/// 1. the largest local slope s(δ) exceeds `slope_threshold` (2.5: clearly steeper than δ²), s
///    the least-squares slope of ln ΔU_network against ln δ over one decade [δ, 10δ] (sliding,
///    so the δ⁴ regime is found wherever δ* falls: it scales with the pressure and with λ), and
/// 2. the energy exceeds its harmonic part: max_δ ΔU_network / (½λδ²) > `excess_threshold` (3).
///
/// Why the open fraction: a quadratic mode (Jê ≠ 0) opens contacts at first order, and while it
/// does its one-sided contacts give way, so ΔU stays at or below ½λδ²; a quartic mode opens them
/// only at second order and stiffens, ΔU/(½λδ²) ~ (δ/δ*)². Once most of the network is open the
/// curve no longer describes the jammed packing, and both kinds rise steeply as second-order
/// geometry takes over (a prolate spheroid packing at N = 400: quadratic modes with more than
/// half the network open reach excesses of 10 and slopes of 3).
///
/// Measured margins with these settings (fixtures at N = 32: spheres, prolate spheroid,
/// self-dual ellipsoid, superball p = 1.5; N = 400: prolate spheroid, near-spherical superball
/// p = 1.02 at the quartic/quadratic boundary): quadratic modes have excess ≤ 1.6 and slope
/// ≤ 2.44, quartic modes excess ≥ 7.6 and slope ≥ 2.84.
///
/// Points with ΔU below `resolution` × U₀ are skipped (the solver's noise, ~1e-12 relative,
/// would make slopes and ratios there meaningless). Modes are probed in ascending λ (quartic modes are
/// the lowest, Fig. 9) until `stop_after` consecutive quadratic modes, so the count does not
/// depend on knowing N_c.
///
/// Why the network energy: in the total energy, gaps to near neighbours close once δ exceeds
/// them (g(r) is dense near contact), and those new contacts make quadratic modes rise faster
/// than δ² as well (measured on a sphere packing at N = 400: total-energy slopes 2.4–3.0 over
/// [0.1, 1], network-energy slopes 1.4–1.8).
///
/// Both criteria are maxima over the grid, so a mode is quartic as soon as they hold on the
/// points computed so far: a mode without total-energy curve stops there (its curve ends at the
/// point that decided it), and the count is the one the whole grid gives.
///
/// The grid is in units of the rms displacement per particle, δ/√N′, so that one setting suits
/// every N: the defaults span 1e-8 to 0.05 per particle (δ = 2e-7 to 1 at N′ = 400).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct PerturbationSettings {
    /// Smallest rms displacement per particle, δ/√N′ (length units). Default 1e-8.
    pub per_particle_min: f64,
    /// Largest rms displacement per particle. Default 0.05.
    pub per_particle_max: f64,
    /// Grid points per decade. Default 3.
    pub per_decade: usize,
    /// Largest windowed slope above which a mode is quartic. Default 2.5.
    pub slope_threshold: f64,
    /// Smallest ratio max ΔU/(½λδ²) of a quartic mode. Default 3.
    pub excess_threshold: f64,
    /// Points where more than this fraction of the jammed network's contacts has opened (at +δ
    /// or −δ) are not classified. Default 0.5.
    pub max_open_fraction: f64,
    /// Smallest ΔU, relative to U₀, used for slopes. Default 1e-6.
    pub resolution: f64,
    /// Total-energy curves (the whole system re-solved, new contacts included) for every this
    /// many probed modes; the classification uses the network energy only. Such a curve runs the
    /// whole grid and costs about as much as the network curves of several quartic modes, so
    /// they are sparse: enough to see ΔU(δ) over the spectrum. Default 50.
    pub total_every: usize,
    /// Stop after this many consecutive quadratic modes. Default 20.
    pub stop_after: usize,
    /// Probe at most this many modes (0: no limit). Default 0.
    pub max_modes: usize,
    /// Skip this many of the lowest non-trivial modes (for inspecting a range; the count is
    /// then partial). Default 0.
    pub start: usize,
    /// Smallest rms displacement per particle of the classified part of each curve (the full
    /// grid from `per_particle_min` is evaluated only for the modes with total-energy curves).
    /// Default 1e-5: below it ΔU is far under the resolution for every mode measured.
    pub classify_min: f64,
}

impl Default for PerturbationSettings {
    fn default() -> Self {
        PerturbationSettings {
            per_particle_min: 1e-8,
            per_particle_max: 0.05,
            per_decade: 3,
            slope_threshold: 2.5,
            excess_threshold: 3.0,
            max_open_fraction: 0.5,
            resolution: 1e-6,
            total_every: 50,
            stop_after: 20,
            max_modes: 0,
            start: 0,
            classify_min: 1e-5,
        }
    }
}

impl PerturbationSettings {
    /// The δ grid for N′ particles, ascending: exactly `per_decade` points per decade from the
    /// smallest amplitude to the last point at or below the largest.
    pub fn grid(&self, n_prime: usize) -> Vec<f64> {
        let s = (n_prime.max(1) as f64).sqrt();
        let decades = (self.per_particle_max / self.per_particle_min).log10();
        let steps = (decades * self.per_decade as f64 + 1e-9).floor() as usize;
        (0..=steps)
            .map(|k| self.per_particle_min * s * 10f64.powf(k as f64 / self.per_decade as f64))
            .collect()
    }

    fn validate(&self) -> Result<(), AnalysisError> {
        if !(self.per_particle_min > 0.0
            && self.per_particle_max >= 10.0 * self.per_particle_min
            && self.per_decade >= 2
            && self.resolution >= 0.0
            && self.stop_after >= 1)
        {
            return Err(AnalysisError::Input(format!(
                "perturbation settings: need 0 < min, max ≥ 10 min, ≥ 2 points per decade, \
                 resolution ≥ 0, stop_after ≥ 1; got {self:?}"
            )));
        }
        Ok(())
    }
}

/// ΔU(δ) along one mode.
#[derive(Clone, Debug, Serialize)]
pub struct DeltaUCurve {
    /// Mode index (ascending λ, trivial modes included in the numbering).
    pub mode: usize,
    pub lambda: f64,
    pub translational: f64,
    pub deltas: Vec<f64>,
    /// Even part [U(+δ) + U(−δ)]/2 − U₀ of the total energy (NaN for modes where it was not
    /// computed, see `total_every`).
    pub delta_u: Vec<f64>,
    pub delta_u_plus: Vec<f64>,
    pub delta_u_minus: Vec<f64>,
    /// All contacts at +δ (0 where the total energy was not computed).
    pub contacts_plus: Vec<usize>,
    /// Contacts of the jammed network open at +δ.
    pub opened_plus: Vec<usize>,
    /// Even part of ΔU over the jammed state's contacts only (no new contacts).
    pub delta_u_network: Vec<f64>,
    /// Largest one-decade log-log slope of `delta_u_network` (the classified one; NaN if no
    /// window is resolved).
    pub slope: f64,
    /// The δ at the start of that window.
    pub slope_at: f64,
    /// max_δ ΔU_network/(½λδ²) over the resolved points (∞ for λ ≤ 0).
    pub excess: f64,
    /// The same largest slope of the total ΔU.
    pub slope_total: f64,
    pub quartic: bool,
}

/// Result of count (a).
#[derive(Clone, Debug, Serialize)]
pub struct PerturbationCount {
    pub n_quartic: usize,
    pub probed: usize,
    /// Whether probing stopped on the run of quadratic modes (false: it hit `max_modes` or ran
    /// out of modes, so the count is a lower bound).
    pub complete: bool,
    pub curves: Vec<DeltaUCurve>,
}

/// Count (a): ΔU(δ) along the low non-trivial modes, classified by the rule of
/// [`PerturbationSettings`].
pub fn quartic_by_perturbation(
    state: &State,
    spec: &Spectrum,
    settings: &PerturbationSettings,
) -> Result<PerturbationCount, AnalysisError> {
    settings.validate()?;
    let grid = settings.grid(state.n_prime());
    let mut base = state.sub.clone();
    base.settings = super::dynamical::tight_settings();
    let u0 = base.energy()?;
    let modes: Vec<usize> = spec.nontrivial().into_iter().skip(settings.start).collect();
    let limit = if settings.max_modes == 0 {
        modes.len()
    } else {
        settings.max_modes.min(modes.len())
    };
    let mut curves = vec![];
    let mut run = 0;
    let mut complete = false;
    // modes in batches of 2 (one per core) keep the stop rule exact up to one extra mode; the
    // batch is fixed, not the thread count, so that the modes probed do not depend on it
    let batch = 2;
    let mut k = 0;
    while k < limit {
        let chunk: Vec<(usize, usize)> =
            (k..(k + batch).min(limit)).map(|x| (x, modes[x])).collect();
        let done: Vec<DeltaUCurve> = chunk
            .par_iter()
            .map(|&(x, m)| probe(state, spec, x, m, &base, u0, &grid, settings))
            .collect::<Result<_, _>>()?;
        for c in done {
            run = if c.quartic { 0 } else { run + 1 };
            curves.push(c);
            if run >= settings.stop_after {
                complete = true;
                break;
            }
        }
        if complete {
            break;
        }
        k += batch;
    }
    Ok(PerturbationCount {
        n_quartic: curves.iter().filter(|c| c.quartic).count(),
        probed: curves.len(),
        complete: complete && settings.start == 0,
        curves,
    })
}

#[allow(clippy::too_many_arguments)]
fn probe(
    state: &State,
    spec: &Spectrum,
    index: usize,
    mode: usize,
    base: &crate::energy::System,
    u0: f64,
    grid: &[f64],
    settings: &PerturbationSettings,
) -> Result<DeltaUCurve, AnalysisError> {
    let e: Vec<f64> = spec.vectors.col(mode).iter().copied().collect();
    let dir = state.basis.to_system(&e);
    let total = index.is_multiple_of(settings.total_every.max(1));
    let from = settings.classify_min * (state.n_prime() as f64).sqrt() * (1.0 - 1e-9);
    let grid: Vec<f64> = if total {
        grid.to_vec()
    } else {
        grid.iter().copied().filter(|&d| d >= from).collect()
    };
    let grid = &grid[..];
    let mut plus = vec![];
    let mut minus = vec![];
    let mut contacts_plus = vec![];
    let mut opened_plus = vec![];
    let mut net_plus = vec![];
    let mut net_minus = vec![];
    let mut opened_max = vec![];
    let un0 = network_energy(state, &dir, 0.0, &mut jammed_starts(state))?.0;
    // each side of the curve continues from its previous point
    let mut starts = [jammed_starts(state), jammed_starts(state)];
    let lambda = spec.values[mode];
    let n_c = state.sub_contacts.len() as f64;
    let mut verdict = Verdict::default();
    for (m, &d) in grid.iter().enumerate() {
        let [start_plus, start_minus] = &mut starts;
        for (s, out, net, start) in [
            (1.0, &mut plus, &mut net_plus, start_plus),
            (-1.0, &mut minus, &mut net_minus, start_minus),
        ] {
            let (un, open) = network_energy(state, &dir, s * d, start)?;
            net.push(un - un0);
            let mut n_total = 0;
            if total {
                let mut sys = base.clone();
                sys.retract(&dir.iter().map(|x| s * d * x).collect::<Vec<_>>());
                out.push(sys.energy()? - u0);
                n_total = sys.last_contacts().len();
            } else {
                out.push(f64::NAN);
            }
            if s > 0.0 {
                contacts_plus.push(n_total);
                opened_plus.push(open);
                opened_max.push(open);
            } else if let Some(m) = opened_max.last_mut() {
                *m = (*m).max(open);
            }
        }
        let net_even = even_part(&net_plus, &net_minus);
        verdict = classify(
            &grid[..=m],
            &net_even,
            &opened_max,
            (lambda, un0, n_c),
            settings,
        );
        // the verdict's slope and excess are maxima over the points so far, so once both pass
        // their thresholds the mode is quartic whatever the rest of the grid holds: a mode
        // without total-energy curve stops there
        if verdict.quartic && !total {
            break;
        }
    }
    let grid = &grid[..opened_max.len()];
    let net_even = even_part(&net_plus, &net_minus);
    let even = even_part(&plus, &minus);
    let (slope_total, _) = max_window_slope(grid, &even, settings.resolution * u0);
    Ok(DeltaUCurve {
        mode,
        lambda: spec.values[mode],
        translational: spec.translational[mode],
        deltas: grid.to_vec(),
        delta_u: even,
        delta_u_plus: plus,
        delta_u_minus: minus,
        contacts_plus,
        opened_plus,
        delta_u_network: net_even,
        slope: verdict.slope,
        slope_at: verdict.slope_at,
        excess: verdict.excess,
        slope_total,
        quartic: verdict.quartic,
    })
}

/// [U(+δ) + U(−δ)]/2 − U₀ from the two one-sided changes.
fn even_part(plus: &[f64], minus: &[f64]) -> Vec<f64> {
    plus.iter().zip(minus).map(|(a, b)| 0.5 * (a + b)).collect()
}

/// The classification of one mode's network-energy curve (the rule of
/// [`PerturbationSettings`]).
#[derive(Clone, Copy, Debug)]
struct Verdict {
    slope: f64,
    slope_at: f64,
    excess: f64,
    quartic: bool,
}

impl Default for Verdict {
    fn default() -> Self {
        Verdict {
            slope: f64::NAN,
            slope_at: f64::NAN,
            excess: f64::NAN,
            quartic: false,
        }
    }
}

/// Classifies the even network-energy change `net_even` over `grid` (points where more than
/// `max_open_fraction` of the n_c contacts opened are left out): the largest windowed slope,
/// the largest excess over ½λδ², and whether both pass their thresholds.
fn classify(
    grid: &[f64],
    net_even: &[f64],
    opened_max: &[usize],
    (lambda, un0, n_c): (f64, f64, f64),
    settings: &PerturbationSettings,
) -> Verdict {
    let intact: Vec<f64> = net_even
        .iter()
        .zip(opened_max)
        .map(|(&u, &o)| {
            if o as f64 <= settings.max_open_fraction * n_c {
                u
            } else {
                f64::NAN
            }
        })
        .collect();
    let (slope, slope_at) = max_window_slope(grid, &intact, settings.resolution * un0);
    let excess = grid
        .iter()
        .zip(&intact)
        .filter(|(_, &u)| u > settings.resolution * un0 && u > 0.0)
        .map(|(&d, &u)| {
            if lambda > 0.0 {
                u / (0.5 * lambda * d * d)
            } else {
                f64::INFINITY
            }
        })
        .fold(f64::NAN, f64::max);
    Verdict {
        slope,
        slope_at,
        excess,
        quartic: slope > settings.slope_threshold && excess > settings.excess_threshold,
    }
}

/// The largest least-squares slope of ln ΔU against ln δ over one-decade windows [δ, 10δ] of
/// the grid whose values all exceed `floor` (> 0), and the δ where that window starts;
/// (NaN, NaN) when no window qualifies.
pub fn max_window_slope(deltas: &[f64], du: &[f64], floor: f64) -> (f64, f64) {
    let mut best = (f64::NAN, f64::NAN);
    for a in 0..deltas.len() {
        let end = deltas[a] * 10.0 * (1.0 + 1e-9);
        let b = deltas.iter().rposition(|&d| d <= end).unwrap_or(a);
        if b <= a || deltas[b] < deltas[a] * 10.0 * (1.0 - 1e-9) {
            continue;
        }
        if du[a..=b].iter().any(|&u| !(u > floor && u > 0.0)) {
            continue;
        }
        let pts: Vec<(f64, f64)> = (a..=b).map(|k| (deltas[k].ln(), du[k].ln())).collect();
        let n = pts.len() as f64;
        let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
        let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
        let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
        let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
        let s = sxy / sxx;
        if best.0.is_nan() || s > best.0 {
            best = (s, deltas[a]);
        }
    }
    best
}

/// Result of count (b).
#[derive(Clone, Debug, Serialize)]
pub struct RankCount {
    /// rank J.
    pub rank: usize,
    /// N_q = (d_f N′ − 3) − rank J.
    pub n_quartic: i64,
    /// Singular values of J, descending.
    #[serde(skip)]
    pub singular_values: Vec<f64>,
    /// The threshold: singular values above it count towards the rank.
    pub threshold: f64,
    /// Force-balance bound ‖Jᵀu′‖/‖u′‖ (u′_c = dU/dη_c): one singular value is at most this.
    pub self_stress_bound: f64,
    /// Rounding floor ε · max(N_c, d_f N′) · σ_max.
    pub noise_floor: f64,
    /// Smallest singular value above the threshold and largest below it (None if none).
    pub sigma_above: Option<f64>,
    pub sigma_below: Option<f64>,
}

/// Safety factor of the rank threshold over the larger of the self-stress bound and the floor.
pub const RANK_SAFETY: f64 = 10.0;

/// Count (b) from the contact Jacobian `j` (N_c × d_f N′) and the pair energies' dU/dη.
///
/// Threshold: a state of self-stress s has ‖Jᵀs‖ = 0 at exact force balance; at the measured
/// packing the contact forces u′ give ‖Jᵀu′‖/‖u′‖ = the residual, an upper bound on the smallest
/// singular value that the self-stress leaves. Singular values up to `RANK_SAFETY` times that
/// bound (or the rounding floor, if larger) are counted as zero. A packing whose residual is not
/// far below its genuinely small singular values has no clean gap: `sigma_above / threshold`
/// says how clean the cut is.
pub fn quartic_by_rank(j: &Mat<f64>, state: &State) -> Result<RankCount, AnalysisError> {
    let (nc, n) = (j.nrows(), j.ncols());
    let sv = if nc == 0 {
        vec![]
    } else {
        j.singular_values()
            .map_err(|e| AnalysisError::Numerical(format!("SVD of J: {e:?}")))?
    };
    let smax = sv.first().copied().unwrap_or(0.0);
    let noise_floor = f64::EPSILON * nc.max(n) as f64 * smax;
    // u′_c = dU/dη = −2η(1 − η²)
    let up: Vec<f64> = state
        .sub_contacts
        .iter()
        .map(|c| -2.0 * c.eta * (1.0 - c.eta * c.eta))
        .collect();
    let unorm = up.iter().map(|x| x * x).sum::<f64>().sqrt();
    let mut jt_u = vec![0.0; n];
    for (r, u) in up.iter().enumerate() {
        for (c, x) in jt_u.iter_mut().enumerate() {
            *x += j[(r, c)] * u;
        }
    }
    let res = jt_u.iter().map(|x| x * x).sum::<f64>().sqrt();
    let self_stress_bound = if unorm > 0.0 { res / unorm } else { 0.0 };
    let threshold = RANK_SAFETY * self_stress_bound.max(noise_floor);
    let rank = sv.iter().filter(|&&s| s > threshold).count();
    let sigma_above = sv.iter().copied().rfind(|&s| s > threshold);
    let sigma_below = sv.iter().copied().find(|&s| s <= threshold);
    Ok(RankCount {
        rank,
        n_quartic: n as i64 - 3 - rank as i64,
        singular_values: sv,
        threshold,
        self_stress_bound,
        noise_floor,
        sigma_above,
        sigma_below,
    })
}

/// Warm starts of the jammed state's contacts, one per contact of `state.sub_contacts`.
pub fn jammed_starts(state: &State) -> Vec<crate::contact::WarmStart> {
    state
        .sub_contacts
        .iter()
        .map(|c| super::dynamical::warm_start_of(&state.sub, c))
        .collect()
}

/// U summed over the jammed state's contacts only, with every particle moved by `delta` times
/// the system-coordinate direction `dir` (as [`crate::energy::System::retract`] would), and the
/// number of those contacts that opened. New contacts with particles that were apart are left
/// out: they are not constraints of the jammed network, and their energy (gaps closing at
/// δ ≳ gap) would make even quadratic modes rise faster than δ².
///
/// Each contact is solved from `warm` (one start per contact of `state.sub_contacts`, from
/// [`jammed_starts`] or an earlier call along the same direction) and its start is replaced by
/// the solution: along a mode's growing δ the previous point is the closer start.
pub fn network_energy(
    state: &State,
    dir: &[f64],
    delta: f64,
    warm: &mut [crate::contact::WarmStart],
) -> Result<(f64, usize), AnalysisError> {
    use crate::contact::contact;
    use crate::geometry::Pose;
    use nalgebra::{UnitQuaternion, Vector3};
    let sys = &state.sub;
    let settings = super::dynamical::tight_settings();
    let k = state.basis.k;
    let poses: Vec<Pose> = (0..sys.n())
        .map(|i| {
            let d = &dir[i * k..(i + 1) * k];
            let c = sys.centers[i] + delta * Vector3::new(d[0], d[1], d[2]);
            if k == 3 {
                return Pose::new(c, sys.orientations[i]);
            }
            let th = Vector3::new(d[3], d[4], d[5]) * (delta / sys.rot_length);
            let mut q = UnitQuaternion::from_scaled_axis(th) * sys.orientations[i];
            q.renormalize();
            Pose::new(c, q)
        })
        .collect();
    let l = sys.pbc.length();
    let parts: Vec<(f64, usize)> = state
        .sub_contacts
        .par_iter()
        .zip(warm.par_iter_mut())
        .map(|(c, w)| {
            let (i, j) = (c.pair.i as usize, c.pair.j as usize);
            let cj = poses[j].center + c.pair.offset(l);
            let pj = poses[j].with_center(cj);
            let s = contact(&sys.shape, &poses[i], &sys.shape, &pj, &settings, Some(w))?;
            *w = s.warm_start(&cj);
            Ok(if s.eta < 1.0 {
                let z = 1.0 - s.eta * s.eta;
                (0.5 * z * z, 0)
            } else {
                (0.0, 1)
            })
        })
        .collect::<Result<_, AnalysisError>>()?;
    Ok((
        parts.iter().map(|p| p.0).sum(),
        parts.iter().map(|p| p.1).sum(),
    ))
}

/// Threads faer splits a decomposition into: fixed, so that eigenvalues and eigenvectors have
/// the same bits whatever the size of the rayon pool (faer's default follows the pool, and its
/// blocked reductions then round differently: fig9's λ moved by 7e-8 relative between one and two
/// threads). The split is only the work's partition; a smaller pool runs the parts in turn.
pub(crate) const DECOMPOSITION_THREADS: usize = 2;

/// Sets faer's global parallelism to [`DECOMPOSITION_THREADS`] (before every decomposition, so
/// that no other caller's setting leaks in).
pub(crate) fn fixed_parallelism() {
    faer::set_global_parallelism(faer::Par::rayon(DECOMPOSITION_THREADS));
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a model quartic curve ΔU = ½λδ² (1 + (δ/δ*)²) the verdict, once it holds on a prefix
    /// of the grid, holds on every longer prefix, with slope and excess that only grow; a
    /// harmonic curve is never quartic.
    #[test]
    fn the_verdict_on_a_prefix_is_the_verdict_on_the_grid() {
        let settings = PerturbationSettings::default();
        let grid = settings.grid(400);
        let (lambda, un0, n_c) = (1e-3, 1e-8, 1000.0);
        let closed = vec![0; grid.len()];
        let curve = |star: f64| -> Vec<f64> {
            grid.iter()
                .map(|d| 0.5 * lambda * d * d * (1.0 + (d / star).powi(2)))
                .collect()
        };
        let quartic = curve(0.05);
        let first = (1..=grid.len())
            .find(|&m| {
                classify(
                    &grid[..m],
                    &quartic[..m],
                    &closed[..m],
                    (lambda, un0, n_c),
                    &settings,
                )
                .quartic
            })
            .expect("the model curve is quartic on the grid");
        assert!(first < grid.len(), "decided before the end of the grid");
        let mut last = classify(
            &grid[..first],
            &quartic[..first],
            &closed[..first],
            (lambda, un0, n_c),
            &settings,
        );
        for m in first..=grid.len() {
            let v = classify(
                &grid[..m],
                &quartic[..m],
                &closed[..m],
                (lambda, un0, n_c),
                &settings,
            );
            assert!(v.quartic && v.slope >= last.slope && v.excess >= last.excess);
            last = v;
        }
        let harmonic = curve(f64::INFINITY);
        let v = classify(&grid, &harmonic, &closed, (lambda, un0, n_c), &settings);
        assert!(!v.quartic && (v.slope - 2.0).abs() < 1e-9, "{v:?}");
    }
}
