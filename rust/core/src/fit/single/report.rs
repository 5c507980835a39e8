//! Step 3 of the one-lobe fit: errors, standard errors, identifiability.

use super::{geo_of, inv_of, FitData, LN_DELTA_BOUNDS, LN_W_BOUNDS, M9};
use crate::error::{Error, Result};
use crate::fit::lanes::Lanes;
use crate::fit::{error_terms, log_ratio, per_geometry, sum_errors, FitOptions, FitReport, GroupError, StdErrors};
use crate::measurement::Sample;
use crate::model::{Effective, Geometry, Lobes};
use crate::rgb::Rgb;
use std::f64::consts::PI;
use wide::f64x4;

/// Step 3: errors, standard errors, identifiability.
pub(super) fn build_report(
    samples: &[Sample],
    data: &FitData,
    eff: &Effective,
    opts: FitOptions,
    eps: f64,
    iterations: usize,
    jtj: &M9,
    cost: f64,
) -> Result<FitReport> {
    let (values, ln_ratio) = fitted_values(eff, samples, data);
    // Each sample's terms of `errors`, computed once for the totals and the groups (summed in
    // the same order as `errors` sums them; the logarithms four at a time, so the numbers are
    // those of `errors` to rounding).
    let terms: Vec<[[f64; 3]; 3]> = samples.iter().zip(&values).zip(&ln_ratio).map(|((s, m), l)| error_terms(s, m, l)).collect();
    let (rel_rms, log_rms) = sum_errors(terms.iter().copied());
    let per_geometry = per_geometry(samples, &terms);
    report_tail(samples, eff, opts, eps, iterations, jtj, cost, rel_rms, log_rms, per_geometry)
}

#[allow(clippy::too_many_arguments)]
fn report_tail(
    samples: &[Sample],
    eff: &Effective,
    opts: FitOptions,
    eps: f64,
    iterations: usize,
    jtj: &M9,
    cost: f64,
    rel_rms: f64,
    log_rms: f64,
    per_geometry: Vec<GroupError>,
) -> Result<FitReport> {
    // Covariance: s² (JᵀJ)⁻¹ with s² = Σr²/(N − p).
    let fit_eta = opts.fixed_eta.is_none();
    let mut unidentified = Vec::new();
    let mut warnings = Vec::new();
    let flakes_absent = eff.r_eff.max_component() < 1e-5;
    let mut active: Vec<usize> = (0..9).filter(|&i| (fit_eta || i != 6) && !(flakes_absent && i >= 3 && i != 6 && i != 7)).collect();
    if flakes_absent {
        unidentified.push("delta: the paint shows no flake lobe (R_eff = 0), so the flake spread has no effect on its BRDF".to_string());
        warnings.push("no flake lobe found: fitted as a solid paint (R_eff = 0)".to_string());
    }
    active.sort_unstable();
    let n = active.len();
    let dof = (3 * samples.len()).saturating_sub(n).max(1) as f64;
    let s2 = cost / dof;
    let mut sub = nalgebra::DMatrix::<f64>::zeros(n, n);
    for (a, &i) in active.iter().enumerate() {
        for (b, &j) in active.iter().enumerate() {
            sub[(a, b)] = jtj[(i, j)];
        }
    }
    let mut se = [0.0f64; 9];
    let inv = sub.clone().try_inverse();
    match inv {
        Some(inv) => {
            for (a, &i) in active.iter().enumerate() {
                se[i] = (s2 * inv[(a, a)].max(0.0)).sqrt();
            }
        }
        None => {
            return Err(Error::Unidentifiable {
                parameter: "the paint".into(),
                reason: "the samples do not constrain all parameters (singular normal matrix)".into(),
            })
        }
    }
    // se of ln w and ln δ are relative errors of w and δ.
    let checks = [(7usize, "w", 0.25), (8, "delta", 0.25)];
    for (i, name, limit) in checks {
        if active.contains(&i) && se[i] > limit {
            return Err(Error::Unidentifiable {
                parameter: name.into(),
                reason: format!(
                    "the samples leave it uncertain by ±{:.0} % (one standard error); measure closer to the {} peak",
                    100.0 * se[i],
                    if name == "w" { "specular" } else { "flake" }
                ),
            });
        }
    }
    if fit_eta && se[6] > 0.05 {
        return Err(Error::Unidentifiable {
            parameter: "eta".into(),
            reason: format!(
                "the samples leave it uncertain by ±{:.3}; fix it (e.g. --eta 1.5) or measure the gloss peak at more incidence angles",
                se[6]
            ),
        });
    }
    if fit_eta && (eff.eta <= opts.eta_range.0 + 1e-9 || eff.eta >= opts.eta_range.1 - 1e-9) {
        warnings.push(format!("eta ended at the search bound {:.2}: the gloss amplitude disagrees with the Fresnel prediction", eff.eta));
    }
    let at_bound = |v: f64, (lo, hi): (f64, f64)| v.ln() <= lo + 1e-9 || v.ln() >= hi - 1e-9;
    if at_bound(eff.w, LN_W_BOUNDS) {
        warnings.push(format!(
            "the gloss width w ended at the search bound {:.4}: the gloss lobe is not the shape of this paint's peak",
            eff.w
        ));
    }
    if !flakes_absent && at_bound(eff.delta, LN_DELTA_BOUNDS) {
        warnings.push(format!("the flake spread ended at the search bound {:.2}°", eff.glitter_spread_deg()));
    }
    let std_errors = StdErrors {
        a_eff: Rgb([se[0], se[1], se[2]]),
        r_eff: Rgb([se[3], se[4], se[5]]),
        eta: se[6],
        w: se[7] * eff.w,
        delta: se[8] * eff.delta,
        // √δ = exp(ln δ / 2): its relative error is half that of δ.
        glitter_spread_deg: 0.5 * se[8] * eff.glitter_spread_deg(),
    };
    Ok(FitReport {
        samples: samples.len(),
        loss: opts.loss,
        rel_rms,
        log_rms,
        log_floor: eps,
        per_geometry,
        std_errors,
        iterations,
        unidentified,
        warnings,
        populations: Vec::new(),
    })
}

