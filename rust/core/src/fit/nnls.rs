//! Non-negative least squares on the normal equations (Lawson–Hanson active set): the inner
//! linear step of the paper's closed form (its polynomial coefficients) and of the default fit
//! (the shade and the flake lobes' reflectances at fixed spreads).

use nalgebra::{DMatrix, DVector};

/// min ½ xᵀ A x − bᵀ x subject to x ≥ 0 (Lawson–Hanson active set on the normal equations).
pub(crate) fn nnls_quadratic(a: &DMatrix<f64>, b: &DVector<f64>) -> Vec<f64> {
    let mut ws = Nnls::new(b.len());
    ws.solve(a, b, false);
    ws.x
}

/// The buffers of [`nnls_quadratic`] for one problem size, reused from solve to solve, and the
/// last solution, whose support can start the next solve (a warm start: a grid of neighbouring
/// problems mostly shares its active set).
pub(crate) struct Nnls {
    pub(crate) x: Vec<f64>,
    passive: Vec<bool>,
    idx: Vec<usize>,
    /// The Cholesky factor of the passive block (row-major, `idx.len()` square) and the solution on it.
    l: Vec<f64>,
    z: Vec<f64>,
}

impl Nnls {
    pub(crate) fn new(p: usize) -> Nnls {
        Nnls { x: vec![0.0; p], passive: vec![false; p], idx: Vec::with_capacity(p), l: vec![0.0; p * p], z: vec![0.0; p] }
    }

    /// The minimiser into `self.x`. With `warm`, the variables positive in the last solution
    /// start passive (those whose solution on that set is not positive leave it, one round at a
    /// time, until it is); then Lawson–Hanson goes on as from a cold start.
    pub(crate) fn solve(&mut self, a: &DMatrix<f64>, b: &DVector<f64>, warm: bool) {
        let p = b.len();
        let tol = 1e-14 * b.amax().max(1e-300);
        if warm {
            for i in 0..p {
                self.passive[i] = self.x[i] > 0.0;
                self.x[i] = 0.0;
            }
            loop {
                if !self.solve_passive(a, b) {
                    self.passive.iter_mut().for_each(|v| *v = false);
                    break;
                }
                let mut negative = false;
                for (r, &i) in self.idx.iter().enumerate() {
                    if self.z[r] <= 0.0 {
                        self.passive[i] = false;
                        negative = true;
                    }
                }
                if !negative {
                    for (r, &i) in self.idx.iter().enumerate() {
                        self.x[i] = self.z[r];
                    }
                    break;
                }
            }
        } else {
            self.x.iter_mut().for_each(|v| *v = 0.0);
            self.passive.iter_mut().for_each(|v| *v = false);
        }
        for _outer in 0..(3 * p + 3) {
            // The gradient of the objective, b − A x, decides which variable enters.
            let mut cand: Option<(usize, f64)> = None;
            for i in 0..p {
                if self.passive[i] {
                    continue;
                }
                let w = b[i] - (0..p).map(|j| a[(i, j)] * self.x[j]).sum::<f64>();
                if w > tol && cand.is_none_or(|(_, best)| w > best) {
                    cand = Some((i, w));
                }
            }
            let Some((j, _)) = cand else { break };
            self.passive[j] = true;
            loop {
                if !self.solve_passive(a, b) {
                    return;
                }
                if self.z[..self.idx.len()].iter().all(|&v| v > 0.0) {
                    for (r, &i) in self.idx.iter().enumerate() {
                        self.x[i] = self.z[r];
                    }
                    break;
                }
                // Step back to the boundary and drop the variables that hit zero.
                let mut alpha = 1.0f64;
                for (r, &i) in self.idx.iter().enumerate() {
                    if self.z[r] <= 0.0 {
                        alpha = alpha.min(self.x[i] / (self.x[i] - self.z[r]));
                    }
                }
                for (r, &i) in self.idx.iter().enumerate() {
                    self.x[i] += alpha * (self.z[r] - self.x[i]);
                    if self.x[i] <= 1e-15 {
                        self.x[i] = 0.0;
                        self.passive[i] = false;
                    }
                }
            }
        }
    }

