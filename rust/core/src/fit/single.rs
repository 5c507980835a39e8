//! The paper's one flake lobe: the nine-parameter fit (a_eff, R_eff per channel, η, w, δ), from
//! no initial guess and deterministic (`FlakeModel::Single`; the default fit before flake
//! populations, kept for comparison and for the presets made with it):
//! 1. variable projection on a fixed grid of (w, √δ) at η = 1.5 (`grid.rs`): for fixed nonlinear
//!    parameters the model is linear in a_eff and R_eff per channel (the paper's observation
//!    behind Eq. 8), solved in closed form under relative (1/y²) weights;
//! 2. Levenberg–Marquardt on all nine parameters from the competitive grid minima (`lm.rs`);
//! 3. identifiability: the Gauss–Newton covariance gives each parameter's standard error; a
//!    parameter the data do not determine is an error, not a guess (`report.rs`).
//!
//! The inner loops run four samples at a time on the packed data below, on AVX2 where the CPU
//! has it (`lanes_dispatch!`, the one place that calls unsafe code).

use super::{log_floor, FitOptions, FitResult};
use crate::error::{Error, Result};
use crate::measurement::Sample;
use crate::model::Effective;
use crate::rgb::Rgb;
use nalgebra::{SMatrix, SVector};

pub(super) use super::packed::{geo_of, geo_store, inv_of, FitData, PerSample};

mod grid;
mod lm;
mod report;

use grid::grid_starts;
use lm::levenberg_marquardt;
use report::build_report;

const LN_W_BOUNDS: (f64, f64) = (-6.9, -0.7); // w in [1e-3, 0.5]
const LN_DELTA_BOUNDS: (f64, f64) = (-11.5, -0.5); // √δ in [0.18°, 44°]
const R_MAX: f64 = 0.4999;
const A_MAX: f64 = 5.0;
const ETA_START: f64 = 1.5;

/// Parameter vector of the nonlinear stage: a_eff (3), R_eff (3), η, ln w, ln δ.
type P9 = SVector<f64, 9>;
type M9 = SMatrix<f64, 9, 9>;

fn to_effective(p: &P9) -> Effective {
    Effective {
        a_eff: Rgb([p[0], p[1], p[2]]),
        r_eff: Rgb([p[3], p[4], p[5]]),
        eta: p[6],
        w: p[7].exp(),
        delta: p[8].exp(),
        flakes: crate::flakes::FlakeShape::SINGLE,
    }
}

/// Lower and upper bounds of the nine search parameters.
fn bounds(eta: (f64, f64)) -> ([f64; 9], [f64; 9]) {
    let (elo, ehi) = eta;
    (
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, elo, LN_W_BOUNDS.0, LN_DELTA_BOUNDS.0],
        [A_MAX, A_MAX, A_MAX, R_MAX, R_MAX, R_MAX, ehi, LN_W_BOUNDS.1, LN_DELTA_BOUNDS.1],
    )
}

fn clamp_params(p: &mut P9, eta: (f64, f64)) {
    for c in 0..3 {
        p[c] = p[c].clamp(0.0, A_MAX);
        p[3 + c] = p[3 + c].clamp(0.0, R_MAX);
    }
    p[6] = p[6].clamp(eta.0, eta.1);
    p[7] = p[7].clamp(LN_W_BOUNDS.0, LN_W_BOUNDS.1);
    p[8] = p[8].clamp(LN_DELTA_BOUNDS.0, LN_DELTA_BOUNDS.1);
}

/// How many distinct grid minima the nonlinear stage starts from.
const STARTS: usize = 3;
/// A grid minimum starts a run only if its loss is within this factor of the best one's.
const GRID_RIVAL: f64 = 2.0;
/// The basin is chosen on every COARSE_STRIDE-th sample (of at least 200).
const COARSE_STRIDE: usize = 3;
/// Iterations each start runs before only the best one continues.
const RACE_ITERATIONS: usize = 5;
const MAX_ITERATIONS: usize = 200;

