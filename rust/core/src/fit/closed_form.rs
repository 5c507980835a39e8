//! The paper's closed-form fit for a given η on data without gloss ([Ershov2004] Sect. 6.3,
//! Problems 1 and 2, Eqs. 7–13).
//!
//! P(β) is expanded in b_k(β) = (1 − (β/βmax)²)^{2k+2}, k < p (Eq. 7; b_k = 0 beyond βmax).
//! Problem 1 gives a_eff and C_k for a colour direction ρ (Eq. 11); Problem 2 gives ρ as the top
//! eigenvector of a symmetric 3×3 matrix; Eq. 13 normalises P and yields R_eff.
//!
//! Notes, measured (README "The fit", the trap of the closed form):
//! - The printed matrix D of Problem 2 equals 3 Σᵢ QᵢQᵢᵀ at the optimum of Problem 1 (there
//!   Σᵢ Q_{ci} (BRDF_{c'i} − t_i R_{c'}) = Σᵢ Q_{ci} Q_{c'i}); we use Σᵢ QᵢQᵢᵀ, the same eigenvector.
//! - P(β) is constrained only where samples exist, so a fixed (βmax, p) either misses narrow
//!   lobes or lets the polynomial explode between and beyond the samples, and the explosion
//!   dominates the normalisation Σ C_k I_k while the residual stays small. [`solve_adaptive`]
//!   follows the lobe: it estimates the spread first, sets βmax to a few spreads and keeps the
//!   coefficients non-negative (each b_k is non-negative and decreasing, so P stays a tame,
//!   decreasing, non-negative lobe wherever no sample constrains it).
//! - The shade term carries the model's 1/π (model deviation 1): t_i below is t_η/π.

use super::nnls::nnls_quadratic;
use crate::error::{Error, Result};
use crate::fresnel::gauss_legendre_nodes;
use crate::measurement::Sample;
use crate::model::{Geometry, Invariants, Lobes};
use crate::rgb::Rgb;
use nalgebra::{DMatrix, DVector, Matrix3, SymmetricEigen};
use std::f64::consts::{FRAC_PI_2, PI};
use wide::f64x4;

/// The polynomial basis of Eq. 7.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Basis {
    /// βmax in radians.
    pub beta_max: f64,
    /// Number of terms p.
    pub terms: usize,
    /// Constrain C_k ≥ 0 (our addition; the paper solves Problem 1 unconstrained).
    pub non_negative: bool,
}

impl Basis {
    #[inline]
    pub fn eval(&self, beta: f64, k: usize) -> f64 {
        let x = beta / self.beta_max;
        if x >= 1.0 {
            0.0
        } else {
            (1.0 - x * x).powi(2 * k as i32 + 2)
        }
    }
    /// All p basis values at β: b_0 = (1 − x²)², b_k = b_{k−1} (1 − x²)².
    #[inline]
    pub fn eval_all(&self, beta: f64, out: &mut [f64]) {
        let x = beta / self.beta_max;
        let q = if x >= 1.0 { 0.0 } else { (1.0 - x * x) * (1.0 - x * x) };
        let mut b = q;
        for o in out.iter_mut() {
            *o = b;
            b *= q;
        }
    }
    /// I_k = ∫₀^{π/2} b_k(β) sin β dβ (Eq. 13), and the same with (1 − cos β) for the δ moment.
    /// The integrands are smooth on [0, min(βmax, π/2)]; 4 Gauss–Legendre panels of 16 nodes
    /// integrate them to 1e-12.
    fn integrals(&self) -> (Vec<f64>, Vec<f64>) {
        let top = self.beta_max.min(FRAC_PI_2);
        let (mut i, mut j) = (vec![0.0; self.terms], vec![0.0; self.terms]);
        let mut b = vec![0.0; self.terms];
        gauss_legendre_nodes(0.0, top, 4, |beta, weight| {
            let (s, c) = beta.sin_cos();
            self.eval_all(beta, &mut b);
            for k in 0..self.terms {
                i[k] += weight * b[k] * s;
                j[k] += weight * b[k] * s * (1.0 - c);
            }
        });
        (i, j)
    }
}

#[derive(Debug, Clone)]
pub struct ClosedForm {
    pub a_eff: Rgb,
    pub r_eff: Rgb,
    /// c_k of Eq. 7 after the normalisation of Eq. 13.
    pub coeffs: Vec<f64>,
    pub basis: Basis,
    /// The Gaussian δ with the same mean of 1 − cos β as the fitted P(β) (for the Gaussian P,
    /// 2π∫(1 − cos β) P sin β dβ = δ up to e^{−1/δ}).
    pub delta: f64,
    /// Δ² of Eq. 8 at the solution.
    pub residual: f64,
}

