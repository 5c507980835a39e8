//! Step 5 of the default fit: the covariance, the populations the data leave undetermined, and
//! the report (errors per incidence, standard errors, warnings).

use super::{Data, Lm, Params, LN_W_BOUNDS};
use crate::error::{Error, Result};
use crate::fit::{error_terms, log_ratio, model_values, per_geometry, sum_errors, FitOptions, FitReport, PopulationFit, StdErrors};
use crate::flakes::FlakeShape;
use crate::measurement::Sample;
use crate::model::Effective;
use crate::rgb::Rgb;
use nalgebra::{DMatrix, DVector};

/// The covariance s² (JᵀJ)⁻¹ of a run, zero rows for parameters held by equal bounds.
fn covariance(run: &Lm, eta: (f64, f64), samples: usize) -> Option<DMatrix<f64>> {
    let n = run.p.v.len();
    let (lo, hi) = run.p.bounds(eta);
    let free: Vec<usize> = (0..n).filter(|&i| lo[i] < hi[i]).collect();
    let dof = (3 * samples).saturating_sub(free.len()).max(1) as f64;
    let s2 = run.cost / dof;
    let mut sub = DMatrix::<f64>::zeros(free.len(), free.len());
    for (a, &i) in free.iter().enumerate() {
        for (b, &j) in free.iter().enumerate() {
            sub[(a, b)] = run.jtj[(i, j)];
        }
    }
    let inv = sub.try_inverse()?;
    let mut cov = DMatrix::<f64>::zeros(n, n);
    for (a, &i) in free.iter().enumerate() {
        for (b, &j) in free.iter().enumerate() {
            cov[(i, j)] = s2 * inv[(a, b)];
        }
    }
    Some(cov)
}

/// The population (of two or more) whose spread is the most uncertain, if over 25 % (of √δ,
/// one standard error); with the covariance singular, the weakest population.
pub(super) fn unsupported(data: &Data, run: &Lm, eta: (f64, f64)) -> Option<usize> {
    let k_pop = run.p.populations();
    if k_pop < 2 {
        return None;
    }
    let Some(cov) = covariance(run, eta, data.inv.len()) else {
        let pops = run.p.pops();
        return (0..k_pop).min_by(|&a, &b| pops[a].1.max_component().total_cmp(&pops[b].1.max_component()));
    };
    (0..k_pop)
        .map(|k| (k, 0.5 * cov[(5 + 4 * k, 5 + 4 * k)].max(0.0).sqrt()))
        .filter(|&(_, rel)| rel > 0.25)
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|x| x.0)
}

