//! The least squares of a view's fit: the closures' colours for fixed roughnesses, from normal
//! equations kept per lobe and per pair of lobes (the module notes of `view_fit`).

use super::{Cache, Key, ENERGY, NB};
use crate::fit::lanes::Lanes;
use crate::fit::nnls::Nnls;
use crate::rgb::Rgb;
use nalgebra::{DMatrix, DVector};
use std::cell::RefCell;
use std::f64::consts::PI;

lanes_dispatch! {
    /// Per channel c: Σ w_c b², Σ w_c b and Σ (w y)_c b over the probes, in one pass, four probes
    /// at a time (256-bit on AVX2, the same bits on SSE2): the view fit's inner products took
    /// most of a table fit's time.
    fn moments_of / moments_avx2 (w: &[Vec<f64>; 3], wy: &[Vec<f64>; 3], b: &[f64]) -> [[f64; 3]; 3] = moments_with
}

lanes_dispatch! {
    /// Per channel c: Σ w_c a b over the probes, as [`moments_of`].
    fn cross_of / cross_avx2 (w: &[Vec<f64>; 3], a: &[f64], b: &[f64]) -> [f64; 3] = cross_with
}

/// The first `n / 4 * 4` values of each slice as chunks of four (no bounds checks in the loops).
fn quads(v: &[f64], n: usize) -> std::slice::ChunksExact<'_, f64> {
    v[..n / 4 * 4].chunks_exact(4)
}

#[inline(always)]
fn moments_with<V: Lanes>(w: &[Vec<f64>; 3], wy: &[Vec<f64>; 3], b: &[f64]) -> [[f64; 3]; 3] {
    let n = b.len();
    let mut acc = [[V::ZERO; 3]; 3];
    let ws = quads(&w[0], n).zip(quads(&w[1], n)).zip(quads(&w[2], n));
    let wys = quads(&wy[0], n).zip(quads(&wy[1], n)).zip(quads(&wy[2], n));
    for ((bq, ((w0, w1), w2)), ((y0, y1), y2)) in quads(b, n).zip(ws).zip(wys) {
        let v = V::load(bq);
        for (c, (wc, yc)) in [(w0, y0), (w1, y1), (w2, y2)].into_iter().enumerate() {
            let wv = V::load(wc) * v;
            acc[0][c] += wv * v;
            acc[1][c] += wv;
            acc[2][c] += V::load(yc) * v;
        }
    }
    std::array::from_fn(|i| {
        std::array::from_fn(|c| {
            let tail: f64 = (n / 4 * 4..n).map(|k| [w[c][k] * b[k] * b[k], w[c][k] * b[k], wy[c][k] * b[k]][i]).sum();
            acc[i][c].sum() + tail
        })
    })
}

#[inline(always)]
fn cross_with<V: Lanes>(w: &[Vec<f64>; 3], a: &[f64], b: &[f64]) -> [f64; 3] {
    let n = a.len().min(b.len());
    let mut acc = [V::ZERO; 3];
    let ws = quads(&w[0], n).zip(quads(&w[1], n)).zip(quads(&w[2], n));
    for ((aq, bq), ((w0, w1), w2)) in quads(a, n).zip(quads(b, n)).zip(ws) {
        let ab = V::load(aq) * V::load(bq);
        acc[0] += V::load(w0) * ab;
        acc[1] += V::load(w1) * ab;
        acc[2] += V::load(w2) * ab;
    }
    std::array::from_fn(|c| acc[c].sum() + (n / 4 * 4..n).map(|k| w[c][k] * a[k] * b[k]).sum::<f64>())
}

/// −2 aty·x + x·ata·x over the first `n` unknowns.
fn quad(ata: &[[f64; NB]; NB], aty: &[f64; NB], x: &[f64; NB], n: usize) -> f64 {
    let mut q = 0.0;
    for i in 0..n {
        q -= 2.0 * aty[i] * x[i];
        for j in 0..n {
            q += x[i] * ata[i][j] * x[j];
        }
    }
    q
}

