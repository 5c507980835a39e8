//! Spectral paints: the colour parameters of the model as reflectance spectra (README "Spectral
//! paints").
//!
//! The BRDF of Eq. 1 is, per channel c,
//!
//!   f_c(wi, wo) = r_η(θd) L(w)  +  Σ_k R_k,c · f · P(β; δ_k)  +  a_eff,c · t_η / π
//!
//! (gloss, glitter of each population, shade; model.rs). Every colour parameter (a_eff,c, R_k,c)
//! enters linearly, multiplied by a colourless geometric factor that depends only on the shape
//! (η, w, δ_k) and the directions, and the gloss is colourless. So the same form holds band by
//! band with spectra a(λ), R_k(λ), and because a spectrum's renderer RGB is a linear map of it
//! (colorimetry::spectrum_rgb: ASTM E308 weights, the IEC 61966-2-1 matrix, a per-channel white
//! balance that maps a flat spectrum c to (c, c, c)), the RGB of the spectral BRDF is the BRDF of
//! the RGB paint whose colours are the RGB of the spectra:
//!
//!   rgb(f(λ)) = r_η L · rgb(1) + Σ_k f P_k · rgb(R_k) + t_η/π · rgb(a) = f_rgb,  rgb(1) = (1, 1, 1).
//!
//! That RGB paint is [`SpectralPaint::rgb`]: what the renderer, the design code and every RGB
//! reading use. A paint file carries the spectra in an optional `spectra` object, and its RGB
//! colours must be their projection ([`SpectralPaint::from_file`]).
//!
//! The projection needs non-negative RGB: a spectrum outside the Rec.709 gamut (a negative
//! channel) has no RGB paint and is refused, naming it.

use crate::colorimetry::{spectrum_rgb, wavelength_nm, Spectrum, BANDS, START_NM, STEP_NM};
use crate::error::{Error, Result};
use crate::model::{Effective, Geometry, Lobes};
use crate::rgb::Rgb;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

pub mod limits;
pub mod measure;

pub use measure::{compare, paint_readings, readings_of, write_paint_readings, Comparison, GeometryDifference, Reflector};

/// How far the RGB colours of a paint file may lie from the projection of its spectra.
pub const PROJECTION_TOL: f64 = 1e-6;

/// A paint whose colour parameters are reflectance spectra; the shape (η, w, δ_k) is shared with
/// its RGB projection `rgb`.
#[derive(Debug, Clone, PartialEq)]
pub struct SpectralPaint {
    /// The RGB projection: colours `spectrum_rgb` of the spectra (module notes).
    pub rgb: Effective,
    /// a_eff(λ), the substrate's effective albedo seen through the flake layer (Eq. 3).
    pub substrate: Spectrum,
    /// R_k(λ) per flake population, sharpest first, as in `rgb.flakes` (one entry per lobe of
    /// `rgb.flakes`; a paint without flakes has one zero spectrum).
    pub flakes: Vec<Spectrum>,
}

/// The colourless factors of Eq. 1 at one pair of directions: gloss r_η L(w), each population's
/// f·P(β; δ_k), and the shade's t_η/π.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Basis {
    pub gloss: f64,
    pub flakes: [f64; crate::flakes::MAX_LOBES],
    pub shade: f64,
}

/// [`Basis`] at a precomputed geometry (made with the paint's η) and lobe constants.
#[inline]
pub fn basis(g: &Geometry, lobes: &Lobes) -> Basis {
    let p = lobes.flake_each(g.cos_beta);
    Basis { gloss: g.r_gloss * lobes.gloss(g.cos_theta_spec), flakes: p.map(|v| g.f * v), shade: g.t_eta / PI }
}

fn gamut_rgb(s: &Spectrum, what: &str) -> Result<Rgb> {
    let c = spectrum_rgb(s);
    for (k, ch) in ["r", "g", "b"].iter().enumerate() {
        if c[k] < 0.0 {
            return Err(Error::param(
                &format!("{what}.{ch}"),
                c[k],
                "the spectrum lies outside the Rec.709 gamut (a negative RGB channel): the renderer's RGB paint cannot hold it",
            ));
        }
    }
    Ok(c)
}