#[allow(clippy::too_many_arguments)]
pub(super) fn report(
    samples: &[Sample],
    data: &Data,
    run: &Lm,
    eff: &Effective,
    opts: FitOptions,
    eta: (f64, f64),
    iterations: usize,
    mut warnings: Vec<String>,
) -> Result<FitReport> {
    let values = model_values(eff, samples);
    let terms: Vec<[[f64; 3]; 3]> = samples.iter().zip(&values).map(|(s, m)| error_terms(s, m, &log_ratio(s, m, data.eps))).collect();
    let (rel_rms, log_rms) = sum_errors(terms.iter().copied());
    let per_geometry = per_geometry(samples, &terms);
    let n = run.p.v.len();
    let Some(cov) = covariance(run, eta, samples.len()) else {
        return Err(Error::Unidentifiable {
            parameter: "the paint".into(),
            reason: "the samples do not constrain all parameters (singular normal matrix)".into(),
        });
    };
    // The standard error of any function of the parameters by the delta method.
    let se_of = |f: &dyn Fn(&Params) -> f64| -> f64 {
        let mut grad = DVector::<f64>::zeros(n);
        for i in 0..n {
            let h = 1e-6 * run.p.v[i].abs().max(1e-4);
            let (mut a, mut b) = (run.p.clone(), run.p.clone());
            a.v[i] -= h;
            b.v[i] += h;
            grad[i] = (f(&b) - f(&a)) / (2.0 * h);
        }
        grad.dot(&(&cov * &grad)).max(0.0).sqrt()
    };
    let total = |c: usize| move |p: &Params| p.pops().iter().map(|x| x.1[c]).sum::<f64>();
    // δ = Σ_k m_k δ_k, the mean disalignment (`flakes.rs`).
    let mean_delta = |p: &Params| FlakeShape::from_populations(&p.pops()).map_or(f64::NAN, |x| x.1);
    let se_diag = |i: usize| cov[(i, i)].max(0.0).sqrt();
    let mut unidentified = Vec::new();
    let flakes_absent = eff.r_eff.max_component() < 1e-5;
    if flakes_absent {
        unidentified.push("delta: the paint shows no flake lobe (R_eff = 0), so the flake spread has no effect on its BRDF".to_string());
        warnings.push("no flake lobe found: fitted as a solid paint (R_eff = 0)".to_string());
    }
    let se_lnw = se_diag(4);
    if se_lnw > 0.25 {
        return Err(Error::Unidentifiable {
            parameter: "w".into(),
            reason: format!(
                "the samples leave it uncertain by ±{:.0} % (one standard error); measure closer to the specular peak",
                100.0 * se_lnw
            ),
        });
    }
    let populations: Vec<PopulationFit> = (0..run.p.populations())
        .map(|k| {
            let (d, r) = run.p.pops()[k];
            let se_ln_d = se_diag(5 + 4 * k);
            PopulationFit {
                spread_deg: d.sqrt().to_degrees(),
                spread_deg_se: 0.5 * se_ln_d * d.sqrt().to_degrees(),
                r_eff: r,
                r_eff_se: Rgb([se_diag(6 + 4 * k), se_diag(7 + 4 * k), se_diag(8 + 4 * k)]),
            }
        })
        .collect();
    if !flakes_absent {
        for p in &populations {
            if p.spread_deg_se > 0.25 * p.spread_deg {
                return Err(Error::Unidentifiable {
                    parameter: "delta".into(),
                    reason: format!(
                        "a flake population of spread {:.2}° is uncertain by ±{:.0} % (one standard error); measure closer to the flake peak",
                        p.spread_deg,
                        100.0 * p.spread_deg_se / p.spread_deg
                    ),
                });
            }
        }
    }
    let fit_eta = eta.0 < eta.1;
    let se_eta = se_diag(3);
    if fit_eta && (eff.eta <= eta.0 + 1e-6 || eff.eta >= eta.1 - 1e-6) {
        warnings.push(format!(
            "eta rests on the binder limit {:.2} (binders lie in {:.2}–{:.2}): the data would move it further; the gloss peak or the flake lobe's angles disagree with a clear coat of this index",
            eff.eta, eta.0, eta.1
        ));
    }
    if eff.w.ln() <= LN_W_BOUNDS.0 + 1e-9 || eff.w.ln() >= LN_W_BOUNDS.1 - 1e-9 {
        warnings.push(format!(
            "the gloss width w ended at the search bound {:.4}: the gloss lobe is not the shape of this paint's peak",
            eff.w
        ));
    }
    let delta_se = se_of(&mean_delta);
    let std_errors = StdErrors {
        a_eff: Rgb([se_diag(0), se_diag(1), se_diag(2)]),
        r_eff: Rgb([se_of(&total(0)), se_of(&total(1)), se_of(&total(2))]),
        eta: if fit_eta { se_eta } else { 0.0 },
        w: se_lnw * eff.w,
        delta: delta_se,
        glitter_spread_deg: 0.5 * delta_se / eff.delta.max(1e-300) * eff.glitter_spread_deg(),
    };
    Ok(FitReport {
        samples: samples.len(),
        loss: opts.loss,
        rel_rms,
        log_rms,
        log_floor: data.eps,
        per_geometry,
        std_errors,
        iterations,
        unidentified,
        warnings,
        populations,
    })
}
