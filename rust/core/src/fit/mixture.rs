//! The default fit: a binder of physical index, a gloss lobe, a substrate and a flake
//! distribution of free shape (README "The fit"; `flakes.rs` for the distribution).
//!
//! 1. Variable projection on a grid of (η, w): for fixed η and w the model is linear in the
//!    shade a_eff,c and in the reflectances R_j,c of flake lobes at fixed, log-spaced spreads
//!    (the paper's observation behind Eq. 8, with the paper's polynomial basis of Eq. 7 replaced
//!    by exponential lobes, which are non-negative and non-increasing by construction); solved
//!    per channel by non-negative least squares under relative (1/y²) weights.
//! 2. The lobes the best cell uses are grouped into populations (neighbouring spreads make one
//!    population between them), at most [`MAX_POPULATIONS`].
//! 3. Levenberg–Marquardt on every parameter (a_eff,c, η, ln w, and per population ln δ_k and
//!    R_k,c), analytic Jacobian, box bounds, minimising the loss of the options (log by default).
//! 4. A population the data do not support is dropped (Bayesian information criterion: its four
//!    parameters must lower N ln(cost) by more than 4 ln N), and the rest refitted.
//! 5. The report: errors per incidence, standard errors from the Gauss–Newton covariance (for
//!    the totals by the delta method), warnings where η rests on a binder limit.

use super::{log_floor, FitOptions, FitResult, Loss};
use crate::error::Result;
use crate::fit::packed::{FitData, PerSample};
use crate::measurement::Sample;
use crate::model::{Effective, Invariants};
use crate::rgb::Rgb;
use nalgebra::{DMatrix, DVector};

mod grid;
mod lm;
mod report;

use grid::grid_start;
use lm::levenberg_marquardt;
use report::{report, unsupported};

/// At most this many flake populations are fitted.
pub const MAX_POPULATIONS: usize = 3;
/// The grid's lobe spreads √δ_j (degrees): log-spaced, neighbours 1.43× apart.
const BASIS_SPREADS: (f64, f64, usize) = (0.6, 25.0, 12);
/// The grid's gloss widths: log-spaced 1.22× apart from a polished coat (0.17°) to a satin one
/// (17°), and [`W_GRID_SATIN`] beyond (26°, near the upper bound of ln w below): ending at 0.3,
/// a satin gloss's peak went to the flakes and w to its lower bound.
const W_GRID: (f64, f64, usize) = (0.003, 0.3, 24);
const W_GRID_SATIN: f64 = 0.45;
const ETA_GRID: usize = 3;
const LN_W_BOUNDS: (f64, f64) = (-6.9, -0.7); // w in [1e-3, 0.5]
/// √δ in [0.18°, 25°]: up to the manufacturing limit of flake orientation (`design::LIMITS`);
/// a broader "population" would stand in for the shade with another angular dependence.
const LN_DELTA_BOUNDS: (f64, f64) = (-11.5, -1.661);
const A_MAX: f64 = 5.0;
/// R_k,c of one population: below 1 (opaque flakes); the composition decides what is physical.
const R_MAX: f64 = 0.999;
const MAX_ITERATIONS: usize = 150;
/// Iterations a trial (a population split or dropped) runs before the information criterion
/// judges it; the trial chosen then runs to convergence.
const TRIAL_ITERATIONS: usize = 8;
/// The grid sees every GRID_STRIDE-th sample of a measurement of 200 or more.
const GRID_STRIDE: usize = 3;
/// A population tried as two splits its δ by this factor either way (√δ by 1.6×).
const SPLIT: f64 = 2.5;

/// What every evaluation needs per sample.
struct Data {
    inv: Vec<Invariants>,
    y: Vec<[f64; 3]>,
    eps: f64,
    loss: Loss,
    /// The samples packed four at a time for the Levenberg–Marquardt loop, with its geometry
    /// cache: most steps keep η (held at a binder limit, or fixed), and then reuse it.
    packed: FitData,
}

impl Data {
    fn new(samples: &[Sample], loss: Loss) -> Data {
        let eps = log_floor(samples);
        let per = PerSample::new(samples, eps);
        let packed = FitData::new(samples, &per, 1, eps);
        Data { inv: per.inv, y: samples.iter().map(|s| s.value.0).collect(), eps, loss, packed }
    }
}

