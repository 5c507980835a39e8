//! Step 3 of the default fit: the loss with its analytic Jacobian, and Levenberg–Marquardt with
//! box bounds and a trust region.

use super::{Data, Lm, Params};
use crate::fit::Loss;
use crate::flakes::lobe_norm;
use crate::model::Geometry;
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

/// The loss at `p`, and when asked its gradient Jᵀr and Gauss–Newton matrix JᵀJ.
pub(super) fn linearise(data: &Data, p: &Params, want_jacobian: bool) -> (f64, DMatrix<f64>, DVector<f64>) {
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
    // JᵀJ's upper triangle, row-major in a flat array (mirrored into the matrix at the end).
    let mut acc = vec![0.0f64; if want_jacobian { n * n } else { 0 }];
    let mut jtr = DVector::<f64>::zeros(if want_jacobian { n } else { 0 });
    let mut cost = 0.0;
    let mut cache = data.geometry.borrow_mut();
    if cache.0 != Some(eta.to_bits()) {
        let geometry = data.inv.iter().map(|inv| Geometry::from_invariants(inv, eta)).collect();
        *cache = (Some(eta.to_bits()), geometry);
    }
    let mut idx = vec![0usize; 3 + 2 * k_pop];
    let mut val = vec![0.0f64; 3 + 2 * k_pop];
    let mut p_k = vec![0.0f64; k_pop];
    let mut dlnp = vec![0.0f64; k_pop];
    for (i, &(g, dg)) in cache.1.iter().enumerate() {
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
            // The indices increase along `idx`, so u ≤ v is the upper triangle.
            for (u, &iu) in idx.iter().enumerate() {
                jtr[iu] += val[u] * res;
                let row = &mut acc[iu * n..(iu + 1) * n];
                for (&iv, &vv) in idx[u..].iter().zip(&val[u..]) {
                    row[iv] += val[u] * vv;
                }
            }
        }
    }
    let jtj = if want_jacobian {
        DMatrix::from_fn(n, n, |r, c| if r <= c { acc[r * n + c] } else { acc[c * n + r] })
    } else {
        DMatrix::zeros(0, 0)
    };
    (cost, jtj, jtr)
}

/// Levenberg–Marquardt with box bounds (a step is clamped into the box; the parameters it
/// pushes against a bound are held there and the others solved again).
pub(super) fn levenberg_marquardt(data: &Data, mut p: Params, eta: (f64, f64), fixed: &[usize], max_iterations: usize) -> Lm {
    let (lo, hi) = p.bounds(eta);
    let n = p.v.len();
    for i in 0..n {
        p.v[i] = p.v[i].clamp(lo[i], hi[i]);
    }
    let (mut cost, mut jtj, mut jtr) = linearise(data, &p, true);
    let mut lambda = 1e-3;
    let mut iterations = 0;
    while iterations < max_iterations {
        iterations += 1;
        let mut held: Vec<bool> = (0..n).map(|i| fixed.contains(&i) || lo[i] == hi[i]).collect();
        let mut accepted = false;
        for _attempt in 0..12 {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Effective;
    use crate::rgb::Rgb;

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