/// The spectrum desaturated towards its flat mean just enough that its Rec.709 RGB has no
/// negative channel: s' = (1 − t) s + t·mean(s) with the least t ∈ [0, 1] (the RGB is linear
/// in t and a flat spectrum m has RGB (m, m, m)). Returns s' and t (0 for a spectrum in gamut).
pub fn into_gamut(s: &Spectrum) -> (Spectrum, f64) {
    let c = spectrum_rgb(s);
    let m = s.0.iter().sum::<f64>() / BANDS as f64;
    let t = (0..3).filter(|&k| c[k] < 0.0).map(|k| -c[k] / (m - c[k])).fold(0.0f64, f64::max).min(1.0);
    if t == 0.0 {
        return (*s, 0.0);
    }
    // A hair past the boundary, so that rounding leaves no channel at −1e-17.
    let t = (t * (1.0 + 1e-9)).min(1.0);
    (Spectrum(s.0.map(|v| (1.0 - t) * v + t * m)), t)
}

impl SpectralPaint {
    /// A spectral paint from its substrate spectrum, its flake populations (δ_k, R_k(λ)) and the
    /// binder's η and w. Populations with an all-zero spectrum are dropped, the rest sorted
    /// sharpest first (as [`Effective::with_populations`] sorts them). Fails on a parameter
    /// `Effective` refuses or on a spectrum outside the Rec.709 gamut.
    pub fn from_parts(substrate: Spectrum, populations: &[(f64, Spectrum)], eta: f64, w: f64) -> Result<SpectralPaint> {
        Spectrum::new(&substrate.0, "substrate")?;
        for (k, (_, s)) in populations.iter().enumerate() {
            Spectrum::new(&s.0, &format!("flakes[{k}]"))?;
        }
        let mut pops: Vec<(f64, Spectrum)> = populations.iter().copied().filter(|(_, s)| s.0.iter().any(|&v| v > 0.0)).collect();
        pops.sort_by(|a, b| a.0.total_cmp(&b.0));
        let a = gamut_rgb(&substrate, "substrate")?;
        let mut rgb_pops = Vec::with_capacity(pops.len());
        for (k, (d, s)) in pops.iter().enumerate() {
            let c = gamut_rgb(s, &format!("flakes[{k}]"))?;
            if c.max_component() <= 0.0 {
                return Err(Error::param(&format!("flakes[{k}]"), c.max_component(), "a flake spectrum with no RGB reflectance"));
            }
            rgb_pops.push((*d, c));
        }
        let rgb = Effective::with_populations(a, &rgb_pops, eta, w)?;
        let flakes = if pops.is_empty() { vec![Spectrum([0.0; BANDS])] } else { pops.iter().map(|p| p.1).collect() };
        Ok(SpectralPaint { rgb, substrate, flakes })
    }

    /// The flake populations (δ_k, R_k(λ)), sharpest first.
    pub fn populations(&self) -> Vec<(f64, Spectrum)> {
        self.rgb.populations().iter().zip(&self.flakes).map(|(p, s)| (p.0, *s)).collect()
    }

    /// The BRDF spectrum (1/sr per band) at a precomputed geometry and lobe constants of `rgb`.
    #[inline]
    pub fn spectrum_at(&self, g: &Geometry, lobes: &Lobes) -> Spectrum {
        let b = basis(g, lobes);
        let mut out = [b.gloss; BANDS];
        for (o, a) in out.iter_mut().zip(&self.substrate.0) {
            *o += a * b.shade;
        }
        for (s, fp) in self.flakes.iter().zip(b.flakes) {
            for (o, r) in out.iter_mut().zip(&s.0) {
                *o += r * fp;
            }
        }
        Spectrum(out)
    }

    /// BRDF spectrum (1/sr) at `wi` (towards the light) and `wo` (towards the viewer); zero when
    /// either is at or below the horizon (as [`Effective::eval`]).
    pub fn eval_spectrum(&self, wi: [f64; 3], wo: [f64; 3]) -> Spectrum {
        if wi[2] <= 0.0 || wo[2] <= 0.0 {
            return Spectrum([0.0; BANDS]);
        }
        self.spectrum_at(&Geometry::new(wi, wo, self.rgb.eta), &self.rgb.lobes())
    }

    /// The spectra as the paint file writes them.
    pub fn spectra(&self) -> Spectra {
        Spectra {
            start_nm: START_NM,
            step_nm: STEP_NM,
            substrate: self.substrate.0.to_vec(),
            flakes: self.flakes.iter().map(|s| s.0.to_vec()).collect(),
        }
    }