/// The parameters: a_eff (3), η, ln w, then per population ln δ_k and R_k,c (3).
#[derive(Debug, Clone)]
struct Params {
    v: DVector<f64>,
}

impl Params {
    fn populations(&self) -> usize {
        (self.v.len() - 5) / 4
    }
    fn new(a: Rgb, eta: f64, w: f64, pops: &[(f64, Rgb)]) -> Params {
        let mut v = vec![a[0], a[1], a[2], eta, w.ln()];
        for (d, r) in pops {
            v.extend([d.ln(), r[0], r[1], r[2]]);
        }
        Params { v: DVector::from_vec(v) }
    }
    /// The same a_eff, η and w with other populations.
    fn with_pops(&self, pops: &[(f64, Rgb)]) -> Params {
        let v = &self.v;
        Params::new(Rgb([v[0], v[1], v[2]]), v[3], v[4].exp(), pops)
    }
    /// The populations without population `k`, its reflectance given to its nearest neighbour.
    fn pops_without(&self, k: usize) -> Vec<(f64, Rgb)> {
        let mut pops = self.pops();
        let (_, r) = pops.remove(k);
        let near = if k < pops.len() { k } else { k - 1 };
        pops[near].1 = pops[near].1 + r;
        pops
    }
    fn pops(&self) -> Vec<(f64, Rgb)> {
        (0..self.populations()).map(|k| (self.v[5 + 4 * k].exp(), Rgb([self.v[6 + 4 * k], self.v[7 + 4 * k], self.v[8 + 4 * k]]))).collect()
    }
    fn bounds(&self, eta: (f64, f64)) -> (Vec<f64>, Vec<f64>) {
        let mut lo = vec![0.0, 0.0, 0.0, eta.0, LN_W_BOUNDS.0];
        let mut hi = vec![A_MAX, A_MAX, A_MAX, eta.1, LN_W_BOUNDS.1];
        for _ in 0..self.populations() {
            lo.extend([LN_DELTA_BOUNDS.0, 0.0, 0.0, 0.0]);
            hi.extend([LN_DELTA_BOUNDS.1, R_MAX, R_MAX, R_MAX]);
        }
        (lo, hi)
    }
    /// The populations' reflectances of a channel scaled down where they sum to R_MAX or more
    /// (the flakes of one channel reflect less than all the light).
    fn cap_total_reflectance(&mut self) {
        for c in 0..3 {
            let total: f64 = (0..self.populations()).map(|k| self.v[6 + 4 * k + c]).sum();
            if total > R_MAX {
                for k in 0..self.populations() {
                    self.v[6 + 4 * k + c] *= R_MAX / total;
                }
            }
        }
    }

    fn effective(&self) -> Result<Effective> {
        let v = &self.v;
        Effective::with_populations(Rgb([v[0], v[1], v[2]]), &self.pops(), v[3], v[4].exp())
    }
}

/// The outcome of one Levenberg–Marquardt run: where it ended, its loss and JᵀJ there.
struct Lm {
    p: Params,
    cost: f64,
    jtj: DMatrix<f64>,
    iterations: usize,
}

/// Step 4: the BIC of a fit with `cost` over `n` residuals and `p` parameters.
fn bic(cost: f64, n: usize, p: usize) -> f64 {
    n as f64 * (cost / n as f64).max(1e-300).ln() + p as f64 * (n as f64).ln()
}

