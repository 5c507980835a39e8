//! Step 2 of the one-lobe fit: the loss, its analytic Jacobian and Levenberg–Marquardt with box
//! bounds.

use super::{bounds, clamp_params, geo_of, geo_store, inv_of, FitData, Linearised, Lm, M9, P9};
use crate::fit::lanes::Lanes;
use crate::fit::{FitOptions, Loss};
use crate::model::{flake_norm, Geometry, Lobes};
use std::f64::consts::PI;

lanes_dispatch! {
    /// The loss, its gradient Jᵀr and Gauss–Newton matrix JᵀJ at `p`. Each residual depends on five
    /// parameters only (a_c, R_c, η, ln w, ln δ); derivatives are analytic, η's through
    /// [`Geometry::from_invariants`]. Four samples at a time; the sums are kept per lane and added
    /// in a fixed order at the end, so the result is deterministic.
    pub(super) fn linearise / linearise_avx2 (data: &FitData, p: &P9, loss: Loss, fit_eta: bool) -> Linearised = linearise_with
}

#[inline(always)]
pub(super) fn linearise_with<V: Lanes>(data: &FitData, p: &P9, loss: Loss, fit_eta: bool) -> Linearised {
    let s = V::splat;
    let w = p[7].exp();
    let delta = p[8].exp();
    let (inv_w2, inv_delta) = (s(1.0 / (w * w)), s(1.0 / delta));
    let z_term = s((-1.0 / delta).exp() / (delta * flake_norm(delta)));
    let lobes = Lobes::new(w, delta);
    let eta = s(p[6]);
    let eta_on = s(if fit_eta { 1.0 } else { 0.0 });
    let (a, r) = ([p[0], p[1], p[2]].map(s), [p[3], p[4], p[5]].map(s));
    let eps = s(data.eps);
    let (one, two, inv_pi) = (s(1.0), s(2.0), s(1.0 / PI));
    // Per channel: the lower triangle of the 5×5 block over (a_c, R_c, η, ln w, ln δ), the five
    // gradient entries and the cost.
    let mut acc = [[V::ZERO; 21]; 3];
    let mut cache = data.geometry.borrow_mut();
    let hit = cache.eta == Some(p[6].to_bits());
    if !hit {
        cache.eta = None;
        cache.blocks.clear();
        for inv in &data.inv {
            let (g, dg) = Geometry::from_invariants(&inv_of::<V>(inv), eta);
            cache.blocks.push([geo_store(&g), geo_store(&dg)]);
        }
        cache.eta = Some(p[6].to_bits());
    }
    for (((gd, y), ln_y), wt) in cache.blocks.iter().zip(&data.y).zip(&data.ln_y).zip(&data.weight) {
        let wt = V::of(wt);
        let (g, dg) = (geo_of::<V>(&gd[0]), geo_of::<V>(&gd[1]));
        let lobe = lobes.gloss(g.cos_theta_spec);
        let k = g.r_gloss * lobe;
        let pb = lobes.flake(g.cos_beta);
        let fp = g.f * pb;
        let sh = g.t_eta * inv_pi;
        let dk_dlnw = k * (-two * (g.cos_theta_spec - one) * inv_w2 - two);
        let dfp_dlnd = fp * (-(g.cos_beta - one) * inv_delta - one + z_term);
        let dk_deta = eta_on * dg.r_gloss * lobe;
        let dfp_deta = eta_on * (dg.f * pb + fp * dg.cos_beta * inv_delta);
        let dsh_deta = eta_on * dg.t_eta * inv_pi;
        for c in 0..3 {
            let m = k + r[c] * fp + a[c] * sh;
            let (res, scale) = match loss {
                Loss::Log => (((m + eps).ln() - V::of(&ln_y[c])) * wt, wt / (m + eps)),
                Loss::Linear => ((m - V::of(&y[c])) * wt, wt),
            };
            let j =
                [sh * scale, fp * scale, (dk_deta + r[c] * dfp_deta + a[c] * dsh_deta) * scale, dk_dlnw * scale, r[c] * dfp_dlnd * scale];
            let o = &mut acc[c];
            let mut t = 0;
            for x in 0..5 {
                for yy in 0..=x {
                    o[t] += j[x] * j[yy];
                    t += 1;
                }
                o[15 + x] += j[x] * res;
            }
            o[20] += res * res;
        }
    }
    let mut jtj = M9::zeros();
    let mut jtr = P9::zeros();
    let mut cost = 0.0;
    for (c, o) in acc.iter().enumerate() {
        let idx = [c, 3 + c, 6, 7, 8];
        let mut t = 0;
        for x in 0..5 {
            for yy in 0..=x {
                let v = o[t].sum();
                jtj[(idx[x], idx[yy])] += v;
                if x != yy {
                    jtj[(idx[yy], idx[x])] += v;
                }
                t += 1;
            }
            jtr[idx[x]] += o[15 + x].sum();
        }
        cost += o[20].sum();
    }
    Linearised { cost, jtj, jtr }
}

