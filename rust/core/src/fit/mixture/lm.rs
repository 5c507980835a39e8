//! Step 3 of the default fit: the loss with its analytic Jacobian, and Levenberg–Marquardt with
//! box bounds and a trust region.

use super::{Data, Lm, Params, MAX_POPULATIONS};
use crate::fit::lanes::Lanes;
use crate::fit::packed::{geo_of, geo_store, inv_of};
use crate::fit::Loss;
use crate::flakes::lobe_norm;
use crate::model::Geometry;
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

/// The most parameters one residual depends on: a_c, η, ln w, and per population ln δ_k, R_k,c.
const SLOTS: usize = 3 + 2 * MAX_POPULATIONS;
const TRIANGLE: usize = SLOTS * (SLOTS + 1) / 2;

lanes_dispatch! {
    /// The loss at `p`, and when asked its gradient Jᵀr and Gauss–Newton matrix JᵀJ (empty when
    /// not). Derivatives are analytic, η's through [`Geometry::from_invariants`]. Four samples at a
    /// time; the sums are kept per lane and added in a fixed order at the end, so the result is
    /// deterministic and the same on every CPU.
    pub(super) fn linearise / linearise_avx2 (data: &Data, p: &Params, want_jacobian: bool) -> (f64, DMatrix<f64>, DVector<f64>) = linearise_with
}

#[inline(always)]
pub(super) fn linearise_with<V: Lanes>(data: &Data, p: &Params, want_jacobian: bool) -> (f64, DMatrix<f64>, DVector<f64>) {
    let s = V::splat;
    let packed = &data.packed;
    let n = p.v.len();
    let k_pop = p.populations();
    let slots = 3 + 2 * k_pop;
    let (a, eta, w) = ([p.v[0], p.v[1], p.v[2]].map(s), p.v[3], p.v[4].exp());
    let pops = p.pops();
    let inv_w2 = s(1.0 / (w * w));
    let gloss_scale = s(1.0 / (w * w * 2.0 * PI));
    // Per population: 1/δ, the lobe's normalisation 1/(2π δ Z) and the normalisation's part of
    // d ln P/d ln δ = −(cos β − 1)/δ − 1 + e^{−1/δ}/(δ Z).
    let mut lobe = [(V::ZERO, V::ZERO, V::ZERO); MAX_POPULATIONS];
    let mut r = [[V::ZERO; 3]; MAX_POPULATIONS];
    for (k, (d, rk)) in pops.iter().enumerate() {
        let z = lobe_norm(*d);
        lobe[k] = (s(1.0 / d), s(1.0 / (2.0 * PI * d * z)), s((-1.0 / d).exp() / (d * z)));
        r[k] = rk.0.map(s);
    }
    let (one, two, inv_pi, eps) = (s(1.0), s(2.0), s(1.0 / PI), s(packed.eps));
    // Per channel: the lower triangle over the channel's slots (a_c, η, ln w, then ln δ_k and
    // R_k,c per population), the gradient, and the cost.
    let mut acc = [[V::ZERO; TRIANGLE]; 3];
    let mut grad = [[V::ZERO; SLOTS]; 3];
    let mut cost = [V::ZERO; 3];
    let mut cache = packed.geometry.borrow_mut();
    if cache.eta != Some(eta.to_bits()) {
        cache.eta = None;
        cache.blocks.clear();
        for inv in &packed.inv {
            let (g, dg) = Geometry::from_invariants(&inv_of::<V>(inv), s(eta));
            cache.blocks.push([geo_store(&g), geo_store(&dg)]);
        }
        cache.eta = Some(eta.to_bits());
    }
    let mut p_k = [V::ZERO; MAX_POPULATIONS];
    let mut dlnp = [V::ZERO; MAX_POPULATIONS];
    let mut j = [V::ZERO; SLOTS];
    for (((gd, y), ln_y), wt) in cache.blocks.iter().zip(&packed.y).zip(&packed.ln_y).zip(&packed.weight) {
        let wt = V::of(wt);
        let (g, dg) = (geo_of::<V>(&gd[0]), geo_of::<V>(&gd[1]));
        let x = (g.cos_theta_spec - one) * inv_w2;
        let gl = x.exp() * gloss_scale;
        let gloss = g.r_gloss * gl;
        let d_gloss_eta = dg.r_gloss * gl;
        let d_gloss_lnw = gloss * (-two * x - two);
        let shade = g.t_eta * inv_pi;
        let d_shade_eta = dg.t_eta * inv_pi;
        for k in 0..k_pop {
            let (inv_d, scale, tail) = lobe[k];
            let e = (g.cos_beta - one) * inv_d;
            p_k[k] = e.exp() * scale;
            dlnp[k] = tail - e - one;
        }
        for c in 0..3 {
            let mut m = gloss + a[c] * shade;
            let mut dm_eta = d_gloss_eta + a[c] * d_shade_eta;
            for k in 0..k_pop {
                m += r[k][c] * g.f * p_k[k];
                // dP/dη through cos β: dP/d cos β = P/δ.
                dm_eta += r[k][c] * (dg.f * p_k[k] + g.f * p_k[k] * lobe[k].0 * dg.cos_beta);
            }
            let (res, scale) = match data.loss {
                Loss::Log => (((m + eps).ln() - V::of(&ln_y[c])) * wt, wt / (m + eps)),
                Loss::Linear => ((m - V::of(&y[c])) * wt, wt),
            };
            cost[c] += res * res;
            if !want_jacobian {
                continue;
            }
            j[0] = shade * scale;
            j[1] = dm_eta * scale;
            j[2] = d_gloss_lnw * scale;
            for k in 0..k_pop {
                let fp = g.f * p_k[k] * scale;
                j[3 + 2 * k] = r[k][c] * fp * dlnp[k];
                j[4 + 2 * k] = fp;
            }
            let (o, gr) = (&mut acc[c], &mut grad[c]);
            let mut t = 0;
            for u in 0..slots {
                for v in 0..=u {
                    o[t] += j[u] * j[v];
                    t += 1;
                }
                gr[u] += j[u] * res;
            }
        }
    }
    let total = (cost[0].sum() + cost[1].sum()) + cost[2].sum();
    if !want_jacobian {
        return (total, DMatrix::zeros(0, 0), DVector::zeros(0));
    }
    let mut jtj = DMatrix::<f64>::zeros(n, n);
    let mut jtr = DVector::<f64>::zeros(n);
    for c in 0..3 {
        // The channel's slots in the parameter vector.
        let mut idx = [c, 3, 4, 0, 0, 0, 0, 0, 0];
        for k in 0..k_pop {
            idx[3 + 2 * k] = 5 + 4 * k;
            idx[4 + 2 * k] = 6 + 4 * k + c;
        }
        let mut t = 0;
        for u in 0..slots {
            for v in 0..=u {
                let x = acc[c][t].sum();
                jtj[(idx[u], idx[v])] += x;
                if u != v {
                    jtj[(idx[v], idx[u])] += x;
                }
                t += 1;
            }
            jtr[idx[u]] += grad[c][u].sum();
        }
    }
    (total, jtj, jtr)
}

