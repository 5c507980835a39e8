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

use super::nnls::nnls_quadratic;
use super::{log_floor, per_geometry, error_terms, log_ratio, sum_errors, FitOptions, FitReport, FitResult, Loss, StdErrors, PopulationFit};
use crate::error::{Error, Result};
use crate::flakes::{lobe_norm, FlakeShape};
use crate::measurement::Sample;
use crate::model::{Effective, Geometry, Invariants, Lobes};
use crate::rgb::Rgb;
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

/// At most this many flake populations are fitted.
pub const MAX_POPULATIONS: usize = 3;
/// The grid's lobe spreads √δ_j (degrees): log-spaced, neighbours 1.43× apart.
const BASIS_SPREADS: (f64, f64, usize) = (0.6, 25.0, 12);
const W_GRID: (f64, f64, usize) = (0.003, 0.3, 24);
const ETA_GRID: usize = 5;
const LN_W_BOUNDS: (f64, f64) = (-6.9, -0.7); // w in [1e-3, 0.5]
/// √δ in [0.18°, 25°]: up to the manufacturing limit of flake orientation (`design::LIMITS`);
/// a broader "population" would stand in for the shade with another angular dependence.
const LN_DELTA_BOUNDS: (f64, f64) = (-11.5, -1.661);
const A_MAX: f64 = 5.0;
/// R_k,c of one population: below 1 (opaque flakes); the composition decides what is physical.
const R_MAX: f64 = 0.999;
const MAX_ITERATIONS: usize = 150;
/// A population tried as two splits its δ by this factor either way (√δ by 1.6×).
const SPLIT: f64 = 2.5;

/// What every evaluation needs per sample.
struct Data {
    inv: Vec<Invariants>,
    y: Vec<[f64; 3]>,
    ln_y: Vec<[f64; 3]>,
    eps: f64,
    loss: Loss,
}

