//! Non-negative least squares on the normal equations (Lawson–Hanson active set): the inner
//! linear step of the paper's closed form (its polynomial coefficients) and of the default fit
//! (the shade and the flake lobes' reflectances at fixed spreads).

use nalgebra::{DMatrix, DVector};

/// min ½ xᵀ A x − bᵀ x subject to x ≥ 0 (Lawson–Hanson active set on the normal equations).
pub(crate) fn nnls_quadratic(a: &DMatrix<f64>, b: &DVector<f64>) -> Vec<f64> {
    let p = b.len();
    let mut x = vec![0.0; p];
    let mut passive = vec![false; p];
    for _outer in 0..(3 * p + 3) {
        // Gradient of the objective: w = b − A x.
        let w: Vec<f64> = (0..p).map(|i| b[i] - (0..p).map(|j| a[(i, j)] * x[j]).sum::<f64>()).collect();
        let cand = (0..p).filter(|&i| !passive[i] && w[i] > 1e-14 * b.amax().max(1e-300)).max_by(|&i, &j| w[i].total_cmp(&w[j]));
        let Some(j) = cand else { break };
        passive[j] = true;
        loop {
            let idx: Vec<usize> = (0..p).filter(|&i| passive[i]).collect();
            let sub = DMatrix::from_fn(idx.len(), idx.len(), |r, c| a[(idx[r], idx[c])]);
            let rhs = DVector::from_fn(idx.len(), |r, _| b[idx[r]]);
            let z = match sub.clone().cholesky() {
                Some(ch) => ch.solve(&rhs),
                None => match sub.lu().solve(&rhs) {
                    Some(z) => z,
                    None => return x,
                },
            };
            if z.iter().all(|&v| v > 0.0) {
                for (r, &i) in idx.iter().enumerate() {
                    x[i] = z[r];
                }
                break;
            }
            // Step back to the boundary and drop the variables that hit zero.
            let mut alpha = 1.0f64;
            for (r, &i) in idx.iter().enumerate() {
                if z[r] <= 0.0 {
                    alpha = alpha.min(x[i] / (x[i] - z[r]));
                }
            }
            for (r, &i) in idx.iter().enumerate() {
                x[i] += alpha * (z[r] - x[i]);
                if x[i] <= 1e-15 {
                    x[i] = 0.0;
                    passive[i] = false;
                }
            }
        }
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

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
