//! One packing analysed: network, onset check, order, curvature and (with `modes`) the dynamical
//! matrix, its spectrum and both quartic-mode counts, as one serialisable [`Report`] plus the
//! tables behind Figs. 9, 10, 13 and 14.

use super::curvature::{contact_curvatures, Stats};
use super::dynamical::{contact_jacobian, dynamical_matrix, min_overlap};
use super::modes::{
    quartic_by_perturbation, quartic_by_rank, spectrum, DeltaUCurve, PerturbationSettings,
};
use super::order::{neighbors, order, Order};
use super::state::State;
use super::AnalysisError;
use crate::energy::force_balance;
use crate::geometry::ShapeSpec;
use crate::io::Packing;
use faer::Side;
use serde::Serialize;
use std::time::Instant;

/// What to compute.
#[derive(Clone, Debug, Default)]
pub struct AnalyzeOptions {
    /// Build M, its spectrum and both quartic counts. Default false (all defaults: `Default`).
    pub modes: bool,
    /// Finite-difference step of M (length units; rotations as ξ = ℓθ). `None` (default):
    /// [`auto_step`].
    pub step: Option<f64>,
    /// Further steps for the step study (eigenvalues compared with those at `step`). Default none.
    pub step_study: Vec<f64>,
    pub perturbation: PerturbationSettings,
    /// Memory the dense matrices may use, bytes; `None`: the system's available memory.
    pub memory_limit: Option<u64>,
}

/// The report of one packing (the `--json` object).
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub shape: ShapeSpec,
    pub n: usize,
    pub dof: usize,
    pub phi: f64,
    pub z: f64,
    /// N_c: contacts between non-rattlers.
    pub n_contacts: usize,
    pub n_contacts_all: usize,
    pub n_rattlers: usize,
    pub n_prime: usize,
    /// N_c^iso = d_f N′ − 2.
    pub n_contacts_iso: usize,
    pub u_per_particle: f64,
    pub pressure: f64,
    pub force_balance: f64,
    /// Smallest and median overlap 1 − η among the N_c contacts.
    pub min_overlap: f64,
    pub median_overlap: f64,
    /// Jammed (overlaps), force-balanced and U/N ≤ 2 U_tol of the protocol that made it.
    pub at_onset: bool,
    /// Why the packing is not at onset, or other warnings (e.g. the step is not far below the
    /// smallest overlap).
    pub notes: Vec<String>,
    /// S2, C4, literal C4 and the means of the local ones over particles with contacts
    /// (flattened into the JSON).
    #[serde(flatten)]
    pub order: Order,
    /// Scaled Gaussian curvature K_G at the contacts, both sides (2 N_c values).
    pub curvature: Stats,
    /// Quartic modes by ΔU(δ) (a); `None` without `modes`.
    pub n_quartic_perturbation: Option<usize>,
    /// Quartic modes by rank J (b).
    pub n_quartic_rank: Option<i64>,
    /// N_c = N_c^iso − N_q for both counts.
    pub relation_holds: Option<bool>,
    pub modes: Option<ModesReport>,
}

/// The dynamical-matrix part of the report.
#[derive(Clone, Debug, Serialize)]
pub struct ModesReport {
    /// d_f N′.
    pub dim: usize,
    pub step: f64,
    /// ‖M − Mᵀ‖/‖M + Mᵀ‖ before symmetrisation.
    pub asymmetry: f64,
    /// The three global translations: index, λ, overlap with uniform translations.
    pub trivial: Vec<(usize, f64, f64)>,
    /// Smallest and largest non-trivial eigenvalue.
    pub lambda_min: f64,
    pub lambda_max: f64,
    /// Non-trivial eigenvalues below −1e-6 λ_max.
    pub n_negative: usize,
    pub perturbation_probed: usize,
    pub perturbation_complete: bool,
    pub rank: usize,
    /// States of self-stress N_c − rank J (1 without redundant contacts).
    pub n_self_stress: usize,
    pub rank_threshold: f64,
    pub self_stress_bound: f64,
    pub sigma_above: Option<f64>,
    pub sigma_below: Option<f64>,
    pub counts_agree: bool,
    /// N_c^iso − N_c (what both counts should give).
    pub expected_quartic: i64,
    pub memory_estimate_bytes: u64,
    pub step_study: Vec<StepStudyRow>,
    pub seconds_matrix: f64,
    pub seconds_eigen: f64,
    pub seconds_rank: f64,
    pub seconds_perturbation: f64,
}