/// The fit of [`super::fit`] when its options ask for a free flake distribution.
pub(super) fn fit(samples: &[Sample], opts: FitOptions) -> Result<FitResult> {
    let data = Data::new(samples, opts.loss);
    let eta = opts.fixed_eta.map_or(opts.eta_range, |e| (e, e));
    // The structure (the grid, the populations' split and drop trials) is chosen on every
    // GRID_STRIDE-th sample of 200 or more: the same basin and the same populations, a third of
    // the work. The chosen paint is then polished on all samples.
    let coarse = (samples.len() >= 200).then(|| {
        let every: Vec<Sample> = samples.iter().step_by(GRID_STRIDE).cloned().collect();
        Data::new(&every, opts.loss)
    });
    let judge = coarse.as_ref().unwrap_or(&data);
    let start = grid_start(judge, eta);
    // The populations' spreads held at the grid's first, while the rest settles; then all free.
    let spreads: Vec<usize> = (0..start.populations()).map(|k| 5 + 4 * k).collect();
    let settled = levenberg_marquardt(judge, start, eta, &spreads, TRIAL_ITERATIONS);
    let mut run = levenberg_marquardt(judge, settled.p, eta, &[], MAX_ITERATIONS);
    run.iterations += settled.iterations;
    let mut iterations = run.iterations;
    let n_res = 3 * judge.inv.len();
    // A population the grid merged (two neighbouring spreads read as one run of lobes) is split
    // in two, one sharper and one broader, while the information criterion asks for it.
    while run.p.populations() < MAX_POPULATIONS && run.p.populations() > 0 {
        let base = bic(run.cost, n_res, run.p.v.len());
        let mut best: Option<(f64, Lm)> = None;
        for k in 0..run.p.populations() {
            let mut pops = run.p.pops();
            let (d, r) = pops.remove(k);
            pops.push((d / SPLIT, r * 0.5));
            pops.push((d * SPLIT, r * 0.5));
            pops.sort_by(|a, b| a.0.total_cmp(&b.0));
            let trial = levenberg_marquardt(judge, run.p.with_pops(&pops), eta, &[], TRIAL_ITERATIONS);
            iterations += trial.iterations;
            let b = bic(trial.cost, n_res, trial.p.v.len());
            if best.as_ref().is_none_or(|x| b < x.0) {
                best = Some((b, trial));
            }
        }
        match best {
            Some((b, trial)) if b < base => {
                run = levenberg_marquardt(judge, trial.p, eta, &[], MAX_ITERATIONS);
                iterations += run.iterations;
            }
            _ => break,
        }
    }
    let mut dropped: Vec<String> = Vec::new();
    // Drop populations the data do not support, weakest first, while the BIC says so.
    loop {
        let k_pop = run.p.populations();
        if k_pop <= 1 {
            break;
        }
        let base = bic(run.cost, n_res, run.p.v.len());
        let mut best: Option<(f64, usize, Lm)> = None;
        for k in 0..k_pop {
            let trial = levenberg_marquardt(judge, run.p.with_pops(&run.p.pops_without(k)), eta, &[], TRIAL_ITERATIONS);
            iterations += trial.iterations;
            let b = bic(trial.cost, n_res, trial.p.v.len());
            if best.as_ref().is_none_or(|x| b < x.0) {
                best = Some((b, k, trial));
            }
        }
        let (b, k, trial) = best.expect("two or more populations");
        if b < base {
            let (d, _) = run.p.pops()[k];
            dropped.push(format!(
                "of {} flake populations tried, the one of spread {:.2}° was dropped: the data do not support it (its 4 parameters lower the loss by {:.2} %, less than the information criterion asks)",
                k_pop,
                d.sqrt().to_degrees(),
                100.0 * (trial.cost - run.cost).max(0.0) / trial.cost.max(1e-300)
            ));
            run = levenberg_marquardt(judge, trial.p, eta, &[], MAX_ITERATIONS);
            iterations += run.iterations;
        } else {
            break;
        }
    }
    // Populations with no reflectance left are dropped (a population at zero is no population).
    let pops_live: Vec<(f64, Rgb)> = run.p.pops().into_iter().filter(|(_, r)| r.max_component() > 1e-7).collect();
    if pops_live.len() < run.p.populations() && !pops_live.is_empty() {
        run = levenberg_marquardt(judge, run.p.with_pops(&pops_live), eta, &[], MAX_ITERATIONS);
        iterations += run.iterations;
    }
    if coarse.is_some() {
        run = levenberg_marquardt(&data, run.p, eta, &[], MAX_ITERATIONS);
        iterations += run.iterations;
    }
    // A population whose spread the data leave uncertain (over 25 %, one standard error) is
    // dropped, not reported as noise.
    while let Some(k) = unsupported(&data, &run, eta) {
        let d = run.p.pops()[k].0;
        dropped.push(format!(
            "a flake population of spread {:.2}° was dropped: the data leave its spread undetermined",
            d.sqrt().to_degrees()
        ));
        run = levenberg_marquardt(&data, run.p.with_pops(&run.p.pops_without(k)), eta, &[], MAX_ITERATIONS);
        iterations += run.iterations;
    }
    let eff = run.p.effective()?;
    let report = report(samples, &data, &run, &eff, opts, eta, iterations, dropped)?;
    Ok(FitResult { effective: eff, report })
}