    /// The spectral paint of a paint file's effective parameters and `spectra` object: checks the
    /// wavelength grid, every band (finite, ≥ 0), one spectrum per flake population, and that the
    /// file's RGB colours are the spectra's projection within [`PROJECTION_TOL`]; an error names
    /// the field.
    pub fn from_file(effective: &Effective, spectra: &Spectra) -> Result<SpectralPaint> {
        if spectra.start_nm != START_NM || spectra.step_nm != STEP_NM {
            return Err(Error::param(
                "spectra.start_nm",
                spectra.start_nm as f64,
                format!(
                    "spectra start at {} nm in {} nm steps; a paint's spectra are {START_NM}–700 nm in {STEP_NM} nm steps",
                    spectra.start_nm, spectra.step_nm
                ),
            ));
        }
        let substrate = Spectrum::new(&spectra.substrate, "spectra.substrate")?;
        let pops = effective.populations();
        if spectra.flakes.len() != pops.len() {
            return Err(Error::param(
                "spectra.flakes",
                spectra.flakes.len() as f64,
                format!("{} flake spectra for {} flake populations", spectra.flakes.len(), pops.len()),
            ));
        }
        let mut flakes = Vec::with_capacity(pops.len());
        for (k, v) in spectra.flakes.iter().enumerate() {
            flakes.push(Spectrum::new(v, &format!("spectra.flakes[{k}]"))?);
        }
        let disagree = |field: &str, c: usize, want: f64, got: f64| {
            Error::param(
                &format!("{field}.{}", ["r", "g", "b"][c]),
                got,
                format!(
                    "differs from the RGB of its spectrum ({}) by {:.3e} > {PROJECTION_TOL:e}: the colours must be the spectra's projection",
                    crate::error::short_num(want),
                    (got - want).abs()
                ),
            )
        };
        let a = spectrum_rgb(&substrate);
        for c in 0..3 {
            if (a[c] - effective.a_eff[c]).abs() > PROJECTION_TOL {
                return Err(disagree("effective.a_eff", c, a[c], effective.a_eff[c]));
            }
        }
        for (k, ((_, r), s)) in pops.iter().zip(&flakes).enumerate() {
            let p = spectrum_rgb(s);
            for c in 0..3 {
                if (p[c] - r[c]).abs() > PROJECTION_TOL {
                    return Err(disagree(&format!("effective.flakes[{k}] (share × r_eff)"), c, p[c], r[c]));
                }
            }
        }
        Ok(SpectralPaint { rgb: *effective, substrate, flakes })
    }
}

/// The `spectra` object of a paint file: a_eff(λ) and each population's R_k(λ) at
/// `start_nm`, `start_nm + step_nm`, … (400–700 nm, 10 nm).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spectra {
    pub start_nm: u32,
    pub step_nm: u32,
    pub substrate: Vec<f64>,
    pub flakes: Vec<Vec<f64>>,
}