/// Eigenvalues at another step against those at the main step.
#[derive(Clone, Debug, Serialize)]
pub struct StepStudyRow {
    pub step: f64,
    /// max |λ(h) − λ(h₀)| over the non-trivial modes.
    pub max_abs_diff: f64,
    /// max |λ(h) − λ(h₀)| / |λ(h₀)| over the non-trivial modes with λ(h₀) ≥ 1e-3 λ_max.
    pub max_rel_diff_stiff: f64,
    /// max |λ(h) − λ(h₀)| over the lowest 50 non-trivial modes.
    pub max_abs_diff_lowest50: f64,
}

/// One row of the eigenvalue table.
#[derive(Clone, Debug, Serialize)]
pub struct EigenRow {
    pub index: usize,
    pub lambda: f64,
    /// T_i (eq. 8).
    pub translational: f64,
    pub trivial: bool,
    /// Classified by (a) if probed.
    pub quartic: Option<bool>,
}

/// One row of the ΔU(δ) table.
#[derive(Clone, Debug, Serialize)]
pub struct DeltaURow {
    pub mode: usize,
    pub lambda: f64,
    pub translational: f64,
    pub delta: f64,
    pub delta_u: f64,
    pub delta_u_plus: f64,
    pub delta_u_minus: f64,
    pub contacts_plus: usize,
    pub opened_plus: usize,
    pub delta_u_network: f64,
    pub slope: f64,
    pub slope_at: f64,
    pub excess: f64,
    pub slope_total: f64,
    pub quartic: bool,
}

/// One row of the contact table (original particle indices).
#[derive(Clone, Debug, Serialize)]
pub struct ContactRow {
    pub i: usize,
    pub j: usize,
    pub eta: f64,
    pub k_gauss_i: Option<f64>,
    pub k_gauss_j: Option<f64>,
}

/// One row of the per-particle local-order table.
#[derive(Clone, Debug, Serialize)]
pub struct LocalRow {
    pub particle: usize,
    pub rattler: bool,
    pub neighbors: usize,
    pub s2_local: Option<f64>,
    pub c4_local: Option<f64>,
    pub c4_literal_local: Option<f64>,
}

/// The report and its tables.
pub struct Analysis {
    pub report: Report,
    pub eigen: Vec<EigenRow>,
    pub delta_u: Vec<DeltaURow>,
    pub singular_values: Vec<f64>,
    pub contacts: Vec<ContactRow>,
    pub local: Vec<LocalRow>,
}

/// Bytes the dense part of `--modes` needs for d_f N′ = `dim` and `nc` contacts: M, its copy
/// inside the eigensolver, the eigenvectors and the solver workspace (~4.5 dim² doubles
/// measured at dim = 2400, budgeted as 5), plus J and its SVD workspace (2 nc·dim).
pub fn memory_estimate(dim: usize, nc: usize) -> u64 {
    let d = dim as u64;
    8 * (5 * d * d + 2 * nc as u64 * d) + (64 << 20)
}

/// The default finite-difference step: 1e-9 (the paper's "< 1e-8"), lowered to 1/100 of the
/// smallest overlap along the normal when that is smaller, but not below 1e-11, where solver
/// noise (~1e-16 relative in the gradient) would reach 1e-5 of the matrix entries.
pub fn auto_step(min_overlap_length: f64) -> f64 {
    (1e-2 * min_overlap_length).clamp(1e-11, 1e-9)
}

/// Available memory (MemAvailable of /proc/meminfo), if readable.
pub fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

fn param(p: &Packing, key: &str, default: f64) -> f64 {
    p.protocol
        .params
        .get(key)
        .and_then(|v| v.as_f64())
        .unwrap_or(default)
}

