//! Steps 1 and 2 of the default fit: variable projection on the (η, w) grid with flake lobes at
//! fixed spreads, and the starting populations from the lobes the best cell uses.

use super::{Data, Params, BASIS_SPREADS, ETA_GRID, MAX_POPULATIONS, W_GRID, W_GRID_SATIN};
use crate::fit::nnls::Nnls;
use crate::model::{Geometry, Lobes};
use crate::rgb::Rgb;
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

/// min ‖A x − b‖² over x ≥ 0 from G = AᵀA and h = Aᵀb, warm-started from the workspace's last
/// solution: x and xᵀG x − 2 hᵀx.
fn nnls(ws: &mut Nnls, g: &DMatrix<f64>, h: &DVector<f64>) -> (DVector<f64>, f64) {
    ws.solve(g, h, true);
    let x = DVector::from_column_slice(&ws.x);
    let obj = x.dot(&(g * &x)) - 2.0 * h.dot(&x);
    (x, obj)
}

/// (1 − cos Θ)/w² beyond which the gloss lobe e^{(cos Θ − 1)/w²} is below e^−45 of its peak.
const GLOSS_REACH: f64 = 45.0;

fn log_spaced((lo, hi, n): (f64, f64, usize)) -> Vec<f64> {
    (0..n).map(|j| lo * (hi / lo).powf(j as f64 / (n - 1) as f64)).collect()
}

/// Steps 1 and 2: the grid's best (η, w) and its populations.
pub(super) fn grid_start(data: &Data, eta: (f64, f64)) -> Params {
    let spreads: Vec<f64> = log_spaced(BASIS_SPREADS).into_iter().map(|s| s.to_radians().powi(2)).collect();
    let mut w_grid = log_spaced(W_GRID);
    w_grid.push(W_GRID_SATIN);
    let satin = w_grid.len() - 1;
    let etas: Vec<f64> = if eta.0 == eta.1 {
        vec![eta.0]
    } else {
        (0..ETA_GRID).map(|k| eta.0 + (eta.1 - eta.0) * k as f64 / (ETA_GRID - 1) as f64).collect()
    };
    let nb = spreads.len() + 1;
    let basis: Vec<Lobes> = spreads.iter().map(|&d| Lobes::new(1.0, d)).collect();
    let u: Vec<[f64; 3]> = data.y.iter().map(|y| y.map(|v| 1.0 / ((v + data.eps) * (v + data.eps)))).collect();
    // Σ u y² per channel, and the samples in order of their distance from the mirror direction.
    let yy: [f64; 3] = [0, 1, 2].map(|c| u.iter().zip(&data.y).map(|(uu, y)| uu[c] * y[c] * y[c]).sum());
    let mut order: Vec<usize> = (0..data.inv.len()).collect();
    order.sort_by(|&i, &j| data.inv[j].cos_theta_spec.total_cmp(&data.inv[i].cos_theta_spec));
    let mut best: Option<(f64, f64, f64, [DVector<f64>; 3])> = None;
    for &e in &etas {
        let geo: Vec<Geometry> = data.inv.iter().map(|inv| Geometry::from_invariants(inv, e).0).collect();
        // Columns: shade, then one flake lobe per basis spread.
        let cols: Vec<Vec<f64>> = geo
            .iter()
            .map(|g| {
                let mut c = vec![g.t_eta / PI];
                c.extend(basis.iter().map(|lobe| g.f * lobe.flake(g.cos_beta)));
                c
            })
            .collect();
        // AᵀA per channel (its upper triangle row by row, flat) and Aᵀb without the gloss (the
        // gloss is subtracted from y below, near the mirror only), in one pass over the samples.
        let mut tri = [vec![0.0f64; nb * (nb + 1) / 2], vec![0.0; nb * (nb + 1) / 2], vec![0.0; nb * (nb + 1) / 2]];
        let mut h0: [DVector<f64>; 3] = [DVector::zeros(nb), DVector::zeros(nb), DVector::zeros(nb)];
        for ((col, uu), y) in cols.iter().zip(&u).zip(&data.y) {
            for c in 0..3 {
                let (t, h) = (&mut tri[c], &mut h0[c]);
                let mut k = 0;
                for a in 0..nb {
                    let ua = uu[c] * col[a];
                    h[a] += ua * y[c];
                    for &cb in &col[a..] {
                        t[k] += ua * cb;
                        k += 1;
                    }
                }
            }
        }
        let grams: Vec<DMatrix<f64>> = tri
            .iter()
            .map(|t| {
                let mut gm = DMatrix::<f64>::zeros(nb, nb);
                let mut k = 0;
                for a in 0..nb {
                    for b in a..nb {
                        gm[(a, b)] = t[k];
                        gm[(b, a)] = t[k];
                        k += 1;
                    }
                }
                gm
            })
            .collect();
        // Neighbouring w share most of their active set: each channel's solve starts from the last.
        let mut ws: [Nnls; 3] = [Nnls::new(nb), Nnls::new(nb), Nnls::new(nb)];
        // This η's best cell so far: its index, its cost, and whether the broadest flake lobe
        // carries some of its flakes.
        let mut here = (usize::MAX, f64::INFINITY, false);
        for (j, &w) in w_grid.iter().enumerate() {
            // The satin width only where the grid's widest won at this η, or where the
            // broadest flake lobe stood in for a gloss wider than the grid's.
            if j == satin && here.0 != satin - 1 && !here.2 {
                break;
            }
            let lobes = Lobes::new(w, 1.0);
            // The gloss lobe is below e^−45 of its peak beyond these samples: they see none of it.
            let near = &order[..order.partition_point(|&i| (1.0 - data.inv[i].cos_theta_spec) < GLOSS_REACH * w * w)];
            let mut total = 0.0;
            let mut xs: Vec<DVector<f64>> = Vec::with_capacity(3);
            let mut h: [DVector<f64>; 3] = [h0[0].clone(), h0[1].clone(), h0[2].clone()];
            let mut zz = yy;
            for &i in near {
                let k = geo[i].r_gloss * lobes.gloss(geo[i].cos_theta_spec);
                let (col, uu, y) = (&cols[i], &u[i], &data.y[i]);
                for c in 0..3 {
                    zz[c] -= uu[c] * k * (2.0 * y[c] - k);
                    let uk = uu[c] * k;
                    for a in 0..nb {
                        h[c][a] -= uk * col[a];
                    }
                }
            }
            for c in 0..3 {
                let (x, obj) = nnls(&mut ws[c], &grams[c], &h[c]);
                total += zz[c] + obj;
                xs.push(x);
            }
            if total < here.1 {
                let flakes: f64 = xs.iter().map(|x| x.iter().skip(1).sum::<f64>()).sum();
                let broadest: f64 = xs.iter().map(|x| x[nb - 1]).sum();
                here = (j, total, broadest > 1e-3 * flakes && broadest > 0.0);
            }
            if best.as_ref().is_none_or(|b| total < b.0) {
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