lanes_dispatch! {
    /// [`model_values`] at the fit's samples, from their invariants already packed in `data` (all
    /// samples, stride 1): the same numbers as [`Effective::eval_batch`] (the same operations per
    /// lane; the last `n mod 4` samples by the scalar path, as there); with them ln(m + ε) − ln(y + ε)
    /// per channel (four at a time, ln(y + ε) from `data`).
    pub(super) fn fitted_values / fitted_values_avx2 (eff: &Effective, samples: &[Sample], data: &FitData) -> (Vec<Rgb>, Vec<[f64; 3]>) = fitted_values_with
}

#[inline(always)]
pub(super) fn fitted_values_with<V: Lanes>(eff: &Effective, samples: &[Sample], data: &FitData) -> (Vec<Rgb>, Vec<[f64; 3]>) {
    let n = samples.len();
    debug_assert_eq!(data.n, n);
    let whole = n / 4 * 4;
    let lobes = Lobes::new(eff.w, eff.delta);
    let eta = V::splat(eff.eta);
    let inv_pi = V::splat(1.0 / PI);
    let mut out = vec![Rgb::ZERO; n];
    // The last evaluation's geometry where it was at this η (it mostly is: the accepted step).
    let cache = data.geometry.borrow();
    let cached = cache.eta == Some(eff.eta.to_bits());
    for (b, inv) in data.inv[..whole / 4].iter().enumerate() {
        let g = if cached { geo_of::<V>(&cache.blocks[b][0]) } else { Geometry::from_invariants(&inv_of::<V>(inv), eta).0 };
        let k = (g.r_gloss * lobes.gloss(g.cos_theta_spec)).to_array();
        let fp = (g.f * lobes.flake(g.cos_beta)).to_array();
        let sh = (g.t_eta * inv_pi).to_array();
        for l in 0..4 {
            let s = &samples[4 * b + l];
            if s.wi[2] > 0.0 && s.wo[2] > 0.0 {
                out[4 * b + l] = Rgb([0, 1, 2].map(|c| k[l] + eff.r_eff[c] * fp[l] + eff.a_eff[c] * sh[l]));
            }
        }
    }
    let wi: Vec<[f64; 3]> = samples[whole..].iter().map(|s| s.wi).collect();
    let wo: Vec<[f64; 3]> = samples[whole..].iter().map(|s| s.wo).collect();
    eff.eval_batch(&wi, &wo, &mut out[whole..]);
    let eps = V::splat(data.eps);
    let mut ln_ratio = vec![[0.0; 3]; n];
    for (b, ln_y) in data.ln_y[..whole / 4].iter().enumerate() {
        for c in 0..3 {
            let m = V::of(&f64x4::from([0, 1, 2, 3].map(|l| out[4 * b + l][c])));
            let r = ((m + eps).ln() - V::of(&ln_y[c])).to_array();
            for l in 0..4 {
                ln_ratio[4 * b + l][c] = r[l];
            }
        }
    }
    for i in whole..n {
        ln_ratio[i] = log_ratio(&samples[i], &out[i], data.eps);
    }
    (out, ln_ratio)
}
