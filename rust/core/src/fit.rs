//! The inverse problem: effective paint parameters from a measured BRDF ([Ershov2004] Sect. 6).
//!
//! The options, the report and what every routine shares (the checks of the input, the log
//! floor, the errors per incidence); the routines:
//! - [`closed_form`]: the paper's method (Problems 1 and 2, Eqs. 7–13) for a given η on data
//!   without gloss, with the basis following the lobe (README "The fit", the trap);
//! - [`mixture`]: what users get by default: η within the binder limits, w, a_eff and the flake
//!   populations, from no initial guess, deterministically;
//! - [`single`]: the paper's one flake lobe (nine parameters), `FlakeModel::Single`.
//!
//! Every fit minimises the loss of its options (by default the squared error of log values,
//! ln(m + ε) − ln(y + ε), which weighs the tail of a BRDF (1e-3 /sr) like its peak (10 /sr)), and
//! a parameter the data do not determine is an error or is dropped, never a guess.

use crate::error::{Error, Result};
use crate::measurement::Sample;
use crate::model::Effective;
use crate::rgb::Rgb;
use serde::{Deserialize, Serialize};

pub mod closed_form;
#[macro_use]
pub(crate) mod lanes;
pub mod mixture;
pub(crate) mod nnls;
mod packed;
pub mod single;

/// Which error the default fit minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Loss {
    /// Σ (ln(m + ε) − ln(y + ε))²: respects the BRDF's dynamic range (default).
    Log,
    /// Σ (m − y)²: the paper's Eq. 8; dominated by the specular peak.
    Linear,
}

/// The shape of the flake distribution a fit looks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlakeModel {
    /// Up to [`mixture::MAX_POPULATIONS`] exponential lobes, as many as the data support (default).
    Populations,
    /// The paper's one Gaussian lobe.
    Single,
}

#[derive(Debug, Clone, Copy)]
pub struct FitOptions {
    pub loss: Loss,
    /// Fix η instead of fitting it (the paper postulates 1.45).
    pub fixed_eta: Option<f64>,
    /// Where η is searched: the binder limits 1.40–1.60 by default.
    pub eta_range: (f64, f64),
    pub flakes: FlakeModel,
}

/// The refractive indices of clear-coat binders (the design's manufacturing limit of η).
pub const BINDER_ETA: (f64, f64) = (1.40, 1.60);

impl FitOptions {
    /// η's bounds: the fixed value, or the search range.
    pub fn eta_bounds(&self) -> (f64, f64) {
        self.fixed_eta.map_or(self.eta_range, |e| (e, e))
    }
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions { loss: Loss::Log, fixed_eta: None, eta_range: BINDER_ETA, flakes: FlakeModel::Populations }
    }
}

/// One fitted flake population.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PopulationFit {
    /// √δ_k in degrees, and its standard error.
    pub spread_deg: f64,
    pub spread_deg_se: f64,
    /// R_k,c, and its standard errors.
    pub r_eff: Rgb,
    pub r_eff_se: Rgb,
}

/// Error of the fit over one group of samples (one incidence angle).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroupError {
    /// Incidence angle (degrees) the group stands for.
    pub incidence_deg: f64,
    pub samples: usize,
    pub rel_rms: f64,
    pub log_rms: f64,
}

/// One-sigma standard errors of the fitted parameters (Gauss–Newton covariance in the loss's
/// residual space, scaled by the residual variance).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StdErrors {
    pub a_eff: Rgb,
    pub r_eff: Rgb,
    pub delta: f64,
    pub eta: f64,
    pub w: f64,
    /// Of the glitter spread √δ, in degrees.
    pub glitter_spread_deg: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    pub samples: usize,
    pub loss: Loss,
    /// sqrt(Σ (m − y)² / Σ y²) over all channels: relative RMS error in linear space.
    pub rel_rms: f64,
    /// sqrt(mean (ln(m + ε) − ln(y + ε))²): RMS error of the logarithm (≈ relative error per sample).
    pub log_rms: f64,
    /// ε of the log metric, 1/sr.
    pub log_floor: f64,
    pub per_geometry: Vec<GroupError>,
    pub std_errors: StdErrors,
    pub iterations: usize,
    /// Parameters the data leave free (they have no effect on the fitted BRDF), with a reason.
    pub unidentified: Vec<String>,
    pub warnings: Vec<String>,
    /// The flake populations found (empty for the single-lobe fit and `flakelab.paint/1` files).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub populations: Vec<PopulationFit>,
}