/// Analyses one packing.
pub fn analyze(packing: &Packing, opts: &AnalyzeOptions) -> Result<Analysis, AnalysisError> {
    let state = State::new(packing)?;
    let full = &state.full;
    let shape = full.shape;
    let n = full.n();
    let net = &state.network;
    let mut notes = vec![];

    // energy, force balance, onset
    let mut sys = full.clone();
    let k = sys.coords_per_particle();
    let mut grad = vec![0.0; k * n];
    let u = sys.energy_grad(&mut grad)?;
    let u_per_particle = u / n as f64;
    let balance = force_balance(&grad, k, &state.contacts);
    let pressure = crate::energy::System::pressure(&state.contacts, full.pbc.volume());
    let u_tol = param(packing, "u_tol", 1e-10);
    let fb_tol = param(packing, "force_balance_tol", 1e-4);
    if state.sub_contacts.is_empty() {
        notes.push("no contacts between non-rattlers: not jammed".to_string());
    }
    if u_per_particle > 2.0 * u_tol {
        notes.push(format!(
            "U/N = {u_per_particle:.3e} > 2 U_tol = {:.1e}: above jamming onset",
            2.0 * u_tol
        ));
    }
    if balance > fb_tol {
        notes.push(format!(
            "force balance {balance:.2e} > {fb_tol:.1e}: not a static packing"
        ));
    }
    let at_onset = notes.is_empty();
    let mut overlaps: Vec<f64> = state.sub_contacts.iter().map(|c| 1.0 - c.eta).collect();
    overlaps.sort_by(f64::total_cmp);
    let min_ov = min_overlap(&state.sub_contacts);
    let median_overlap = overlaps.get(overlaps.len() / 2).copied().unwrap_or(0.0);

    // order (all particles)
    let nbrs = neighbors(
        n,
        state
            .contacts
            .iter()
            .map(|c| (c.pair.i as usize, c.pair.j as usize)),
    );
    let ord = order(&shape, &full.orientations, &nbrs);
    let local: Vec<LocalRow> = (0..n)
        .map(|i| LocalRow {
            particle: i,
            rattler: net.rattler[i],
            neighbors: nbrs[i].len(),
            s2_local: ord.local.s2[i],
            c4_local: ord.local.c4[i],
            c4_literal_local: ord.local.c4_literal[i],
        })
        .collect();

    // curvature at the N_c contacts
    let curv = contact_curvatures(&shape, &state.sub.orientations, &state.sub_contacts);
    let curvature = Stats::of(curv.iter().flat_map(|c| [c.k_i, c.k_j]));
    let contacts: Vec<ContactRow> = curv
        .iter()
        .zip(&state.sub_contacts)
        .map(|(k, c)| ContactRow {
            i: state.sub_index[k.i],
            j: state.sub_index[k.j],
            eta: c.eta,
            k_gauss_i: k.k_i,
            k_gauss_j: k.k_j,
        })
        .collect();

    let mut report = Report {
        shape: shape.spec(),
        n,
        dof: shape.dof(),
        phi: full.phi(),
        z: net.z,
        n_contacts: net.n_contacts,
        n_contacts_all: net.n_contacts_all,
        n_rattlers: net.n_rattlers,
        n_prime: state.n_prime(),
        n_contacts_iso: net.n_contacts_iso,
        u_per_particle,
        pressure,
        force_balance: balance,
        min_overlap: min_ov,
        median_overlap,
        at_onset,
        notes,
        order: ord,
        curvature,
        n_quartic_perturbation: None,
        n_quartic_rank: None,
        relation_holds: None,
        modes: None,
    };
    let mut out = Analysis {
        report: report.clone(),
        eigen: vec![],
        delta_u: vec![],
        singular_values: vec![],
        contacts,
        local,
    };
    if !opts.modes {
        return Ok(out);
    }
    if state.sub_contacts.is_empty() {
        return Err(AnalysisError::Input(
            "no contacts between non-rattlers: nothing to analyse with --modes".into(),
        ));
    }

    // memory check before any dense allocation
    let dim = state.basis.dim();
    let need = memory_estimate(dim, state.sub_contacts.len());
    let limit = opts.memory_limit.or_else(available_memory);
    if let Some(limit) = limit {
        if need > limit {
            return Err(AnalysisError::TooLarge { dim, need, limit });
        }
    }
    // the overlap along n in length units, against the step
    let min_ov_len = state
        .sub_contacts
        .iter()
        .map(|c| (1.0 - c.eta) * c.r.dot(&c.normal))
        .fold(f64::INFINITY, f64::min);
    let step = opts.step.unwrap_or_else(|| auto_step(min_ov_len));
    if step > 1e-2 * min_ov_len {
        report.notes.push(format!(
            "finite-difference step {step:.1e} is not far below the smallest overlap {min_ov_len:.1e} (length)"
        ));
    }

    let t = Instant::now();
    let dm = dynamical_matrix(&state, step)?;
    let seconds_matrix = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let spec = spectrum(&dm.m, state.basis.dof)?;
    let seconds_eigen = t.elapsed().as_secs_f64();
    let nontrivial = spec.nontrivial();
    let lam: Vec<f64> = nontrivial.iter().map(|&i| spec.values[i]).collect();
    let lambda_max = lam.last().copied().unwrap_or(0.0);

    let mut step_study = vec![];
    for &h in &opts.step_study {
        let other = dynamical_matrix(&state, h)?;
        super::modes::fixed_parallelism();
        let vals = other
            .m
            .self_adjoint_eigenvalues(Side::Lower)
            .map_err(|e| AnalysisError::Numerical(format!("eigenvalues: {e:?}")))?;
        // same trivial indices are assumed: compare the spectra with the 3 smallest-|λ| removed
        let mut o: Vec<f64> = vals;
        let mut idx: Vec<usize> = (0..o.len()).collect();
        idx.sort_by(|&a, &b| o[a].abs().total_cmp(&o[b].abs()));
        let drop: Vec<usize> = idx[..3].to_vec();
        o = (0..o.len())
            .filter(|i| !drop.contains(i))
            .map(|i| o[i])
            .collect();
        let mut ref_l: Vec<f64> = {
            let mut idx: Vec<usize> = (0..spec.values.len()).collect();
            idx.sort_by(|&a, &b| spec.values[a].abs().total_cmp(&spec.values[b].abs()));
            let drop: Vec<usize> = idx[..3].to_vec();
            (0..spec.values.len())
                .filter(|i| !drop.contains(i))
                .map(|i| spec.values[i])
                .collect()
        };
        ref_l.sort_by(f64::total_cmp);
        o.sort_by(f64::total_cmp);
        let diffs: Vec<f64> = ref_l.iter().zip(&o).map(|(a, b)| (a - b).abs()).collect();
        step_study.push(StepStudyRow {
            step: h,
            max_abs_diff: diffs.iter().copied().fold(0.0, f64::max),
            max_rel_diff_stiff: ref_l
                .iter()
                .zip(&diffs)
                .filter(|(a, _)| **a >= 1e-3 * lambda_max)
                .map(|(a, d)| d / a)
                .fold(0.0, f64::max),
            max_abs_diff_lowest50: diffs.iter().take(50).copied().fold(0.0, f64::max),
        });
    }

    let t = Instant::now();
    let j = contact_jacobian(&state);
    let rank = quartic_by_rank(&j, &state)?;
    drop(j);
    let seconds_rank = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let pert = quartic_by_perturbation(&state, &spec, &opts.perturbation)?;
    let seconds_perturbation = t.elapsed().as_secs_f64();

    let expected = net.n_contacts_iso as i64 - net.n_contacts as i64;
    let nq_a = pert.n_quartic;
    let nq_b = rank.n_quartic;
    let holds = nq_a as i64 == expected && nq_b == expected;
    if !pert.complete {
        report.notes.push(format!(
            "perturbation count stopped after {} modes without a run of {} quadratic modes: a lower bound",
            pert.probed, opts.perturbation.stop_after
        ));
    }
    let trivial_low = spec
        .trivial
        .iter()
        .zip(spec.trivial_overlap)
        .map(|(&i, o)| (i, spec.values[i], o))
        .collect::<Vec<_>>();
    if spec.trivial_overlap.iter().any(|&o| o < 0.99) {
        report.notes.push(format!(
            "global translations not cleanly separated (overlaps {:?})",
            spec.trivial_overlap
        ));
    }
    let probed: std::collections::HashMap<usize, bool> =
        pert.curves.iter().map(|c| (c.mode, c.quartic)).collect();
    out.eigen = (0..spec.values.len())
        .map(|i| EigenRow {
            index: i,
            lambda: spec.values[i],
            translational: spec.translational[i],
            trivial: spec.trivial.contains(&i),
            quartic: probed.get(&i).copied(),
        })
        .collect();
    out.delta_u = pert.curves.iter().flat_map(delta_u_rows).collect();
    out.singular_values = rank.singular_values.clone();
    report.n_quartic_perturbation = Some(nq_a);
    report.n_quartic_rank = Some(nq_b);
    report.relation_holds = Some(holds);
    report.modes = Some(ModesReport {
        dim,
        step: dm.step,
        asymmetry: dm.asymmetry,
        trivial: trivial_low,
        lambda_min: lam.first().copied().unwrap_or(0.0),
        lambda_max,
        n_negative: lam.iter().filter(|&&l| l < -1e-6 * lambda_max).count(),
        perturbation_probed: pert.probed,
        perturbation_complete: pert.complete,
        rank: rank.rank,
        n_self_stress: net.n_contacts - rank.rank,
        rank_threshold: rank.threshold,
        self_stress_bound: rank.self_stress_bound,
        sigma_above: rank.sigma_above,
        sigma_below: rank.sigma_below,
        counts_agree: nq_a as i64 == nq_b,
        expected_quartic: expected,
        memory_estimate_bytes: need,
        step_study,
        seconds_matrix,
        seconds_eigen,
        seconds_rank,
        seconds_perturbation,
    });
    out.report = report;
    Ok(out)
}

fn delta_u_rows(c: &DeltaUCurve) -> Vec<DeltaURow> {
    (0..c.deltas.len())
        .map(|k| DeltaURow {
            mode: c.mode,
            lambda: c.lambda,
            translational: c.translational,
            delta: c.deltas[k],
            delta_u: c.delta_u[k],
            delta_u_plus: c.delta_u_plus[k],
            delta_u_minus: c.delta_u_minus[k],
            contacts_plus: c.contacts_plus[k],
            opened_plus: c.opened_plus[k],
            delta_u_network: c.delta_u_network[k],
            slope: c.slope,
            slope_at: c.slope_at,
            excess: c.excess,
            slope_total: c.slope_total,
            quartic: c.quartic,
        })
        .collect()
}