impl ClosedForm {
    /// The fitted P(β) of Eq. 7.
    pub fn p_of_beta(&self, beta: f64) -> f64 {
        self.coeffs.iter().enumerate().map(|(k, c)| c * self.basis.eval(beta, k)).sum()
    }
}

/// The η-dependent geometry of every sample (shade factor t_i, flake factor f_i, β_i) and the
/// data, computed once: Problems 1 and 2 reuse it for every basis, the spread search for every δ.
#[derive(Debug, Clone)]
pub struct Prepared {
    pub eta: f64,
    t: DVector<f64>,
    f: Vec<f64>,
    cos_beta: Vec<f64>,
    beta: Vec<f64>,
    y: DMatrix<f64>,
}

/// Prepares the samples' geometry at η (four samples at a time).
pub fn prepare(samples: &[Sample], eta: f64) -> Prepared {
    let n = samples.len();
    let mut t = DVector::<f64>::zeros(n);
    let (mut f, mut cos_beta, mut beta) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for b in (0..n).step_by(4) {
        let lane = |k: usize| samples.get(b + k).map_or(Invariants::PADDING, |s| Invariants::new(s.wi, s.wo));
        let (g, _) = Geometry::from_invariants(&Invariants::pack([0, 1, 2, 3].map(lane)), f64x4::splat(eta));
        let cb = g.cos_beta.min(f64x4::ONE);
        let (bt, cbt) = (cb.acos().to_array(), cb.to_array());
        let (te, fv) = (g.t_eta.to_array(), g.f.to_array());
        for l in 0..4.min(n - b) {
            let i = b + l;
            t[i] = te[l] / PI;
            f[i] = fv[l];
            cos_beta[i] = cbt[l];
            beta[i] = bt[l];
        }
    }
    // Sorted by β, so that a basis' support (β < βmax) is a prefix of the samples (each solve
    // then works on a contiguous block).
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_unstable_by(|&a, &b| beta[a].total_cmp(&beta[b]));
    let y = DMatrix::<f64>::from_fn(n, 3, |i, c| samples[order[i]].value[c]);
    let t = DVector::from_iterator(n, order.iter().map(|&i| t[i]));
    let pick = |v: &[f64]| order.iter().map(|&i| v[i]).collect::<Vec<f64>>();
    Prepared { eta, f: pick(&f), cos_beta: pick(&cos_beta), beta: pick(&beta), t, y }
}

/// Problems 1 and 2 for a given η and basis.
pub fn solve(samples: &[Sample], eta: f64, basis: Basis) -> Result<ClosedForm> {
    solve_prepared(&prepare(samples, eta), basis)
}

