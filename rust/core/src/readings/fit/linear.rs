//! The linear part of the readings fit: for fixed shape (η, w, δ) the reflectance factors are
//! linear in the colours (spectral.rs, module notes), band by band:
//!
//!   y_g(λ) ≈ G_g + F_g(δ) R(λ) + S_g a(λ),   G_g = π r_η L(w), F_g = π f P(β; δ), S_g = t_η
//!
//! (π × Eq. 1 at geometry g, one flake population). Each band is a two-variable non-negative
//! least-squares problem under relative weights 1/y² (the default fit's weighting), solved in
//! closed form; δ is found by a 1-D search on the summed loss (variable projection, as the
//! default fit's grid). The Gauss–Newton covariance of (δ, every band's colours) has the arrow
//! structure of a shared parameter over independent blocks and is inverted by its Schur
//! complement.

use crate::model::{flake_distribution, gloss_lobe, Geometry};
use std::f64::consts::PI;

/// The readings, prepared: per geometry the η-geometry, per geometry and band the value and
/// the square root of its weight.
pub struct Data {
    pub geometry: Vec<Geometry>,
    /// y[g * bands + b].
    pub y: Vec<f64>,
    pub sqrt_w: Vec<f64>,
    pub bands: usize,
}

impl Data {
    /// `values[g][b]`, reflectance factors; weights 1/max(y, floor)², floor = 1e-3 of the
    /// largest value (so that a band read as zero does not take all the weight).
    pub fn new(geometry: Vec<Geometry>, values: &[Vec<f64>]) -> Data {
        let bands = values.first().map_or(0, |v| v.len());
        let y: Vec<f64> = values.iter().flatten().copied().collect();
        let floor = 1e-3 * y.iter().fold(0.0f64, |m, &v| m.max(v)).max(1e-9);
        let sqrt_w = y.iter().map(|&v| 1.0 / v.max(floor)).collect();
        Data { geometry, y, sqrt_w, bands }
    }
    pub fn geometries(&self) -> usize {
        self.geometry.len()
    }
}

/// The colourless factors (G_g, F_g, S_g) of every geometry at (w, δ).
pub fn basis(d: &Data, w: f64, delta: f64) -> Vec<[f64; 3]> {
    d.geometry
        .iter()
        .map(|g| [PI * g.r_gloss * gloss_lobe(g.cos_theta_spec, w), PI * g.f * flake_distribution(g.cos_beta, delta), g.t_eta])
        .collect()
}

/// One band's solution: (R, a), which of them are free (not held at 0) and the weighted SSR.
#[derive(Debug, Clone, Copy)]
pub struct Band {
    pub x: [f64; 2],
    pub free: [bool; 2],
    pub ssr: f64,
}

/// Non-negative weighted least squares of one band in (R, a) (closed form: the unconstrained
/// solution if it is feasible, else the better of the two one-variable solutions on the faces).
pub fn solve_band(d: &Data, basis: &[[f64; 3]], b: usize) -> Band {
    let (mut aff, mut afs, mut ass, mut bf, mut bs, mut zz) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for (g, k) in basis.iter().enumerate() {
        let i = g * d.bands + b;
        let w2 = d.sqrt_w[i] * d.sqrt_w[i];
        let z = d.y[i] - k[0];
        let (f, s) = (k[1], k[2]);
        aff += w2 * f * f;
        afs += w2 * f * s;
        ass += w2 * s * s;
        bf += w2 * f * z;
        bs += w2 * s * z;
        zz += w2 * z * z;
    }
    let ssr = |r: f64, a: f64| zz - 2.0 * (bf * r + bs * a) + aff * r * r + 2.0 * afs * r * a + ass * a * a;
    let det = aff * ass - afs * afs;
    if det > 1e-14 * aff * ass {
        let r = (bf * ass - bs * afs) / det;
        let a = (bs * aff - bf * afs) / det;
        if r >= 0.0 && a >= 0.0 {
            return Band { x: [r, a], free: [true, true], ssr: ssr(r, a).max(0.0) };
        }
    }
    let r_only = if aff > 0.0 { (bf / aff).max(0.0) } else { 0.0 };
    let a_only = if ass > 0.0 { (bs / ass).max(0.0) } else { 0.0 };
    let (s1, s2) = (ssr(r_only, 0.0), ssr(0.0, a_only));
    if s1 < s2 {
        Band { x: [r_only, 0.0], free: [r_only > 0.0, false], ssr: s1.max(0.0) }
    } else {
        Band { x: [0.0, a_only], free: [false, a_only > 0.0], ssr: s2.max(0.0) }
    }
}

