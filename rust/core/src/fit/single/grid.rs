//! Step 1 of the one-lobe fit: variable projection over a (w, √δ) grid at fixed η.

use super::{clamp_params, geo_store, inv_of, FitData, GRID_RIVAL, P9, STARTS};
use crate::fit::lanes::Lanes;
use crate::model::{Geometry, Lobes};
use std::f64::consts::PI;

/// Step 1: variable projection over a (w, √δ) grid at fixed η, relative weights. Returns the
/// starting points of the best `STARTS` local minima of the grid (cells not above any neighbour).
pub(super) fn grid_starts(data: &FitData, eta: f64) -> Vec<P9> {
    const NW: usize = 12;
    const ND: usize = 14;
    let w_grid: Vec<f64> = (0..NW).map(|j| 0.008 * (0.3f64 / 0.008).powf(j as f64 / (NW - 1) as f64)).collect();
    let d_grid: Vec<f64> = (0..ND).map(|k| (1.0f64 * (35.0f64 / 1.0).powf(k as f64 / (ND - 1) as f64)).to_radians().powi(2)).collect();
    let table = grid_table(data, eta, &w_grid, &d_grid);
    let mut minima: Vec<(f64, P9)> = Vec::new();
    for j in 0..NW {
        for kk in 0..ND {
            let o = table[j * ND + kk].0;
            let mut is_min = o.is_finite();
            for dj in -1i32..=1 {
                for dk in -1i32..=1 {
                    let (jj, kx) = (j as i32 + dj, kk as i32 + dk);
                    if (dj, dk) != (0, 0) && jj >= 0 && kx >= 0 && (jj as usize) < NW && (kx as usize) < ND {
                        is_min &= o <= table[jj as usize * ND + kx as usize].0;
                    }
                }
            }
            if is_min {
                minima.push(table[j * ND + kk]);
            }
        }
    }
    minima.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Only minima that are competitive on the grid are worth a start.
    let best = minima.first().map_or(f64::INFINITY, |m| m.0);
    minima.into_iter().take(STARTS).filter(|m| m.0 <= GRID_RIVAL * best).map(|m| m.1).collect()
}

lanes_dispatch! {
    /// The grid's table: for every (w, √δ) cell its objective and parameters, row-major in w.
    pub(super) fn grid_table / grid_table_avx2 (data: &FitData, eta: f64, w_grid: &[f64], d_grid: &[f64]) -> Vec<(f64, P9)> = grid_table_with
}