impl Data {
    fn new(samples: &[Sample], loss: Loss) -> Data {
        let eps = log_floor(samples);
        Data {
            inv: samples.iter().map(|s| Invariants::new(s.wi, s.wo)).collect(),
            y: samples.iter().map(|s| s.value.0).collect(),
            ln_y: samples.iter().map(|s| s.value.0.map(|v| (v + eps).ln())).collect(),
            eps,
            loss,
        }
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

/// The loss at `p`, and when asked its gradient Jᵀr and Gauss–Newton matrix JᵀJ.
fn linearise(data: &Data, p: &Params, want_jacobian: bool) -> (f64, DMatrix<f64>, DVector<f64>) {
    let n = p.v.len();
    let k_pop = p.populations();
    let (a, eta, w) = ([p.v[0], p.v[1], p.v[2]], p.v[3], p.v[4].exp());
    let pops = p.pops();
    let inv_w2 = 1.0 / (w * w);
    let gloss_scale = inv_w2 / (2.0 * PI);
    let lobe_c: Vec<(f64, f64, f64)> = pops
        .iter()
        .map(|(d, _)| {
            let z = lobe_norm(*d);
            // d ln P/d ln δ = −(cos β − 1)/δ − 1 + e^{−1/δ}/(δ Z)  (the normalisation's part too)
            (1.0 / d, 1.0 / (2.0 * PI * d * z), (-1.0 / d).exp() / (d * z))
        })
        .collect();
    let mut jtj = DMatrix::<f64>::zeros(if want_jacobian { n } else { 0 }, if want_jacobian { n } else { 0 });
    let mut jtr = DVector::<f64>::zeros(if want_jacobian { n } else { 0 });
    let mut cost = 0.0;
    let mut idx = vec![0usize; 3 + 2 * k_pop];
    let mut val = vec![0.0f64; 3 + 2 * k_pop];
    let mut p_k = vec![0.0f64; k_pop];
    let mut dlnp = vec![0.0f64; k_pop];
    for (i, inv) in data.inv.iter().enumerate() {
        let (g, dg) = Geometry::from_invariants(inv, eta);
        let x = (g.cos_theta_spec - 1.0) * inv_w2;
        let gl = (x).exp() * gloss_scale;
        let gloss = g.r_gloss * gl;
        let d_gloss_eta = dg.r_gloss * gl;
        let d_gloss_lnw = gloss * (-2.0 * x - 2.0);
        let shade = g.t_eta / PI;
        let d_shade_eta = dg.t_eta / PI;
        for (k, &(inv_d, scale, tail)) in lobe_c.iter().enumerate() {
            let e = (g.cos_beta - 1.0) * inv_d;
            p_k[k] = e.exp() * scale;
            dlnp[k] = -e - 1.0 + tail;
        }
        for c in 0..3 {
            let mut m = gloss + a[c] * shade;
            let mut dm_eta = d_gloss_eta + a[c] * d_shade_eta;
            for k in 0..k_pop {
                let r = pops[k].1[c];
                m += r * g.f * p_k[k];
                // dP/dη through cos β: dP/d cos β = P/δ.
                dm_eta += r * (dg.f * p_k[k] + g.f * p_k[k] * lobe_c[k].0 * dg.cos_beta);
            }
            let (res, scale) = match data.loss {
                Loss::Log => ((m + data.eps).ln() - data.ln_y[i][c], 1.0 / (m + data.eps)),
                Loss::Linear => (m - data.y[i][c], 1.0),
            };
            cost += res * res;
            if !want_jacobian {
                continue;
            }
            idx[0] = c;
            val[0] = shade * scale;
            idx[1] = 3;
            val[1] = dm_eta * scale;
            idx[2] = 4;
            val[2] = d_gloss_lnw * scale;
            for k in 0..k_pop {
                let r = pops[k].1[c];
                idx[3 + 2 * k] = 5 + 4 * k;
                val[3 + 2 * k] = r * g.f * p_k[k] * dlnp[k] * scale;
                idx[4 + 2 * k] = 6 + 4 * k + c;
                val[4 + 2 * k] = g.f * p_k[k] * scale;
            }
            for (u, &iu) in idx.iter().enumerate() {
                jtr[iu] += val[u] * res;
                for (v, &iv) in idx.iter().enumerate() {
                    jtj[(iu, iv)] += val[u] * val[v];
                }
            }
        }
    }
    (cost, jtj, jtr)
}

struct Lm {
    p: Params,
    cost: f64,
    jtj: DMatrix<f64>,
    iterations: usize,
}

/// Levenberg–Marquardt with box bounds (a step is clamped into the box; the parameters it
/// pushes against a bound are held there and the others solved again).
fn levenberg_marquardt(data: &Data, mut p: Params, eta: (f64, f64), fixed: &[usize]) -> Lm {
    let (lo, hi) = p.bounds(eta);
    let n = p.v.len();
    for i in 0..n {
        p.v[i] = p.v[i].clamp(lo[i], hi[i]);
    }
    let (mut cost, mut jtj, mut jtr) = linearise(data, &p, true);
    let mut lambda = 1e-3;
    let mut iterations = 0;
    while iterations < MAX_ITERATIONS {
        iterations += 1;
        let mut held: Vec<bool> = (0..n).map(|i| fixed.contains(&i) || lo[i] == hi[i]).collect();
        let mut accepted = false;
        for _attempt in 0..12 {
            let step = loop {
                let Some(step) = solve(&jtj, &jtr, lambda, &held) else { break None };
                // Parameters a step pushes out of the box are held at the bound, and the rest solved again.
                let mut changed = false;
                for i in 0..n {
                    if !held[i] && ((p.v[i] + step[i] < lo[i] && p.v[i] <= lo[i] + 1e-12) || (p.v[i] + step[i] > hi[i] && p.v[i] >= hi[i] - 1e-12)) {
                        held[i] = true;
                        changed = true;
                    }
                }
                if !changed {
                    break Some(step);
                }
            };
            let Some(step) = step else {
                lambda *= 10.0;
                continue;
            };
            // A trust region on the nonlinear parameters: a step moves η by at most 0.05 and
            // w or a population's δ by at most a factor e^0.5 (e^1), so that one long step cannot
            // carry a population into another's basin.
            let mut shrink: f64 = 1.0;
            for i in 3..n {
                let cap = match i {
                    3 => 0.05,
                    4 => 0.5,
                    i if (i - 5) % 4 == 0 => 1.0,
                    _ => f64::INFINITY,
                };
                shrink = shrink.max(step[i].abs() / cap);
            }
            let mut q = p.clone();
            for i in 0..n {
                q.v[i] = (p.v[i] + step[i] / shrink).clamp(lo[i], hi[i]);
            }
            q.cap_total_reflectance();
            let (c2, _, _) = linearise(data, &q, false);
            if c2 < cost {
                let rel = (cost - c2) / cost.max(1e-300);
                p = q;
                let (c, j, r) = linearise(data, &p, true);
                (cost, jtj, jtr) = (c, j, r);
                lambda = (lambda / 3.0).max(1e-12);
                accepted = true;
                if rel < 1e-10 {
                    return Lm { p, cost, jtj, iterations };
                }
                break;
            }
            lambda *= 4.0;
        }
        if !accepted {
            break;
        }
    }
    Lm { p, cost, jtj, iterations }
}

/// (JᵀJ + λ diag JᵀJ) Δ = −Jᵀr over the parameters not held.
fn solve(jtj: &DMatrix<f64>, jtr: &DVector<f64>, lambda: f64, held: &[bool]) -> Option<DVector<f64>> {
    let free: Vec<usize> = (0..held.len()).filter(|&i| !held[i]).collect();
    let m = free.len();
    let mut a = DMatrix::<f64>::zeros(m, m);
    let mut b = DVector::<f64>::zeros(m);
    for (u, &i) in free.iter().enumerate() {
        b[u] = -jtr[i];
        for (v, &j) in free.iter().enumerate() {
            a[(u, v)] = jtj[(i, j)];
        }
        a[(u, u)] += lambda * jtj[(i, i)].max(1e-12);
    }
    let x = a.cholesky()?.solve(&b);
    let mut out = DVector::<f64>::zeros(held.len());
    for (u, &i) in free.iter().enumerate() {
        out[i] = x[u];
    }
    Some(out)
}

/// min ‖A x − b‖² over x ≥ 0 from G = AᵀA and h = Aᵀb: x and xᵀG x − 2 hᵀx.
fn nnls(g: &DMatrix<f64>, h: &DVector<f64>) -> (DVector<f64>, f64) {
    let x = DVector::from_vec(nnls_quadratic(g, h));
    let obj = x.dot(&(g * &x)) - 2.0 * h.dot(&x);
    (x, obj)
}

fn log_spaced((lo, hi, n): (f64, f64, usize)) -> Vec<f64> {
    (0..n).map(|j| lo * (hi / lo).powf(j as f64 / (n - 1) as f64)).collect()
}

/// Steps 1 and 2: the grid's best (η, w) and its populations.
fn grid_start(data: &Data, eta: (f64, f64)) -> Params {
    let spreads: Vec<f64> = log_spaced(BASIS_SPREADS).into_iter().map(|s| s.to_radians().powi(2)).collect();
    let w_grid = log_spaced(W_GRID);
    let etas: Vec<f64> = if eta.0 == eta.1 { vec![eta.0] } else { (0..ETA_GRID).map(|k| eta.0 + (eta.1 - eta.0) * k as f64 / (ETA_GRID - 1) as f64).collect() };
    let nb = spreads.len() + 1;
    let u: Vec<[f64; 3]> = data.y.iter().map(|y| y.map(|v| 1.0 / ((v + data.eps) * (v + data.eps)))).collect();
    let mut best: Option<(f64, f64, f64, [DVector<f64>; 3])> = None;
    for &e in &etas {
        let geo: Vec<Geometry> = data.inv.iter().map(|inv| Geometry::from_invariants(inv, e).0).collect();
        // Columns: shade, then one flake lobe per basis spread.
        let cols: Vec<Vec<f64>> = geo
            .iter()
            .map(|g| {
                let mut c = vec![g.t_eta / PI];
                c.extend(spreads.iter().map(|&d| g.f * Lobes::new(1.0, d).flake(g.cos_beta)));
                c
            })
            .collect();
        let grams: Vec<DMatrix<f64>> = (0..3)
            .map(|c| {
                let mut gm = DMatrix::<f64>::zeros(nb, nb);
                for (col, uu) in cols.iter().zip(&u) {
                    for a in 0..nb {
                        let ua = uu[c] * col[a];
                        for b in a..nb {
                            gm[(a, b)] += ua * col[b];
                        }
                    }
                }
                for a in 0..nb {
                    for b in 0..a {
                        gm[(a, b)] = gm[(b, a)];
                    }
                }
                gm
            })
            .collect();
        for &w in &w_grid {
            let lobes = Lobes::new(w, 1.0);
            // The gloss at this w, once per sample for the three channels.
            let gloss: Vec<f64> = geo.iter().map(|g| g.r_gloss * lobes.gloss(g.cos_theta_spec)).collect();
            let mut total = 0.0;
            let mut xs: Vec<DVector<f64>> = Vec::with_capacity(3);
            for c in 0..3 {
                let mut h = DVector::<f64>::zeros(nb);
                let mut zz = 0.0;
                for ((col, uu), (k, y)) in cols.iter().zip(&u).zip(gloss.iter().zip(&data.y)) {
                    let z = y[c] - k;
                    zz += uu[c] * z * z;
                    for a in 0..nb {
                        h[a] += uu[c] * col[a] * z;
                    }
                }
                let (x, obj) = nnls(&grams[c], &h);
                total += zz + obj;
                xs.push(x);
            }
            if best.as_ref().map_or(true, |b| total < b.0) {
                let [x0, x1, x2]: [DVector<f64>; 3] = xs.try_into().expect("three channels");
                best = Some((total, e, w, [x0, x1, x2]));
            }
        }
    }
    let (_, e, w, xs) = best.expect("a non-empty grid");
    let a = Rgb([xs[0][0], xs[1][0], xs[2][0]]);
    // Populations: runs of neighbouring lobes in use.
    let weight: Vec<f64> = (0..spreads.len()).map(|j| xs.iter().map(|x| x[j + 1]).sum()).collect();
    let wmax = weight.iter().cloned().fold(0.0, f64::max);
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for j in 0..spreads.len() {
        if weight[j] > 1e-3 * wmax && wmax > 0.0 {
            match groups.last_mut() {
                Some(g) if *g.last().unwrap() + 1 == j => g.push(j),
                _ => groups.push(vec![j]),
            }
        }
    }
    let mut pops: Vec<(f64, Rgb)> = groups
        .iter()
        .map(|g| {
            let wsum: f64 = g.iter().map(|&j| weight[j]).sum();
            let ln_d = g.iter().map(|&j| weight[j] * spreads[j].ln()).sum::<f64>() / wsum;
            let r = Rgb([0, 1, 2].map(|c| g.iter().map(|&j| xs[c][j + 1]).sum()));
            (ln_d.exp(), r)
        })
        .collect();
    // More populations than fitted: the closest neighbours merge.
    while pops.len() > MAX_POPULATIONS {
        let k = (0..pops.len() - 1).min_by(|&a, &b| (pops[a + 1].0 / pops[a].0).total_cmp(&(pops[b + 1].0 / pops[b].0))).unwrap();
        let (d0, r0) = pops[k];
        let (d1, r1) = pops.remove(k + 1);
        let (w0, w1) = (r0.0.iter().sum::<f64>(), r1.0.iter().sum::<f64>());
        pops[k] = (((w0 * d0.ln() + w1 * d1.ln()) / (w0 + w1)).exp(), r0 + r1);
    }
    Params::new(a, e, w, &pops)
}

/// Step 4: the BIC of a fit with `cost` over `n` residuals and `p` parameters.
fn bic(cost: f64, n: usize, p: usize) -> f64 {
    n as f64 * (cost / n as f64).max(1e-300).ln() + p as f64 * (n as f64).ln()
}

/// The fit of [`super::fit`] when its options ask for a free flake distribution.
pub(super) fn fit(samples: &[Sample], opts: FitOptions) -> Result<FitResult> {
    let data = Data::new(samples, opts.loss);
    let eta = opts.fixed_eta.map_or(opts.eta_range, |e| (e, e));
    let start = grid_start(&data, eta);
    // The populations' spreads held at the grid's first, while the rest settles; then all free.
    let spreads: Vec<usize> = (0..start.populations()).map(|k| 5 + 4 * k).collect();
    let settled = levenberg_marquardt(&data, start, eta, &spreads);
    let mut run = levenberg_marquardt(&data, settled.p, eta, &[]);
    run.iterations += settled.iterations;
    let mut iterations = run.iterations;
    let n_res = 3 * samples.len();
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
            let trial = levenberg_marquardt(&data, run.p.with_pops(&pops), eta, &[]);
            iterations += trial.iterations;
            let b = bic(trial.cost, n_res, trial.p.v.len());
            if best.as_ref().map_or(true, |x| b < x.0) {
                best = Some((b, trial));
            }
        }
        match best {
            Some((b, trial)) if b < base => run = trial,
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
            let trial = levenberg_marquardt(&data, run.p.with_pops(&run.p.pops_without(k)), eta, &[]);
            iterations += trial.iterations;
            let b = bic(trial.cost, n_res, trial.p.v.len());
            if best.as_ref().map_or(true, |x| b < x.0) {
                best = Some((b, k, trial));
            }
        }
        let (b, k, trial) = best.expect("two or more populations");
        if b < base {
            let (d, _) = run.p.pops()[k];
            dropped.push(format!(
                "a flake population of spread {:.2}° was dropped: the data do not support it (its 4 parameters lower the loss by {:.2} %, less than the information criterion asks)",
                d.sqrt().to_degrees(),
                100.0 * (trial.cost - run.cost).max(0.0) / trial.cost.max(1e-300)
            ));
            run = trial;
        } else {
            break;
        }
    }
    // Populations with no reflectance left are dropped (a population at zero is no population).
    let pops_live: Vec<(f64, Rgb)> = run.p.pops().into_iter().filter(|(_, r)| r.max_component() > 1e-7).collect();
    if pops_live.len() < run.p.populations() && !pops_live.is_empty() {
        run = levenberg_marquardt(&data, run.p.with_pops(&pops_live), eta, &[]);
        iterations += run.iterations;
    }
    // A population whose spread the data leave uncertain (over 25 %, one standard error) is
    // dropped, not reported as noise.
    while let Some(k) = unsupported(&data, &run, eta) {
        let d = run.p.pops()[k].0;
        dropped.push(format!("a flake population of spread {:.2}° was dropped: the data leave its spread undetermined", d.sqrt().to_degrees()));
        run = levenberg_marquardt(&data, run.p.with_pops(&run.p.pops_without(k)), eta, &[]);
        iterations += run.iterations;
    }
    let eff = run.p.effective()?;
    let report = report(samples, &data, &run, &eff, opts, eta, iterations, dropped)?;
    Ok(FitResult { effective: eff, report })
}

