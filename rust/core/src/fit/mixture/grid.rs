//! Steps 1 and 2 of the default fit: variable projection on the (η, w) grid with flake lobes at
//! fixed spreads, and the starting populations from the lobes the best cell uses.

use super::{Data, Params, BASIS_SPREADS, ETA_GRID, MAX_POPULATIONS, W_GRID};
use crate::fit::nnls::nnls_quadratic;
use crate::model::{Geometry, Lobes};
use crate::rgb::Rgb;
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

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
pub(super) fn grid_start(data: &Data, eta: (f64, f64)) -> Params {
    let spreads: Vec<f64> = log_spaced(BASIS_SPREADS).into_iter().map(|s| s.to_radians().powi(2)).collect();
    let w_grid = log_spaced(W_GRID);
    let etas: Vec<f64> = if eta.0 == eta.1 {
        vec![eta.0]
    } else {
        (0..ETA_GRID).map(|k| eta.0 + (eta.1 - eta.0) * k as f64 / (ETA_GRID - 1) as f64).collect()
    };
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