/// Every band at (w, δ) and the total loss.
pub fn solve_all(d: &Data, w: f64, delta: f64) -> (Vec<Band>, f64) {
    let k = basis(d, w, delta);
    let bands: Vec<Band> = (0..d.bands).map(|b| solve_band(d, &k, b)).collect();
    let loss = bands.iter().map(|b| b.ssr).sum();
    (bands, loss)
}

/// The δ of least loss in [lo, hi] (rad²) at gloss width w: a grid of 25 log-spaced values, then
/// golden-section search on ln δ between the best one's neighbours.
pub fn search_delta(d: &Data, w: f64, lo: f64, hi: f64) -> f64 {
    let (l0, l1) = (lo.ln(), hi.ln());
    const N: usize = 25;
    let at = |t: f64| solve_all(d, w, t.exp()).1;
    let grid: Vec<f64> = (0..N).map(|k| l0 + (l1 - l0) * k as f64 / (N - 1) as f64).collect();
    let losses: Vec<f64> = grid.iter().map(|&t| at(t)).collect();
    let best = (0..N).min_by(|&i, &j| losses[i].total_cmp(&losses[j])).unwrap_or(0);
    let (mut a, mut b) = (grid[best.saturating_sub(1)], grid[(best + 1).min(N - 1)]);
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    let (mut c, mut e) = (b - phi * (b - a), a + phi * (b - a));
    let (mut fc, mut fe) = (at(c), at(e));
    while b - a > 1e-7 {
        if fc < fe {
            (b, e, fe) = (e, c, fc);
            c = b - phi * (b - a);
            fc = at(c);
        } else {
            (a, c, fc) = (c, e, fe);
            e = a + phi * (b - a);
            fe = at(e);
        }
    }
    let t = 0.5 * (a + b);
    // The grid's best point where the golden search did no better (a minimum on the boundary).
    if losses[best] < at(t) {
        grid[best].exp()
    } else {
        t.exp()
    }
}

/// Standard errors from the Gauss–Newton covariance s² (JᵀJ)⁻¹, s² = SSR/(N − P), of δ (when
/// fitted) and every free colour; `None` where a colour is held at 0 or N ≤ P.
pub struct StdErrors {
    pub delta: Option<f64>,
    /// Per band: (R, a).
    pub colours: Vec<[Option<f64>; 2]>,
    /// s, the RMS relative residual per degree of freedom.
    pub s: f64,
}