#[inline(always)]
pub(super) fn grid_table_with<V: Lanes>(data: &FitData, eta: f64, w_grid: &[f64], d_grid: &[f64]) -> Vec<(f64, P9)> {
    let sum = |v: V| v.sum();
    let eps = V::splat(data.eps);
    let etav = V::splat(eta);
    let blocks = data.inv.len();
    // Per block of four: shade factor s, relative weights u_c = 1/(y_c + ε)² (0 for padding).
    // The geometry at η, with its derivative for the first Levenberg–Marquardt evaluations there.
    let both: Vec<(Geometry<V>, Geometry<V>)> = data.inv.iter().map(|inv| Geometry::from_invariants(&inv_of::<V>(inv), etav)).collect();
    {
        let mut cache = data.geometry.borrow_mut();
        cache.blocks = both.iter().map(|(g, dg)| [geo_store(g), geo_store(dg)]).collect();
        cache.eta = Some(eta.to_bits());
    }
    let geo: Vec<Geometry<V>> = both.into_iter().map(|b| b.0).collect();
    let shade: Vec<V> = geo.iter().map(|g| g.t_eta * V::splat(1.0 / PI)).collect();
    let y: Vec<[V; 3]> = data.y.iter().map(|y| y.map(|v| V::of(&v))).collect();
    let u: Vec<[V; 3]> = (0..blocks).map(|b| y[b].map(|y| V::of(&data.weight[b]) / ((y + eps) * (y + eps)))).collect();
    let (mut s_ss, mut s_sy, mut s_yy) = ([0.0; 3], [0.0; 3], [0.0; 3]);
    for c in 0..3 {
        let (mut a, mut b2, mut c2) = (V::ZERO, V::ZERO, V::ZERO);
        for blk in 0..blocks {
            let (uu, sv, y) = (u[blk][c], shade[blk], y[blk][c]);
            a += uu * sv * sv;
            b2 += uu * sv * y;
            c2 += uu * y * y;
        }
        (s_ss[c], s_sy[c], s_yy[c]) = (sum(a), sum(b2), sum(c2));
    }
    // Gloss values per w, flake values per δ.
    let gloss: Vec<Vec<V>> = w_grid
        .iter()
        .map(|&w| {
            let l = Lobes::new(w, 1.0);
            geo.iter().map(|g| g.r_gloss * l.gloss(g.cos_theta_spec)).collect()
        })
        .collect();
    let glit: Vec<Vec<V>> = d_grid
        .iter()
        .map(|&d| {
            let l = Lobes::new(1.0, d);
            geo.iter().map(|g| g.f * l.flake(g.cos_beta)).collect()
        })
        .collect();
    // Sums per w: Σu s k, Σu y k, Σu k²; per δ: Σu g², Σu g s, Σu g y.
    let per_w: Vec<[[f64; 3]; 3]> = gloss.iter().map(|k| moments(k, &u, &shade, &y)).collect();
    let per_d: Vec<[[f64; 3]; 3]> = glit.iter().map(|g| moments(g, &u, &shade, &y)).collect();
    let (nw, nd) = (w_grid.len(), d_grid.len());
    let mut table = vec![(f64::INFINITY, P9::zeros()); nw * nd];
    let mut crosses = vec![[0.0; 3]; nd];
    for (j, k) in gloss.iter().enumerate() {
        // Σ u g k per channel, for two δ at a time: six independent sums in flight.
        for kk in (0..nd).step_by(2) {
            let (g0, g1) = (&glit[kk][..blocks], &glit[(kk + 1).min(nd - 1)][..blocks]);
            let (k, u) = (&k[..blocks], &u[..blocks]);
            let (mut a0, mut a1, mut a2, mut b0, mut b1, mut b2) = (V::ZERO, V::ZERO, V::ZERO, V::ZERO, V::ZERO, V::ZERO);
            for blk in 0..blocks {
                let (gk0, gk1, uu) = (g0[blk] * k[blk], g1[blk] * k[blk], &u[blk]);
                a0 += uu[0] * gk0;
                a1 += uu[1] * gk0;
                a2 += uu[2] * gk0;
                b0 += uu[0] * gk1;
                b1 += uu[1] * gk1;
                b2 += uu[2] * gk1;
            }
            crosses[kk] = [sum(a0), sum(a1), sum(a2)];
            if kk + 1 < nd {
                crosses[kk + 1] = [sum(b0), sum(b1), sum(b2)];
            }
        }
        for kk in 0..nd {
            let cross = crosses[kk];
            let mut obj = 0.0;
            let mut p = P9::zeros();
            for c in 0..3 {
                let [sgg, sgs, sgy] = per_d[kk][c];
                let [skk, ssk, syk] = per_w[j][c];
                let szz = s_yy[c] - 2.0 * syk + skk;
                let sgz = sgy - cross[c];
                let ssz = s_sy[c] - ssk;
                let (r, a, o) = nonneg_2x2(sgg, sgs, s_ss[c], sgz, ssz, szz);
                obj += o;
                p[c] = a;
                p[3 + c] = r;
            }
            p[6] = eta;
            p[7] = w_grid[j].ln();
            p[8] = d_grid[kk].ln();
            clamp_params(&mut p, (eta, eta));
            table[j * nd + kk] = (obj, p);
        }
    }
    table
}

/// Per channel c: Σu v², Σu v s, Σu v y (u the weights, s the shade factor), the three
/// channels' sums in one pass.
#[inline(always)]
fn moments<V: Lanes>(v: &[V], u: &[[V; 3]], shade: &[V], y: &[[V; 3]]) -> [[f64; 3]; 3] {
    let mut acc = [[V::ZERO; 3]; 3];
    for (((v, u), s), y) in v.iter().zip(u).zip(shade).zip(y) {
        for c in 0..3 {
            let uv = u[c] * *v;
            acc[c][0] += uv * *v;
            acc[c][1] += uv * *s;
            acc[c][2] += uv * y[c];
        }
    }
    acc.map(|a| a.map(|x| x.sum()))
}

/// min over x, y ≥ 0 of Σ(z − x g − y s)² given the sums; returns (x, y, objective).
fn nonneg_2x2(sgg: f64, sgs: f64, sss: f64, sgz: f64, ssz: f64, szz: f64) -> (f64, f64, f64) {
    let det = sgg * sss - sgs * sgs;
    if det > 1e-300 * sgg.max(sss) {
        let x = (sgz * sss - ssz * sgs) / det;
        let y = (ssz * sgg - sgz * sgs) / det;
        if x >= 0.0 && y >= 0.0 {
            return (x, y, szz - x * sgz - y * ssz);
        }
    }
    let only_y = if sss > 0.0 { (ssz / sss).max(0.0) } else { 0.0 };
    let only_x = if sgg > 0.0 { (sgz / sgg).max(0.0) } else { 0.0 };
    let oy = szz - only_y * ssz;
    let ox = szz - only_x * sgz;
    if oy <= ox {
        (0.0, only_y, oy)
    } else {
        (only_x, 0.0, ox)
    }
}