/// The covariance s² (JᵀJ)⁻¹ of a run, zero rows for parameters held by equal bounds.
fn covariance(run: &Lm, eta: (f64, f64), samples: usize) -> Option<DMatrix<f64>> {
    let n = run.p.v.len();
    let (lo, hi) = run.p.bounds(eta);
    let free: Vec<usize> = (0..n).filter(|&i| lo[i] < hi[i]).collect();
    let dof = (3 * samples).saturating_sub(free.len()).max(1) as f64;
    let s2 = run.cost / dof;
    let mut sub = DMatrix::<f64>::zeros(free.len(), free.len());
    for (a, &i) in free.iter().enumerate() {
        for (b, &j) in free.iter().enumerate() {
            sub[(a, b)] = run.jtj[(i, j)];
        }
    }
    let inv = sub.try_inverse()?;
    let mut cov = DMatrix::<f64>::zeros(n, n);
    for (a, &i) in free.iter().enumerate() {
        for (b, &j) in free.iter().enumerate() {
            cov[(i, j)] = s2 * inv[(a, b)];
        }
    }
    Some(cov)
}

/// The population (of two or more) whose spread is the most uncertain, if over 25 % (of √δ,
/// one standard error); with the covariance singular, the weakest population.
fn unsupported(data: &Data, run: &Lm, eta: (f64, f64)) -> Option<usize> {
    let k_pop = run.p.populations();
    if k_pop < 2 {
        return None;
    }
    let Some(cov) = covariance(run, eta, data.inv.len()) else {
        let pops = run.p.pops();
        return (0..k_pop).min_by(|&a, &b| pops[a].1.max_component().total_cmp(&pops[b].1.max_component()));
    };
    (0..k_pop)
        .map(|k| (k, 0.5 * cov[(5 + 4 * k, 5 + 4 * k)].max(0.0).sqrt()))
        .filter(|&(_, rel)| rel > 0.25)
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|x| x.0)
}