pub fn std_errors(d: &Data, w: f64, delta: f64, bands: &[Band], fit_delta: bool) -> StdErrors {
    let k = basis(d, w, delta);
    let h = 1e-5 * delta;
    let (kp, km) = (basis(d, w, delta + h), basis(d, w, delta - h));
    let df: Vec<f64> = kp.iter().zip(&km).map(|(p, m)| (p[1] - m[1]) / (2.0 * h)).collect();
    let n = d.y.len();
    let p = bands.iter().map(|b| b.free.iter().filter(|&&f| f).count()).sum::<usize>() + usize::from(fit_delta);
    let ssr: f64 = bands.iter().map(|b| b.ssr).sum();
    let none = StdErrors { delta: None, colours: vec![[None, None]; bands.len()], s: f64::NAN };
    if n <= p {
        return none;
    }
    let s2 = ssr / (n - p) as f64;
    // Per band: A = JᵀJ of its free colours (2 × 2, a held colour's row and column the identity),
    // c = J_colourᵀ J_δ; and d = J_δᵀ J_δ over everything.
    let mut blocks = Vec::with_capacity(bands.len());
    let mut dd = 0.0;
    let mut schur_sum = 0.0;
    for (b, band) in bands.iter().enumerate() {
        let (mut a, mut c) = ([[0.0; 2]; 2], [0.0; 2]);
        for (g, kg) in k.iter().enumerate() {
            let i = g * d.bands + b;
            let sw = d.sqrt_w[i];
            let j = [sw * kg[1], sw * kg[2]];
            let jd = sw * df[g] * band.x[0];
            for u in 0..2 {
                for v in 0..2 {
                    a[u][v] += j[u] * j[v];
                }
                c[u] += j[u] * jd;
            }
            dd += jd * jd;
        }
        for u in 0..2 {
            if !band.free[u] {
                a[u] = [0.0; 2];
                a[0][u] = 0.0;
                a[1][u] = 0.0;
                a[u][u] = 1.0;
                c[u] = 0.0;
            }
        }
        let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
        if !(det.abs() > 0.0) {
            return none;
        }
        let inv = [[a[1][1] / det, -a[0][1] / det], [-a[1][0] / det, a[0][0] / det]];
        let ic = [inv[0][0] * c[0] + inv[0][1] * c[1], inv[1][0] * c[0] + inv[1][1] * c[1]];
        schur_sum += c[0] * ic[0] + c[1] * ic[1];
        blocks.push((inv, ic));
    }
    let schur = dd - schur_sum;
    let var_delta = if fit_delta && schur > 0.0 { Some(s2 / schur) } else { None };
    let colours = bands
        .iter()
        .zip(&blocks)
        .map(|(band, (inv, ic))| {
            std::array::from_fn(|u| {
                if !band.free[u] {
                    return None;
                }
                let extra = match var_delta {
                    Some(v) => ic[u] * ic[u] * v / s2,
                    None => 0.0,
                };
                Some((s2 * (inv[u][u] + extra)).max(0.0).sqrt())
            })
        })
        .collect();
    StdErrors { delta: var_delta.map(f64::sqrt), colours, s: s2.sqrt() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_band_of_exact_data_is_recovered_and_negative_solutions_go_to_a_face() {
        let geoms: Vec<Geometry> = [(45.0, 15.0), (45.0, 25.0), (45.0, 45.0), (45.0, 75.0), (45.0, 110.0)]
            .iter()
            .map(|&(s, t)| {
                let (wi, wo) = crate::geometry::specular_centred(s, t, 0.0);
                Geometry::new(wi, wo, 1.5)
            })
            .collect();
        let delta = 8f64.to_radians().powi(2);
        let dummy = Data::new(geoms.clone(), &vec![vec![1.0]; 5]);
        let k = basis(&dummy, 0.03, delta);
        let values: Vec<Vec<f64>> = k.iter().map(|kg| vec![kg[0] + kg[1] * 0.2 + kg[2] * 0.3, kg[0] + kg[2] * 0.3]).collect();
        let d = Data::new(geoms, &values);
        let b0 = solve_band(&d, &k, 0);
        assert!((b0.x[0] - 0.2).abs() < 1e-9 && (b0.x[1] - 0.3).abs() < 1e-9 && b0.ssr < 1e-12, "{b0:?}");
        let b1 = solve_band(&d, &k, 1);
        assert!(b1.x[0].abs() < 1e-9 && (b1.x[1] - 0.3).abs() < 1e-9, "{b1:?}");
        let found = search_delta(&d, 0.03, 3e-4, 0.19);
        assert!((found / delta - 1.0).abs() < 1e-4, "{found} vs {delta}");
    }
}