/// The fit of [`super::fit`] with one flake lobe (the input checked there).
pub(super) fn fit(samples: &[Sample], opts: FitOptions) -> Result<FitResult> {
    let eps = log_floor(samples);
    // Choose the basin on every COARSE_STRIDE-th sample (a fraction of the work, the same
    // minima), then polish on all samples. The competitive grid minima race for a few
    // iterations and only the leader goes on: a start in a wrong basin (the gloss lobe
    // swallowing the flake lobe, η at a bound) is several times worse by then.
    let per = PerSample::new(samples, eps);
    let stride = if samples.len() >= 200 { COARSE_STRIDE } else { 1 };
    let coarse_data = FitData::new(samples, &per, stride, eps);
    let mut iterations = 0;
    let mut leader: Option<Lm> = None;
    let eta_start = opts.fixed_eta.unwrap_or(ETA_START.clamp(opts.eta_range.0, opts.eta_range.1));
    for p0 in grid_starts(&coarse_data, eta_start) {
        let run = levenberg_marquardt(&coarse_data, p0, None, opts, 0.3, RACE_ITERATIONS);
        iterations += run.iterations;
        if leader.as_ref().is_none_or(|b| run.lin.cost < b.lin.cost) {
            leader = Some(run);
        }
    }
    let Some(leader) = leader else {
        return Err(Error::Unidentifiable { parameter: "the paint".into(), reason: "no starting point".into() });
    };
    // The leader goes on from where the race left it (its linearisation there is at hand).
    let coarse_fit = levenberg_marquardt(&coarse_data, leader.params, Some((leader.lin, leader.lambda)), opts, 0.3, MAX_ITERATIONS);
    let full_data = FitData::new(samples, &per, 1, eps);
    let last = levenberg_marquardt(&full_data, coarse_fit.params, None, opts, 0.1, MAX_ITERATIONS);
    iterations += coarse_fit.iterations + last.iterations;
    let (p, jtj, cost) = (last.params, last.lin.jtj, last.lin.cost);
    let eff = to_effective(&p);
    let report = build_report(samples, &full_data, &eff, opts, eps, iterations, &jtj, cost)?;
    let mut eff = eff;
    if report.unidentified.iter().any(|u| u.starts_with("delta")) {
        eff.r_eff = Rgb::ZERO;
    }
    Ok(FitResult { effective: eff, report })
}

/// Residuals of the loss and their derivatives for the model `p` at one sample; the nine
/// parameter slots per channel are a_c, R_c, η, ln w, ln δ.
struct Linearised {
    cost: f64,
    jtj: M9,
    jtr: P9,
}

/// The outcome of one Levenberg–Marquardt run.
struct Lm {
    params: P9,
    iterations: usize,
    /// The linearisation at `params` (JᵀJ for the covariance; a run going on from here reuses it).
    lin: Linearised,
    /// The damping the run ended with (a run going on from here starts with it).
    lambda: f64,
}

#[cfg(test)]
mod tests {
    use super::grid::{grid_table, grid_table_with};
    use super::lm::{linearise, linearise_with};
    use super::report::{fitted_values, fitted_values_with};
    use super::*;
    use crate::fit::{lanes, model_values, Loss};
    use crate::synth::paper_grid_measurement;
    use wide::f64x4;

    fn samples() -> Vec<Sample> {
        let e = Effective::new(Rgb([0.3, 0.08, 0.05]), Rgb([0.2, 0.12, 0.05]), 6f64.to_radians().powi(2), 1.5, 0.05).unwrap();
        paper_grid_measurement(&e, 0.01, 3).samples
    }