    /// The unconstrained minimiser on the passive variables into `z` (their indices into `idx`),
    /// by Cholesky, or LU where the block is not positive definite; false if singular.
    fn solve_passive(&mut self, a: &DMatrix<f64>, b: &DVector<f64>) -> bool {
        self.idx.clear();
        self.idx.extend((0..b.len()).filter(|&i| self.passive[i]));
        let m = self.idx.len();
        let (idx, l, z) = (&self.idx, &mut self.l, &mut self.z);
        // A = L Lᵀ, then L y = b and Lᵀ z = y.
        let mut definite = true;
        'factor: for r in 0..m {
            for c in 0..=r {
                let mut v = a[(idx[r], idx[c])];
                for k in 0..c {
                    v -= l[r * m + k] * l[c * m + k];
                }
                if r == c {
                    if v <= 0.0 {
                        definite = false;
                        break 'factor;
                    }
                    l[r * m + r] = v.sqrt();
                } else {
                    l[r * m + c] = v / l[c * m + c];
                }
            }
        }
        if definite {
            for r in 0..m {
                let mut v = b[idx[r]];
                for k in 0..r {
                    v -= l[r * m + k] * z[k];
                }
                z[r] = v / l[r * m + r];
            }
            for r in (0..m).rev() {
                let mut v = z[r];
                for k in r + 1..m {
                    v -= l[k * m + r] * z[k];
                }
                z[r] = v / l[r * m + r];
            }
            return true;
        }
        let sub = DMatrix::from_fn(m, m, |r, c| a[(idx[r], idx[c])]);
        let rhs = DVector::from_fn(m, |r, _| b[idx[r]]);
        match sub.lu().solve(&rhs) {
            Some(s) => {
                z[..m].copy_from_slice(s.as_slice());
                true
            }
            None => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A warm start from any support ends where a cold start does.
    #[test]
    fn a_warm_start_finds_the_cold_minimiser() {
        let mut rng = crate::random::SplitMix64(7);
        for p in [3usize, 8, 13] {
            let mut ws = Nnls::new(p);
            for _ in 0..50 {
                let m = DMatrix::from_fn(2 * p, p, |_, _| rng.normal());
                let a = m.transpose() * &m;
                let b = DVector::from_fn(p, |_, _| rng.normal());
                let cold = nnls_quadratic(&a, &b);
                ws.solve(&a, &b, true);
                for (w, c) in ws.x.iter().zip(&cold) {
                    assert!((w - c).abs() <= 1e-9 * (1.0 + c.abs()), "p {p}: warm {:?} vs cold {cold:?}", ws.x);
                }
                // The KKT conditions: x ≥ 0, gradient b − A x ≤ 0 where x = 0 and ≈ 0 where x > 0.
                let g = &b - &a * DVector::from_column_slice(&cold);
                for i in 0..p {
                    assert!(cold[i] >= 0.0);
                    assert!(if cold[i] > 0.0 { g[i].abs() < 1e-8 } else { g[i] < 1e-8 }, "p {p}, {i}: x {} gradient {}", cold[i], g[i]);
                }
            }
        }
    }

    #[test]
    fn a_constraint_that_binds_gives_the_closed_form_of_the_rest() {
        // min ‖x1 a1 + x2 a2 − b‖² with the unconstrained optimum x2 < 0 → x2 = 0, x1 = a1·b/|a1|².
        let a1 = [1.0, 1.0, 0.0];
        let a2 = [1.0, 0.0, 1.0];
        let b = [1.0, 2.0, -1.0];
        let dot = |u: &[f64; 3], v: &[f64; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
        let g = DMatrix::from_row_slice(2, 2, &[dot(&a1, &a1), dot(&a1, &a2), dot(&a2, &a1), dot(&a2, &a2)]);
        let h = DVector::from_vec(vec![dot(&a1, &b), dot(&a2, &b)]);
        let x = nnls_quadratic(&g, &h);
        assert!((x[0] - 1.5).abs() < 1e-12 && x[1] == 0.0, "{x:?}");
    }
}