/// The weighted inner products of the least-squares fit under one set of weights, kept per lobe
/// and per pair of lobes: the normal equations of every (gloss, flake) pair a search tries are
/// sums of these.
pub(super) struct Normal {
    /// Per channel, the weights w and w·y of the probes.
    w: [Vec<f64>; 3],
    wy: [Vec<f64>; 3],
    /// For a sharp gloss lobe, the row of the least squares that holds what the closures
    /// reflect of a uniform white world to the model's: (its weight, the model's albedo) per
    /// channel.
    energy: Option<(Rgb, Rgb)>,
    /// Σ w s², Σ w s y, Σ w y² with the shade's basis s = 1/π.
    ss: Rgb,
    sy: Rgb,
    yy: Rgb,
    /// Per lobe: Σ w b², Σ w b s, Σ w b y.
    moments: RefCell<Cache<Key, [Rgb; 3]>>,
    cross: RefCell<Cache<(Key, Key), Rgb>>,
    /// The non-negative least squares' buffers for three and four lobes (and the shade), reused
    /// (a search's problems mostly share their active set, so each solve starts from the last
    /// one's).
    nnls: [RefCell<(Nnls, DMatrix<f64>, DVector<f64>)>; 2],
}

impl Normal {
    pub(super) fn new(weights: Vec<Rgb>, target: &[Rgb], albedo: Option<Rgb>) -> Normal {
        let (mut ss, mut sy, mut yy) = (Rgb::ZERO, Rgb::ZERO, Rgb::ZERO);
        for (w, y) in weights.iter().zip(target) {
            for c in 0..3 {
                ss[c] += w[c] / (PI * PI);
                sy[c] += w[c] * y[c] / PI;
                yy[c] += w[c] * y[c] * y[c];
            }
        }
        let nnls = [NB - 1, NB].map(|n| RefCell::new((Nnls::new(n), DMatrix::zeros(n, n), DVector::zeros(n))));
        // A relative error ε of the albedo costs ENERGY × ε² × Σ w y², as the same relative
        // error at every probe would.
        let energy = albedo.map(|a| (Rgb(std::array::from_fn(|c| ENERGY * yy[c] / (a[c] * a[c]).max(1e-12))), a));
        let w = std::array::from_fn(|c| weights.iter().map(|w| w[c]).collect());
        let wy = std::array::from_fn(|c| weights.iter().zip(target).map(|(w, y)| w[c] * y[c]).collect());
        Normal { w, wy, energy, ss, sy, yy, moments: Default::default(), cross: Default::default(), nnls }
    }

    fn moments(&self, key: Key, b: &[f64]) -> [Rgb; 3] {
        *self.moments.borrow_mut().entry(key).or_insert_with(|| {
            let [bb, b1, by] = moments_of(&self.w, &self.wy, b).map(Rgb);
            [bb, b1 * (1.0 / PI), by]
        })
    }

    fn cross(&self, (ka, a): (Key, &[f64]), (kb, b): (Key, &[f64])) -> Rgb {
        *self.cross.borrow_mut().entry((ka, kb)).or_insert_with(|| Rgb(cross_of(&self.w, a, b)))
    }

    /// min Σ w (b·x − y)² over x ≥ 0 from its normal equations in the first `n` unknowns
    /// (Lawson–Hanson, `fit::nnls`).
    fn nnls(&self, ata: &[[f64; NB]; NB], aty: &[f64; NB], n: usize) -> [f64; NB] {
        let (ws, a, b) = &mut *self.nnls[n + 1 - NB].borrow_mut();
        for i in 0..n {
            b[i] = aty[i];
            for j in 0..n {
                a[(i, j)] = ata[i][j];
            }
        }
        ws.solve(a, b, true);
        std::array::from_fn(|i| if i < n { ws.x[i] } else { 0.0 })
    }