/// Whether every component of `step` is below `tol` standard errors. The standard error used,
/// sqrt(s² / (JᵀJ)_ii), is a lower bound of the true one, so the test errs on the strict side;
/// parameters without effect ((JᵀJ)_ii = 0) do not count.
fn within_std_errors(step: &P9, lin: &Linearised, residuals: usize, tol: f64) -> bool {
    let s2 = lin.cost / (residuals.saturating_sub(9).max(1) as f64);
    (0..9).all(|i| {
        let h = lin.jtj[(i, i)];
        h <= 0.0 || step[i] * step[i] * h <= tol * tol * s2
    })
}

/// Step 2: Levenberg–Marquardt with box bounds (projection plus an active set); stops when the
/// step it would take next moves every parameter by less than `tol` of its standard error
/// (further steps are statistically meaningless, so the step is not taken and the point it
/// would lead to is not evaluated), or when an accepted step was that small.
/// `at_start`: the linearisation at `p` on `data` and the damping, where the caller has them.
pub(super) fn levenberg_marquardt(
    data: &FitData,
    mut p: P9,
    at_start: Option<(Linearised, f64)>,
    opts: FitOptions,
    tol: f64,
    max_iterations: usize,
) -> Lm {
    let fit_eta = opts.fixed_eta.is_none();
    let (mut lin, mut lambda) = at_start.unwrap_or_else(|| (linearise(data, &p, opts.loss, fit_eta), 1e-3));
    let mut iterations = 0;
    let mut rejected = 0;
    while iterations < max_iterations && rejected < 12 {
        iterations += 1;
        let mut a = lin.jtj;
        for d in 0..9 {
            a[(d, d)] += lambda * lin.jtj[(d, d)].max(1e-12);
        }
        let mut rhs = -lin.jtr;
        // Active set: hold a parameter that sits on a bound while the descent direction points
        // out of the box (projection alone would make the method crawl along the bound).
        let (lo, hi) = bounds(opts.eta_bounds());
        for d in 0..9 {
            let at_lo = p[d] <= lo[d] + 1e-12 && rhs[d] < 0.0;
            let at_hi = p[d] >= hi[d] - 1e-12 && rhs[d] > 0.0;
            if at_lo || at_hi || (d == 6 && !fit_eta) {
                for e in 0..9 {
                    a[(d, e)] = 0.0;
                    a[(e, d)] = 0.0;
                }
                a[(d, d)] = 1.0;
                rhs[d] = 0.0;
            }
        }
        let Some(ch) = a.cholesky() else {
            lambda *= 10.0;
            rejected += 1;
            continue;
        };
        let mut trial = p + ch.solve(&rhs);
        // A step that crosses a bound: the parameters that cross it are held at the bound and
        // the others solved again with that part of the step given (projecting the first step
        // alone moves the others as if the held one had gone on, which a parameter near its
        // bound, η at 1.2 say, pays for with rejected steps).
        let crossing: Vec<usize> = (0..9).filter(|&d| trial[d] < lo[d] || trial[d] > hi[d]).collect();
        if !crossing.is_empty() {
            let mut held = P9::zeros();
            for &d in &crossing {
                held[d] = trial[d].clamp(lo[d], hi[d]) - p[d];
            }
            let mut rhs2 = rhs - a * held;
            for &d in &crossing {
                for e in 0..9 {
                    a[(d, e)] = 0.0;
                    a[(e, d)] = 0.0;
                }
                a[(d, d)] = 1.0;
                rhs2[d] = 0.0;
            }
            if let Some(ch2) = a.cholesky() {
                trial = p + held + ch2.solve(&rhs2);
            }
        }
        clamp_params(&mut trial, opts.eta_bounds());
        // A step too small to matter, proposed after at least one accepted step (the damping
        // is then small, so this is nearly the Gauss–Newton step): converged at `p`.
        if iterations > 1 && rejected == 0 && within_std_errors(&(trial - p), &lin, 3 * data.n, tol) {
            break;
        }
        let next = linearise(data, &trial, opts.loss, fit_eta);
        if next.cost.is_finite() && next.cost < lin.cost {
            let rel = (lin.cost - next.cost) / lin.cost.max(1e-300);
            let step = trial - p;
            p = trial;
            lin = next;
            lambda = (lambda * 0.2).max(1e-12);
            rejected = 0;
            if rel < 1e-14 || step.abs().max() < 1e-12 || within_std_errors(&step, &lin, 3 * data.n, tol) {
                break;
            }
        } else {
            lambda *= 8.0;
            rejected += 1;
        }
    }
    Lm { params: p, iterations, lin, lambda }
}