/// Problems 1 and 2 (Eqs. 7–13) on prepared geometry.
pub fn solve_prepared(prep: &Prepared, basis: Basis) -> Result<ClosedForm> {
    let p = basis.terms;
    let n = prep.f.len();
    if p == 0 || n < p + 2 {
        return Err(Error::Unidentifiable { parameter: "P(beta)".into(), reason: format!("{n} samples for {p} basis terms") });
    }
    // The basis vanishes for β ≥ βmax: only the samples inside the support — a prefix, the
    // prepared samples being sorted by β — have fb ≠ 0.
    let (t, y) = (&prep.t, &prep.y);
    let m_in = prep.beta.partition_point(|&b| b < basis.beta_max);
    // Column-major m_in × p matrix fb_ik = f_i b_k(β_i), b_k = q^(k+1), q = (1 − (β/βmax)²)²,
    // written column by column.
    let mut fb = DMatrix::<f64>::zeros(m_in, p);
    {
        let inv = 1.0 / basis.beta_max;
        let qv: Vec<f64> = prep.beta[..m_in].iter().map(|&b| (1.0 - (b * inv).powi(2)).powi(2)).collect();
        let mut cur: Vec<f64> = prep.f[..m_in].iter().zip(&qv).map(|(f, q)| f * q).collect();
        for k in 0..p {
            fb.column_mut(k).copy_from_slice(&cur);
            for (c, q) in cur.iter_mut().zip(&qv) {
                *c *= q;
            }
        }
    }
    let (t_in, y_in) = (t.rows(0, m_in), y.rows(0, m_in));
    let big_t = t.norm_squared();
    // g_m = (1/T) Σ t_i f_i b_mi ;  R_c = (1/T) Σ t_i BRDF_ci   (Problem 1)
    let gm = fb.tr_mul(&t_in) / big_t;
    let ty_all = y.tr_mul(t);
    let rc = [ty_all[0] / big_t, ty_all[1] / big_t, ty_all[2] / big_t];
    // q_mi = f_i b_mi − t_i g_m ;  A = qᵀq ;  F = qᵀ BRDF. With Σ_i t_i fb_i = T g these are
    //   A = fbᵀfb − T g gᵀ,   F = fbᵀy − T g Rᵀ,
    // sums over the support only, without forming q.
    // A is symmetric: its lower triangle only (36 of 64 dot products for p = 8).
    let mut a = DMatrix::<f64>::zeros(p, p);
    for m in 0..p {
        for k in 0..=m {
            let v = fb.column(m).dot(&fb.column(k)) - big_t * gm[m] * gm[k];
            a[(m, k)] = v;
            a[(k, m)] = v;
        }
    }
    let mut f = fb.tr_mul(&y_in);
    for m in 0..p {
        for c in 0..3 {
            f[(m, c)] -= big_t * gm[m] * rc[c];
        }
    }
    // Σ_k A_mk C̃_kc = F_mc (Eq. 11). A is a Gram matrix; a tiny ridge keeps it solvable when two
    // basis functions coincide on the sampled β.
    let ridge = 1e-13 * (0..p).map(|k| a[(k, k)]).fold(0.0, f64::max);
    let mut ar = a.clone();
    for k in 0..p {
        ar[(k, k)] += ridge;
    }
    let chol = ar.clone().cholesky().ok_or_else(|| Error::Unidentifiable {
        parameter: "P(beta)".into(),
        reason: "no sample lies inside the flake lobe's support (βmax too small for these directions)".into(),
    })?;
    let ct = chol.solve(&f); // p × 3, column c = C̃_c
                             // Q_ci = Σ_k C̃_kc q_ki ; D = Σ_i Q_i Q_iᵀ = C̃ᵀ A C̃ (Problem 2): a 3 × 3 product, no pass
                             // over the samples.
    let dd = ct.transpose() * &a * &ct;
    let d: Matrix3<f64> = Matrix3::from_fn(|x, z| dd[(x, z)]);
    let eig = SymmetricEigen::new(d);
    let top = (0..3).max_by(|&x, &y| eig.eigenvalues[x].total_cmp(&eig.eigenvalues[y])).unwrap_or(0);
    let mut rho = [eig.eigenvectors[(0, top)], eig.eigenvectors[(1, top)], eig.eigenvectors[(2, top)]];
    let (ik, jk) = basis.integrals();
    let norm_of = |cv: &[f64]| cv.iter().zip(&ik).map(|(c, i)| c * i).sum::<f64>();
    // C_k = Σ_c ρ_c C̃_kc (Eq. 11); the eigenvector's sign is chosen so that P has positive area.
    let combine = |rho: &[f64; 3]| -> Vec<f64> { (0..p).map(|k| (0..3).map(|c| rho[c] * ct[(k, c)]).sum()).collect() };
    let mut cvec = combine(&rho);
    if norm_of(&cvec) < 0.0 {
        rho = rho.map(|x| -x);
        cvec = combine(&rho);
    }
    if basis.non_negative {
        // The non-negative minimiser of the same quadratic, Cᵀ A C − 2 Cᵀ Σ_c ρ_c F_c.
        let rhs = DVector::from_fn(p, |k, _| (0..3).map(|c| rho[c] * f[(k, c)]).sum::<f64>());
        cvec = nnls_quadratic(&ar, &rhs);
    }
    let s = norm_of(&cvec);
    if !(s > 0.0) {
        return Err(Error::Unidentifiable {
            parameter: "R_eff".into(),
            reason: "the fitted flake lobe has no positive area (no flake reflection in the data)".into(),
        });
    }
    // a_eff,c = R_c − ρ_c Σ_k g_k C_k (Eq. 11); R_eff,c = ρ_c 2π Σ C_k I_k; c_k = C_k/(2π Σ C_k I_k)
    let gc: f64 = (0..p).map(|k| gm[k] * cvec[k]).sum();
    let a_eff = Rgb([rc[0] - rho[0] * gc, rc[1] - rho[1] * gc, rc[2] - rho[2] * gc]);
    let r_eff = Rgb(rho.map(|r| r * 2.0 * PI * s));
    let coeffs: Vec<f64> = cvec.iter().map(|c| c / (2.0 * PI * s)).collect();
    let delta = 2.0 * PI * coeffs.iter().zip(&jk).map(|(c, j)| c * j).sum::<f64>();
    let pb = &fb * DVector::from_column_slice(&coeffs);
    let mut residual = 0.0;
    for i in 0..n {
        let lobe = if i < m_in { pb[i] } else { 0.0 };
        for c in 0..3 {
            residual += (r_eff[c] * lobe + t[i] * a_eff[c] - y[(i, c)]).powi(2);
        }
    }
    Ok(ClosedForm { a_eff, r_eff, coeffs, basis, delta, residual })
}