    /// The AVX2 loop gives the bits of the SSE2 one: the fit does not depend on the CPU.
    #[test]
    fn linearise_is_the_same_on_every_cpu() {
        let s = samples();
        let eps = log_floor(&s);
        let per = PerSample::new(&s, eps);
        let p = P9::from_column_slice(&[0.3, 0.1, 0.05, 0.2, 0.1, 0.06, 1.47, 0.04f64.ln(), 0.011f64.ln()]);
        for (loss, fit_eta) in [(Loss::Log, true), (Loss::Log, false), (Loss::Linear, true)] {
            // Fresh data each time: no geometry cached from the other path. The third call
            // reuses the cached geometry.
            let a = linearise_with::<f64x4>(&FitData::new(&s, &per, 1, eps), &p, loss, fit_eta);
            let data = FitData::new(&s, &per, 1, eps);
            let b = linearise(&data, &p, loss, fit_eta);
            assert!(data.geometry.borrow().eta.is_some());
            let c = linearise(&data, &p, loss, fit_eta);
            assert_eq!(b.cost.to_bits(), c.cost.to_bits());
            assert_eq!(a.cost.to_bits(), b.cost.to_bits());
            assert!(a.jtj.iter().zip(b.jtj.iter()).all(|(x, y)| x.to_bits() == y.to_bits()));
            assert!(a.jtr.iter().zip(b.jtr.iter()).all(|(x, y)| x.to_bits() == y.to_bits()));
        }
        let coarse = FitData::new(&s, &PerSample::new(&s, eps), COARSE_STRIDE, eps);
        let (w, d) = ([0.01, 0.05, 0.2], [1e-3, 1e-2, 0.1, 0.3]);
        let (a, b) = (grid_table_with::<f64x4>(&coarse, 1.5, &w, &d), grid_table(&coarse, 1.5, &w, &d));
        assert!(a
            .iter()
            .zip(&b)
            .all(|(x, y)| x.0.to_bits() == y.0.to_bits() && x.1.iter().zip(y.1.iter()).all(|(u, v)| u.to_bits() == v.to_bits())));
        eprintln!("AVX2 path taken: {}", lanes::avx2());
    }

    /// The report's values are `model_values`' numbers.
    #[test]
    fn fitted_values_are_model_values() {
        let mut s = samples();
        s.truncate(733); // not a multiple of four: the tail goes the scalar way
        let eps = log_floor(&s);
        let data = FitData::new(&s, &PerSample::new(&s, eps), 1, eps);
        let e = Effective::new(Rgb([0.25, 0.1, 0.07]), Rgb([0.18, 0.1, 0.04]), 5f64.to_radians().powi(2), 1.45, 0.06).unwrap();
        let ((a, lr), b) = (fitted_values(&e, &s, &data), model_values(&e, &s));
        assert!(a.iter().zip(&b).all(|(x, y)| (0..3).all(|c| x[c].to_bits() == y[c].to_bits())));
        // The log ratios four at a time (wide's ln, a difference of logarithms up to ~12 in size) against libm's ln of the ratio.
        for ((x, m), l) in s.iter().zip(&b).zip(&lr) {
            for c in 0..3 {
                let want = ((m[c] + eps) / (x.value[c] + eps)).ln();
                assert!((l[c] - want).abs() <= 1e-12, "{} vs {want}", l[c]);
            }
        }
        // From the geometry cached at this η, and on SSE2.
        let p = P9::from_column_slice(&[0.25, 0.1, 0.07, 0.18, 0.1, 0.04, e.eta, e.w.ln(), e.delta.ln()]);
        linearise(&data, &p, Loss::Log, true);
        let e2 = to_effective(&p);
        assert_eq!(data.geometry.borrow().eta, Some(e2.eta.to_bits()));
        let ((c, lc), (d, ld)) =
            (fitted_values(&e2, &s, &data), fitted_values_with::<f64x4>(&e2, &s, &FitData::new(&s, &PerSample::new(&s, eps), 1, eps)));
        assert!(
            lc.iter().zip(&ld).all(|(x, y)| (0..3).all(|k| x[k].to_bits() == y[k].to_bits())),
            "log ratios differ between AVX2 and SSE2"
        );
        let m = model_values(&e2, &s);
        assert!(c.iter().zip(&m).chain(d.iter().zip(&m)).all(|(x, y)| (0..3).all(|k| x[k].to_bits() == y[k].to_bits())));
    }
}