/// Wavelengths of the bands, nm (for messages and tables).
pub fn wavelengths() -> [u32; BANDS] {
    std::array::from_fn(wavelength_nm)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::SplitMix64;

    /// A smooth random spectrum in [lo, hi]: a mean plus two random sinusoids over the range.
    pub(crate) fn smooth(rng: &mut SplitMix64, lo: f64, hi: f64) -> Spectrum {
        let (m, a1, a2, p1, p2) =
            (rng.range(0.3, 0.7), rng.range(-0.3, 0.3), rng.range(-0.15, 0.15), rng.range(0.0, 6.3), rng.range(0.0, 6.3));
        Spectrum(std::array::from_fn(|k| {
            let x = k as f64 / (BANDS - 1) as f64;
            let v = m + a1 * (PI * x + p1).sin() + a2 * (2.0 * PI * x + p2).sin();
            lo + (hi - lo) * v.clamp(0.0, 1.0)
        }))
    }

    fn random_paint(rng: &mut SplitMix64) -> SpectralPaint {
        loop {
            let n = 1 + (rng.next_u64() % 3) as usize;
            let pops: Vec<(f64, Spectrum)> =
                (0..n).map(|_| (rng.range(1.0, 20.0).to_radians().powi(2), smooth(rng, 0.0, 0.3 / n as f64))).collect();
            if let Ok(p) = SpectralPaint::from_parts(smooth(rng, 0.01, 0.8), &pops, rng.range(1.4, 1.6), rng.range(0.005, 0.2)) {
                return p;
            }
        }
    }

    fn direction(rng: &mut SplitMix64) -> [f64; 3] {
        let (z, phi) = (rng.range(0.02, 1.0), rng.range(0.0, 2.0 * PI));
        let s = (1.0 - z * z).sqrt();
        [s * phi.cos(), s * phi.sin(), z]
    }

    #[test]
    fn the_rgb_of_the_spectral_brdf_is_the_rgb_paint() {
        let mut rng = SplitMix64(41);
        let mut checked = 0;
        for _ in 0..50 {
            let p = random_paint(&mut rng);
            assert_eq!(p.flakes.len(), p.rgb.flakes.len());
            for _ in 0..200 {
                let (wi, wo) = (direction(&mut rng), direction(&mut rng));
                let want = p.rgb.eval(wi, wo);
                let got = spectrum_rgb(&p.eval_spectrum(wi, wo));
                for c in 0..3 {
                    assert!((got[c] - want[c]).abs() <= 1e-12 * (1.0 + want[c].abs()), "{c}: {got:?} vs {want:?} at {wi:?} {wo:?}");
                }
                checked += 1;
            }
        }
        assert_eq!(checked, 10_000);
    }

    #[test]
    fn the_spectral_brdf_is_the_model_band_by_band() {
        // Band k of the spectral BRDF is the RGB model with grey colours a(λ_k), R_k(λ_k): an
        // expectation computed by Effective::eval, not by the spectral code.
        let mut rng = SplitMix64(5);
        let p = random_paint(&mut rng);
        let (wi, wo) = (direction(&mut rng), direction(&mut rng));
        let s = p.eval_spectrum(wi, wo);
        for k in [0, 12, 30] {
            let pops: Vec<(f64, Rgb)> = p.populations().iter().map(|(d, r)| (*d, Rgb::splat(r.0[k]))).collect();
            let grey = Effective::with_populations(Rgb::splat(p.substrate.0[k]), &pops, p.rgb.eta, p.rgb.w).unwrap();
            let want = grey.eval(wi, wo)[0];
            assert!((s.0[k] - want).abs() <= 1e-12 * (1.0 + want), "band {k}: {} vs {want}", s.0[k]);
        }
        assert_eq!(p.eval_spectrum([0.0, 0.0, -1.0], wo), Spectrum([0.0; BANDS]));
    }

    #[test]
    fn the_file_form_round_trips_and_refuses_what_disagrees() {
        let mut rng = SplitMix64(7);
        let p = random_paint(&mut rng);
        let back = SpectralPaint::from_file(&p.rgb, &p.spectra()).unwrap();
        assert_eq!(back, p);
        let mut s = p.spectra();
        s.substrate[5] += 0.01;
        let e = SpectralPaint::from_file(&p.rgb, &s).unwrap_err().to_string();
        assert!(e.contains("effective.a_eff.") && e.contains("projection"), "{e}");
        let mut s = p.spectra();
        s.flakes.push(vec![0.1; BANDS]);
        assert!(SpectralPaint::from_file(&p.rgb, &s).unwrap_err().to_string().contains("flake spectra for"));
        let mut s = p.spectra();
        s.substrate.pop();
        assert!(SpectralPaint::from_file(&p.rgb, &s).unwrap_err().to_string().contains("31 bands"));
        let mut s = p.spectra();
        s.flakes[0][3] = f64::NAN;
        assert!(SpectralPaint::from_file(&p.rgb, &s).unwrap_err().to_string().contains("spectra.flakes[0][430 nm]"));
        let mut s = p.spectra();
        s.step_nm = 5;
        assert!(SpectralPaint::from_file(&p.rgb, &s).unwrap_err().to_string().contains("10 nm steps"));
    }

    #[test]
    fn out_of_gamut_and_empty_flakes() {
        // A narrow-band cyan: negative red in Rec.709.
        let mut cyan = [0.0; BANDS];
        cyan[9] = 1.0; // 490 nm
        let e = SpectralPaint::from_parts(Spectrum(cyan), &[], 1.5, 0.05).unwrap_err().to_string();
        assert!(e.contains("substrate.r") && e.contains("gamut"), "{e}");
        let p = SpectralPaint::from_parts(Spectrum([0.2; BANDS]), &[(0.01, Spectrum([0.0; BANDS]))], 1.5, 0.05).unwrap();
        assert_eq!(p.flakes.len(), 1);
        assert_eq!(p.rgb.r_eff, Rgb::ZERO);
        let (inside, t) = into_gamut(&Spectrum(cyan));
        let c = spectrum_rgb(&inside);
        assert!(t > 0.0 && t < 1.0 && c.min_component() >= 0.0 && c.min_component() < 1e-9, "{t} {c:?}");
        assert_eq!(into_gamut(&Spectrum([0.3; BANDS])), (Spectrum([0.3; BANDS]), 0.0));
    }
}
