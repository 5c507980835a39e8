//! The least squares of a view's fit: the closures' colours for fixed roughnesses, from normal
//! equations kept per lobe and per pair of lobes (the module notes of `view_fit`).

use super::{Cache, Key, ENERGY, NB};
use crate::fit::nnls::Nnls;
use crate::rgb::Rgb;
use nalgebra::{DMatrix, DVector};
use std::cell::RefCell;
use std::f64::consts::PI;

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
pub(super) struct Normal<'a> {
    weights: Vec<Rgb>,
    target: &'a [Rgb],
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

impl<'a> Normal<'a> {
    pub(super) fn new(weights: Vec<Rgb>, target: &'a [Rgb], albedo: Option<Rgb>) -> Normal<'a> {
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
        Normal { weights, target, energy, ss, sy, yy, moments: Default::default(), cross: Default::default(), nnls }
    }

    fn moments(&self, key: Key, b: &[f64]) -> [Rgb; 3] {
        *self.moments.borrow_mut().entry(key).or_insert_with(|| {
            let mut m = [Rgb::ZERO; 3];
            for ((w, y), &v) in self.weights.iter().zip(self.target).zip(b) {
                for c in 0..3 {
                    let wv = w[c] * v;
                    m[0][c] += wv * v;
                    m[1][c] += wv;
                    m[2][c] += wv * y[c];
                }
            }
            m[1] = m[1] * (1.0 / PI);
            m
        })
    }

    fn cross(&self, (ka, a): (Key, &[f64]), (kb, b): (Key, &[f64])) -> Rgb {
        *self.cross.borrow_mut().entry((ka, kb)).or_insert_with(|| {
            let mut d = Rgb::ZERO;
            for ((w, &u), &v) in self.weights.iter().zip(a).zip(b) {
                for c in 0..3 {
                    d[c] += w[c] * u * v;
                }
            }
            d
        })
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
        let m: Vec<[Rgb; 3]> = lobes.iter().map(|&(k, b)| self.moments(k, b)).collect();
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