#[allow(clippy::too_many_arguments)]
fn report(samples: &[Sample], data: &Data, run: &Lm, eff: &Effective, opts: FitOptions, eta: (f64, f64), iterations: usize, mut warnings: Vec<String>) -> Result<FitReport> {
    let values = super::model_values(eff, samples);
    let terms: Vec<[[f64; 3]; 3]> = samples.iter().zip(&values).map(|(s, m)| error_terms(s, m, &log_ratio(s, m, data.eps))).collect();
    let (rel_rms, log_rms) = sum_errors(terms.iter().copied());
    let per_geometry = per_geometry(samples, &terms);
    let n = run.p.v.len();
    let Some(cov) = covariance(run, eta, samples.len()) else {
        return Err(Error::Unidentifiable { parameter: "the paint".into(), reason: "the samples do not constrain all parameters (singular normal matrix)".into() });
    };
    // The standard error of any function of the parameters by the delta method.
    let se_of = |f: &dyn Fn(&Params) -> f64| -> f64 {
        let mut grad = DVector::<f64>::zeros(n);
        for i in 0..n {
            let h = 1e-6 * run.p.v[i].abs().max(1e-4);
            let (mut a, mut b) = (run.p.clone(), run.p.clone());
            a.v[i] -= h;
            b.v[i] += h;
            grad[i] = (f(&b) - f(&a)) / (2.0 * h);
        }
        grad.dot(&(&cov * &grad)).max(0.0).sqrt()
    };
    let total = |c: usize| move |p: &Params| p.pops().iter().map(|x| x.1[c]).sum::<f64>();
    // δ = Σ_k m_k δ_k, the mean disalignment (`flakes.rs`).
    let mean_delta = |p: &Params| FlakeShape::from_populations(&p.pops()).map_or(f64::NAN, |x| x.1);
    let se_diag = |i: usize| cov[(i, i)].max(0.0).sqrt();
    let mut unidentified = Vec::new();
    let flakes_absent = eff.r_eff.max_component() < 1e-5;
    if flakes_absent {
        unidentified.push("delta: the paint shows no flake lobe (R_eff = 0), so the flake spread has no effect on its BRDF".to_string());
        warnings.push("no flake lobe found: fitted as a solid paint (R_eff = 0)".to_string());
    }
    let se_lnw = se_diag(4);
    if se_lnw > 0.25 {
        return Err(Error::Unidentifiable {
            parameter: "w".into(),
            reason: format!("the samples leave it uncertain by ±{:.0} % (one standard error); measure closer to the specular peak", 100.0 * se_lnw),
        });
    }
    let populations: Vec<PopulationFit> = (0..run.p.populations())
        .map(|k| {
            let (d, r) = run.p.pops()[k];
            let se_ln_d = se_diag(5 + 4 * k);
            PopulationFit {
                spread_deg: d.sqrt().to_degrees(),
                spread_deg_se: 0.5 * se_ln_d * d.sqrt().to_degrees(),
                r_eff: r,
                r_eff_se: Rgb([se_diag(6 + 4 * k), se_diag(7 + 4 * k), se_diag(8 + 4 * k)]),
            }
        })
        .collect();
    if !flakes_absent {
        for p in &populations {
            if p.spread_deg_se > 0.25 * p.spread_deg {
                return Err(Error::Unidentifiable {
                    parameter: "delta".into(),
                    reason: format!(
                        "a flake population of spread {:.2}° is uncertain by ±{:.0} % (one standard error); measure closer to the flake peak",
                        p.spread_deg,
                        100.0 * p.spread_deg_se / p.spread_deg
                    ),
                });
            }
        }
    }
    let fit_eta = eta.0 < eta.1;
    let se_eta = se_diag(3);
    if fit_eta && (eff.eta <= eta.0 + 1e-6 || eff.eta >= eta.1 - 1e-6) {
        warnings.push(format!(
            "eta rests on the binder limit {:.2} (binders lie in {:.2}–{:.2}): the data would move it further; the gloss peak or the flake lobe's angles disagree with a clear coat of this index",
            eff.eta, eta.0, eta.1
        ));
    }
    if eff.w.ln() <= LN_W_BOUNDS.0 + 1e-9 || eff.w.ln() >= LN_W_BOUNDS.1 - 1e-9 {
        warnings.push(format!("the gloss width w ended at the search bound {:.4}: the gloss lobe is not the shape of this paint's peak", eff.w));
    }
    let delta_se = se_of(&mean_delta);
    let std_errors = StdErrors {
        a_eff: Rgb([se_diag(0), se_diag(1), se_diag(2)]),
        r_eff: Rgb([se_of(&total(0)), se_of(&total(1)), se_of(&total(2))]),
        eta: if fit_eta { se_eta } else { 0.0 },
        w: se_lnw * eff.w,
        delta: delta_se,
        glitter_spread_deg: 0.5 * delta_se / eff.delta.max(1e-300) * eff.glitter_spread_deg(),
    };
    Ok(FitReport {
        samples: samples.len(),
        loss: opts.loss,
        rel_rms,
        log_rms,
        log_floor: data.eps,
        per_geometry,
        std_errors,
        iterations,
        unidentified,
        warnings,
        populations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_jacobian_matches_finite_differences() {
        let samples = crate::synth::paper_grid_measurement(
            &Effective::with_populations(Rgb([0.2, 0.1, 0.05]), &[(2f64.to_radians().powi(2), Rgb([0.1, 0.05, 0.02])), (9f64.to_radians().powi(2), Rgb([0.15, 0.1, 0.05]))], 1.47, 0.04).unwrap(),
            0.0,
            1,
        )
        .samples;
        let data = Data::new(&samples, Loss::Log);
        let p = Params::new(Rgb([0.25, 0.12, 0.04]), 1.5, 0.05, &[(3f64.to_radians().powi(2), Rgb([0.08, 0.04, 0.03])), (8f64.to_radians().powi(2), Rgb([0.2, 0.1, 0.1]))]);
        let (_, _, g) = linearise(&data, &p, true);
        for i in 0..p.v.len() {
            let h = 1e-6 * p.v[i].abs().max(1e-3);
            let (mut a, mut b) = (p.clone(), p.clone());
            a.v[i] -= h;
            b.v[i] += h;
            let fd = (linearise(&data, &b, false).0 - linearise(&data, &a, false).0) / (2.0 * h) / 2.0;
            assert!((g[i] - fd).abs() <= 1e-5 * fd.abs().max(1e-3), "parameter {i}: analytic {} vs {fd}", g[i]);
        }
    }
}