/// The fit's RMS log error in a word, with the thresholds of README "The fit": a measurement's
/// own repeatability is about 5 % (log error 0.05), so below 0.10 the model is within a few
/// times the noise ("excellent"); below 0.25 a designer sees no difference in the views ("good");
/// below 0.45 (the worst published paints of the table) some angles show it ("fair"); above, the
/// model does not describe the paint ("poor").
pub fn judgement(log_rms: f64) -> &'static str {
    match log_rms {
        e if e < 0.10 => "excellent",
        e if e < 0.25 => "good",
        e if e < 0.45 => "fair",
        _ => "poor",
    }
}

impl FitReport {
    /// The judgement of the whole fit and the incidence (degrees) where it is worst.
    pub fn quality(&self) -> (&'static str, Option<f64>) {
        let worst = self.per_geometry.iter().max_by(|a, b| a.log_rms.total_cmp(&b.log_rms)).map(|g| g.incidence_deg);
        (judgement(self.log_rms), worst)
    }
}

#[derive(Debug, Clone)]
pub struct FitResult {
    pub effective: Effective,
    pub report: FitReport,
}

/// η's search range of the fit before it knew of flake populations, where η bought part of the
/// flake lobe's shape: kept to compare with (the published-paints benchmark), never a default.
pub const SHAPE_ETA: (f64, f64) = (1.2, 2.2);
/// Nearest sample to the mirror direction needed to see the gloss peak at all.
const MAX_SPECULAR_GAP_DEG: f64 = 8.0;

/// The floor ε of the log loss: 1e-6 of the largest measured value (a measured paint spans about
/// four orders of magnitude, so ε sits two orders below its darkest tail), at least 1e-9 /sr.
fn log_floor(samples: &[Sample]) -> f64 {
    let max = samples.iter().map(|s| s.value.max_component()).fold(0.0, f64::max);
    (1e-6 * max).max(1e-9)
}

/// The default fit (see the module documentation).
pub fn fit(samples: &[Sample], opts: FitOptions) -> Result<FitResult> {
    if samples.len() < 12 {
        return Err(Error::Unidentifiable {
            parameter: "the paint".into(),
            reason: format!("{} samples; at least 12 are needed for 9 parameters", samples.len()),
        });
    }
    if let Some(eta) = opts.fixed_eta {
        crate::error::check_range("eta", eta, 1.0, 3.0, true, false)?;
    }
    check_specular_coverage(samples)?;
    if opts.flakes == FlakeModel::Populations {
        return mixture::fit(samples, opts);
    }
    single::fit(samples, opts)
}

fn check_specular_coverage(samples: &[Sample]) -> Result<()> {
    // The arc cosine decreases: the closest sample has the largest cosine, and one arc cosine
    // decides (the error below names the sample).
    let mirror_cos = |s: &Sample| (-s.wi[0] * s.wo[0] - s.wi[1] * s.wo[1] + s.wi[2] * s.wo[2]).clamp(-1.0, 1.0);
    let c_max = samples.iter().map(mirror_cos).fold(f64::NEG_INFINITY, |m, c| if c > m { c } else { m });
    if c_max >= -1.0 && c_max.acos().to_degrees() <= MAX_SPECULAR_GAP_DEG {
        return Ok(());
    }
    let (gap, at) = samples
        .iter()
        .map(|s| {
            let c = -s.wi[0] * s.wo[0] - s.wi[1] * s.wo[1] + s.wi[2] * s.wo[2];
            (c.clamp(-1.0, 1.0).acos().to_degrees(), s.origin)
        })
        .fold((f64::INFINITY, 0), |a, b| if b.0 < a.0 { b } else { a });
    if gap > MAX_SPECULAR_GAP_DEG {
        return Err(Error::Unidentifiable {
            parameter: "the gloss (w and eta)".into(),
            reason: format!(
                "no sample within {MAX_SPECULAR_GAP_DEG}° of the mirror direction (the closest is {gap:.1}° away, sample {at}); \
                 the specular peak is not measured"
            ),
        });
    }
    Ok(())
}