/// Levenberg–Marquardt with box bounds (a step is clamped into the box; the parameters it
/// pushes against a bound are held there and the others solved again). It stops when a step
/// moves every parameter by less than [`TOLERANCE`] of its standard error (further steps are
/// statistically meaningless), or when the loss stops falling.
pub(super) fn levenberg_marquardt(data: &Data, mut p: Params, eta: (f64, f64), fixed: &[usize], max_iterations: usize) -> Lm {
    let (lo, hi) = p.bounds(eta);
    let n = p.v.len();
    for i in 0..n {
        p.v[i] = p.v[i].clamp(lo[i], hi[i]);
    }
    let (mut cost, mut jtj, mut jtr) = linearise(data, &p, true);
    let n_res = 3 * data.inv.len();
    let mut lambda = 1e-3;
    let mut iterations = 0;
    while iterations < max_iterations {
        iterations += 1;
        let mut held: Vec<bool> = (0..n).map(|i| fixed.contains(&i) || lo[i] == hi[i]).collect();
        let mut accepted = false;
        for attempt in 0..12 {
            let step = loop {
                let Some(step) = solve(&jtj, &jtr, lambda, &held) else { break None };
                // Parameters a step pushes out of the box are held at the bound, and the rest solved again.
                let mut changed = false;
                for i in 0..n {
                    if !held[i]
                        && ((p.v[i] + step[i] < lo[i] && p.v[i] <= lo[i] + 1e-12) || (p.v[i] + step[i] > hi[i] && p.v[i] >= hi[i] - 1e-12))
                    {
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
            // A step too small to matter, proposed after an accepted one (the damping is then
            // small, so this is nearly the Gauss–Newton step): converged at `p`.
            if iterations > 1 && attempt == 0 && within_std_errors(&p, &q, &jtj, cost, n_res) {
                return Lm { p, cost, jtj, iterations };
            }
            // The Jacobian comes with the loss: most steps are accepted, and then it is needed.
            let (c2, j2, r2) = linearise(data, &q, true);
            if c2 < cost {
                let rel = (cost - c2) / cost.max(1e-300);
                let small = within_std_errors(&p, &q, &j2, c2, n_res);
                p = q;
                (cost, jtj, jtr) = (c2, j2, r2);
                lambda = (lambda / 3.0).max(1e-12);
                accepted = true;
                if rel < 1e-10 || small {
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

/// A step moves a parameter by less than this many of its standard errors: converged.
const TOLERANCE: f64 = 0.1;

/// Whether the step from `p` to `q` moves every parameter by less than [`TOLERANCE`] standard
/// errors. The standard error used, sqrt(s² / (JᵀJ)_ii), is a lower bound of the true one, so
/// the test errs on the strict side; parameters without effect ((JᵀJ)_ii = 0) do not count.
fn within_std_errors(p: &Params, q: &Params, jtj: &DMatrix<f64>, cost: f64, residuals: usize) -> bool {
    let s2 = cost / residuals.saturating_sub(p.v.len()).max(1) as f64;
    (0..p.v.len()).all(|i| {
        let (d, h) = (q.v[i] - p.v[i], jtj[(i, i)]);
        h <= 0.0 || d * d * h <= TOLERANCE * TOLERANCE * s2
    })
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Effective;
    use crate::rgb::Rgb;

    /// The AVX2 loop gives the bits of the SSE2 one: the fit does not depend on the CPU.
    #[test]
    fn linearise_is_the_same_on_every_cpu() {
        let e =
            Effective::with_populations(Rgb([0.2, 0.1, 0.05]), &[(3f64.to_radians().powi(2), Rgb([0.1, 0.05, 0.02]))], 1.5, 0.04).unwrap();
        let mut samples = crate::synth::paper_grid_measurement(&e, 0.01, 2).samples;
        samples.truncate(730); // not a multiple of four: padding lanes in the last block
        let p = Params::new(
            Rgb([0.25, 0.12, 0.04]),
            1.47,
            0.05,
            &[(2f64.to_radians().powi(2), Rgb([0.08, 0.04, 0.03])), (8f64.to_radians().powi(2), Rgb([0.2, 0.1, 0.1]))],
        );
        for loss in [Loss::Log, Loss::Linear] {
            let a = linearise_with::<wide::f64x4>(&Data::new(&samples, loss), &p, true);
            let b = linearise(&Data::new(&samples, loss), &p, true);
            assert_eq!(a.0.to_bits(), b.0.to_bits());
            assert!(a.1.iter().zip(b.1.iter()).all(|(x, y)| x.to_bits() == y.to_bits()));
            assert!(a.2.iter().zip(b.2.iter()).all(|(x, y)| x.to_bits() == y.to_bits()));
        }
    }

    /// Padding lanes add nothing: the loss is the sum of the samples' squared log residuals.
    #[test]
    fn the_loss_is_the_sum_over_the_samples() {
        let e =
            Effective::with_populations(Rgb([0.2, 0.1, 0.05]), &[(3f64.to_radians().powi(2), Rgb([0.1, 0.05, 0.02]))], 1.5, 0.04).unwrap();
        let mut samples = crate::synth::paper_grid_measurement(&e, 0.01, 2).samples;
        samples.truncate(731);
        let data = Data::new(&samples, Loss::Log);
        let p = Params::new(Rgb([0.25, 0.12, 0.04]), 1.47, 0.05, &[(2f64.to_radians().powi(2), Rgb([0.08, 0.04, 0.03]))]);
        let model = p.effective().unwrap();
        let want: f64 = samples
            .iter()
            .map(|s| {
                let m = model.eval(s.wi, s.wo);
                (0..3).map(|c| ((m[c] + data.eps) / (s.value[c] + data.eps)).ln().powi(2)).sum::<f64>()
            })
            .sum();
        let (got, _, _) = linearise(&data, &p, false);
        assert!((got - want).abs() <= 1e-9 * want, "{got} vs {want}");
    }

    #[test]
    fn the_jacobian_matches_finite_differences() {
        let samples = crate::synth::paper_grid_measurement(
            &Effective::with_populations(
                Rgb([0.2, 0.1, 0.05]),
                &[(2f64.to_radians().powi(2), Rgb([0.1, 0.05, 0.02])), (9f64.to_radians().powi(2), Rgb([0.15, 0.1, 0.05]))],
                1.47,
                0.04,
            )
            .unwrap(),
            0.0,
            1,
        )
        .samples;
        let data = Data::new(&samples, Loss::Log);
        let p = Params::new(
            Rgb([0.25, 0.12, 0.04]),
            1.5,
            0.05,
            &[(3f64.to_radians().powi(2), Rgb([0.08, 0.04, 0.03])), (8f64.to_radians().powi(2), Rgb([0.2, 0.1, 0.1]))],
        );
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