/// The closed form with a basis that follows the lobe: the spread √δ̂ is first estimated by a
/// one-dimensional search over the Gaussian P(β) (linear least squares in a_eff, R_eff for each
/// δ, as in Problem 1), then βmax = `BETA_MAX_SPREADS`·√δ̂ (at most 90°), p = 8, C_k ≥ 0.
pub fn solve_adaptive(samples: &[Sample], eta: f64) -> Result<ClosedForm> {
    let prep = prepare(samples, eta);
    let spread = estimate_spread_prepared(&prep);
    let basis = Basis { beta_max: (BETA_MAX_SPREADS * spread).min(FRAC_PI_2), terms: 8, non_negative: true };
    solve_prepared(&prep, basis)
}

/// βmax in units of the estimated spread √δ̂.
pub const BETA_MAX_SPREADS: f64 = 4.0;

/// Golden-section search of ln δ for the Gaussian P(β) minimising Eq. 8; returns √δ̂ (radians).
pub fn estimate_spread(samples: &[Sample], eta: f64) -> f64 {
    estimate_spread_prepared(&prepare(samples, eta))
}

/// [`estimate_spread`] on prepared geometry.
pub fn estimate_spread_prepared(prep: &Prepared) -> f64 {
    let n = prep.f.len();
    let shade = prep.t.as_slice();
    // Sums that do not depend on δ.
    let (mut sss, mut ssy, mut syy) = (0.0, [0.0; 3], [0.0; 3]);
    for i in 0..n {
        let sv = shade[i];
        sss += sv * sv;
        for c in 0..3 {
            let v = prep.y[(i, c)];
            ssy[c] += sv * v;
            syy[c] += v * v;
        }
    }
    let objective = |ln_delta: f64| -> f64 {
        let lobes = Lobes::new(1.0, ln_delta.exp());
        let (mut sgg, mut sgs, mut sgy) = (0.0, 0.0, [0.0; 3]);
        for i in 0..n {
            let gv = prep.f[i] * lobes.flake(prep.cos_beta[i]);
            sgg += gv * gv;
            sgs += gv * shade[i];
            for c in 0..3 {
                sgy[c] += gv * prep.y[(i, c)];
            }
        }
        let det = sgg * sss - sgs * sgs;
        (0..3)
            .map(|c| {
                if det > 0.0 {
                    let x = (sgy[c] * sss - ssy[c] * sgs) / det;
                    let z = (ssy[c] * sgg - sgy[c] * sgs) / det;
                    syy[c] - x * sgy[c] - z * ssy[c]
                } else {
                    syy[c] - ssy[c] * ssy[c] / sss.max(1e-300)
                }
            })
            .sum()
    };
    // Bracket on a coarse grid first (the objective can have shallow side minima), then refine.
    let (lo, hi) = ((0.5f64).to_radians().powi(2).ln(), (45f64).to_radians().powi(2).ln());
    let k = 24;
    let grid: Vec<f64> = (0..=k).map(|i| lo + (hi - lo) * i as f64 / k as f64).collect();
    let best = (0..=k).min_by(|&a, &b| objective(grid[a]).total_cmp(&objective(grid[b]))).unwrap_or(k / 2);
    let (mut a, mut b) = (grid[best.saturating_sub(1)], grid[(best + 1).min(k)]);
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    let (mut x1, mut x2) = (b - phi * (b - a), a + phi * (b - a));
    let (mut f1, mut f2) = (objective(x1), objective(x2));
    for _ in 0..30 {
        if f1 < f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - phi * (b - a);
            f1 = objective(x1);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + phi * (b - a);
            f2 = objective(x2);
        }
    }
    (0.5 * (a + b)).exp().sqrt()
}