/// The errors per incidence angle from each sample's error terms: the distinct angles when there
/// are few, else 10° bands.
fn per_geometry(samples: &[Sample], terms: &[[[f64; 3]; 3]]) -> Vec<GroupError> {
    // Group by incidence angle: the distinct angles when there are few, else 10° bands.
    // (Neighbouring samples mostly share their incidence: its arc cosine is taken once per run.)
    let mut last: Option<(f64, f64)> = None;
    let incidence: Vec<f64> = samples
        .iter()
        .map(|s| match last {
            Some((z, d)) if z.to_bits() == s.wi[2].to_bits() => d,
            _ => {
                let d = (s.incidence_deg() * 10.0).round() / 10.0;
                last = Some((s.wi[2], d));
                d
            }
        })
        .collect();
    // (Runs of equal values dropped before sorting: the same distinct values, fewer to sort.)
    let mut angles = incidence.clone();
    angles.dedup();
    angles.sort_by(f64::total_cmp);
    angles.dedup();
    let few = angles.len() <= 24;
    // The group a sample's incidence falls in: itself when there are few, else the centre of its
    // 10° band (incidences round to at most 90.0, which belongs to the last band).
    let key_of = |deg: f64| if few { deg } else { (deg.min(89.99) / 10.0).floor() * 10.0 + 5.0 };
    let mut keys: Vec<f64> = angles.iter().map(|&d| key_of(d)).collect();
    keys.sort_by(f64::total_cmp);
    keys.dedup();
    let group_of = |deg: f64| keys.iter().position(|&k| k == key_of(deg)).unwrap_or(0);
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); keys.len()];
    for (i, &d) in incidence.iter().enumerate() {
        members[group_of(d)].push(i);
    }
    keys.iter()
        .zip(&members)
        .map(|(&k, idx)| {
            let (r, l) = sum_errors(idx.iter().map(|&i| terms[i]));
            GroupError { incidence_deg: k, samples: idx.len(), rel_rms: r, log_rms: l }
        })
        .collect()
}

/// The model's values at the samples' directions (batch evaluation).
pub fn model_values(eff: &Effective, samples: &[Sample]) -> Vec<Rgb> {
    let wi: Vec<[f64; 3]> = samples.iter().map(|s| s.wi).collect();
    let wo: Vec<[f64; 3]> = samples.iter().map(|s| s.wo).collect();
    let mut out = vec![Rgb::ZERO; samples.len()];
    eff.eval_batch(&wi, &wo, &mut out);
    out
}

/// Per channel: ln((m + ε)/(y + ε)), one by one.
#[inline]
fn log_ratio(s: &Sample, m: &Rgb, eps: f64) -> [f64; 3] {
    [0, 1, 2].map(|c| ((m[c] + eps) / (s.value[c] + eps)).ln())
}

/// Per channel: (m − y)², y², ln((m + ε)/(y + ε))², the terms [`errors`] adds up (the
/// logarithm's ratio given).
#[inline]
fn error_terms(s: &Sample, m: &Rgb, ln_ratio: &[f64; 3]) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|c| {
        let y = s.value[c];
        [(m[c] - y).powi(2), y * y, ln_ratio[c] * ln_ratio[c]]
    })
}

/// [`errors`] from the terms of [`error_terms`].
fn sum_errors(terms: impl Iterator<Item = [[f64; 3]; 3]>) -> (f64, f64) {
    let (mut se, mut sy, mut sl, mut n) = (0.0, 0.0, 0.0, 0usize);
    for t in terms {
        for [e, y, l] in t {
            se += e;
            sy += y;
            sl += l;
            n += 1;
        }
    }
    ((se / sy.max(1e-300)).sqrt(), (sl / n.max(1) as f64).sqrt())
}

/// (relative RMS in linear space, RMS of log values) over channels of the given pairs.
pub fn errors<'a>(pairs: impl Iterator<Item = (&'a Sample, &'a Rgb)>, eps: f64) -> (f64, f64) {
    sum_errors(pairs.map(|(s, m)| error_terms(s, m, &log_ratio(s, m, eps))))
}

#[cfg(test)]
mod judgement_tests {
    #[test]
    fn the_words_follow_the_thresholds() {
        let words: Vec<_> = [0.0, 0.099, 0.10, 0.249, 0.25, 0.449, 0.45, 2.0, f64::NAN].iter().map(|&e| super::judgement(e)).collect();
        assert_eq!(words, ["excellent", "excellent", "good", "good", "fair", "fair", "poor", "poor", "poor"]);
    }
}