    /// The non-negative colours of the gloss, flake and broad flake lobes (and the sharp flake
    /// lobe, where `lobes` has a fourth) and the shade for fixed roughnesses (the lobes' values
    /// at the probes; their albedos, in the same order, asked for where the energy is fitted),
    /// and the weighted cost. The colours come back as [`ViewFit::cols`] orders them.
    pub(super) fn solve(&self, lobes: &[(Key, &[f64])], albedos: impl FnOnce() -> [f64; NB - 1]) -> ([Rgb; NB], f64) {
        // The unknowns: the lobes' colours, then the shade's.
        let n = lobes.len() + 1;
        let energy = self.energy.map(|(l, y)| {
            let a = albedos();
            let mut e = [0.0; NB];
            e[..n - 1].copy_from_slice(&a[..n - 1]);
            e[n - 1] = 1.0;
            (l, y, e)
        });
        let mut m = [[Rgb::ZERO; 3]; NB - 1];
        for (m, &(k, b)) in m.iter_mut().zip(lobes) {
            *m = self.moments(k, b);
        }
        let mut cross = [[Rgb::ZERO; NB]; NB];
        for i in 0..n - 1 {
            for j in i + 1..n - 1 {
                cross[i][j] = self.cross(lobes[i], lobes[j]);
                cross[j][i] = cross[i][j];
            }
        }
        let mut cols = [Rgb::ZERO; NB];
        let mut cost = 0.0;
        for c in 0..3 {
            let (mut ata, mut aty) = ([[0.0; NB]; NB], [0.0; NB]);
            for i in 0..n - 1 {
                for j in 0..n - 1 {
                    ata[i][j] = if i == j { m[i][0][c] } else { cross[i][j][c] };
                }
                ata[i][n - 1] = m[i][1][c];
                ata[n - 1][i] = m[i][1][c];
                aty[i] = m[i][2][c];
            }
            ata[n - 1][n - 1] = self.ss[c];
            aty[n - 1] = self.sy[c];
            let mut yy = self.yy[c];
            if let Some((l, y, e)) = &energy {
                let (l, y) = (l[c], y[c]);
                for i in 0..n {
                    aty[i] += l * e[i] * y;
                    for j in 0..n {
                        ata[i][j] += l * e[i] * e[j];
                    }
                }
                yy += l * y * y;
            }
            let x = self.nnls(&ata, &aty, n);
            cost += yy + quad(&ata, &aty, &x, n);
            // (gloss, flake, broad, [sharp,] shade) → cols' (gloss, flake, broad, shade, sharp).
            for i in 0..3 {
                cols[i][c] = x[i];
            }
            cols[3][c] = x[n - 1];
            if n == NB {
                cols[4][c] = x[3];
            }
        }
        (cols, cost)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wide::f64x4;

    /// The inner products four probes at a time: the plain sums to rounding, and the same bits
    /// the SSE2 way as the way this CPU takes (AVX2 where it has it). 37 probes: a scalar tail.
    #[test]
    fn the_lane_sums_are_the_plain_sums_on_either_path() {
        let n = 37;
        let col = |f: f64, g: f64| (0..n).map(|k| (k as f64 * f + g).sin() + 1.2).collect::<Vec<f64>>();
        let w = [col(0.31, 0.0), col(0.57, 1.0), col(0.93, 2.0)];
        let wy = [col(0.11, 0.5), col(0.23, 1.5), col(0.71, 2.5)];
        let (a, b) = (col(0.41, 0.3), col(0.17, 0.9));
        let (m_sse2, m_here) = (moments_with::<f64x4>(&w, &wy, &b), moments_of(&w, &wy, &b));
        let (x_sse2, x_here) = (cross_with::<f64x4>(&w, &a, &b), cross_of(&w, &a, &b));
        assert!(m_sse2.iter().flatten().zip(m_here.iter().flatten()).all(|(x, y)| x.to_bits() == y.to_bits()));
        assert!(x_sse2.iter().zip(&x_here).all(|(x, y)| x.to_bits() == y.to_bits()));
        let close = |got: f64, want: f64| assert!((got - want).abs() <= 1e-13 * want.abs(), "{got} vs {want}");
        for c in 0..3 {
            close(m_here[0][c], (0..n).map(|k| w[c][k] * b[k] * b[k]).sum());
            close(m_here[1][c], (0..n).map(|k| w[c][k] * b[k]).sum());
            close(m_here[2][c], (0..n).map(|k| wy[c][k] * b[k]).sum());
            close(x_here[c], (0..n).map(|k| w[c][k] * a[k] * b[k]).sum());
        }
    }
}
