//! A spectral paint inside the manufacturing limits (design::LIMITS), band by band.
//!
//! The composition of a spectral paint is the RGB one's with spectra: one flake layer (kind, D,
//! ⟨S⟩, h: colourless), and per band a substrate albedo a(λ) and a flake reflectance r(λ) from
//! a_eff(λ) and the total R(λ) = Σ_k R_k(λ) by Eq. 5 (composition.rs, both kinds of flakes). The
//! limits are a box in these numbers, so the nearest paint inside them clamps each band on its
//! own; the effective spectra follow by Eq. 3 and each population keeps its share of R(λ) at
//! every band.

use super::SpectralPaint;
use crate::colorimetry::{wavelength_nm, Spectrum, BANDS};
use crate::composition::{effective_albedo, layer, substrate_albedo, FlakeKind, FlakeLoading};
use crate::design::{Binding, LIMITS};
use crate::error::Result;
use crate::fresnel::average_fresnel_internal;

const ETA: usize = 0;
const W: usize = 1;
const DELTA: usize = 2;
const A: usize = 3;
const R: usize = 4;
const D: usize = 5;

/// µm³ per mm³ (D per mm³, ⟨S⟩h in µm³).
const UM3_PER_MM3: f64 = 1e9;

/// The per-band composition of a spectral paint (module notes), with the default flake loading
/// ([`FlakeLoading::DEFAULT_SHAPE`]: the brightest band's flakes reflect 0.9).
#[derive(Debug, Clone, PartialEq)]
pub struct SpectralComposition {
    pub flake_kind: FlakeKind,
    /// D⟨S⟩h.
    pub dsh: f64,
    pub substrate_albedo: Spectrum,
    pub flake_reflectance: Spectrum,
}

impl SpectralComposition {
    /// Flakes per mm³ of the default flake size and layer.
    pub fn flake_density(&self) -> f64 {
        let l = FlakeLoading::DEFAULT_SHAPE;
        self.dsh * UM3_PER_MM3 / (l.flake_area * l.thickness)
    }
}

fn total_flakes(p: &SpectralPaint) -> [f64; BANDS] {
    let mut r = [0.0; BANDS];
    for s in &p.flakes {
        for (o, v) in r.iter_mut().zip(&s.0) {
            *o += v;
        }
    }
    r
}

/// The composition of `p` with flakes of `kind` (Eq. 5 per band), or None where no a ≤ 1,
/// r ≤ 1 gives it. Unclamped: values outside the limits are kept.
pub fn composition(p: &SpectralPaint, kind: FlakeKind) -> Option<SpectralComposition> {
    let r_tot = total_flakes(p);
    let peak = r_tot.iter().fold(0.0f64, |m, &v| m.max(v));
    let loading = FlakeLoading::DEFAULT_SHAPE;
    let dsh = match kind {
        FlakeKind::Translucent if peak >= 0.5 => return None,
        FlakeKind::Translucent => -0.5 * (-2.0 * peak).ln_1p() / loading.peak_reflectance,
        FlakeKind::Opaque if peak >= 1.0 => return None,
        FlakeKind::Opaque => -(-(peak / loading.peak_reflectance).min(0.99)).ln_1p(),
    };
    let (eta2, f) = (p.rgb.eta * p.rgb.eta, average_fresnel_internal(p.rgb.eta));
    let mut a = [0.0; BANDS];
    let mut r = [0.0; BANDS];
    for k in 0..BANDS {
        r[k] = match kind {
            _ if r_tot[k] == 0.0 || dsh == 0.0 => 0.0,
            FlakeKind::Translucent => -0.5 * (-2.0 * r_tot[k]).ln_1p() / dsh,
            FlakeKind::Opaque => r_tot[k] / -(-dsh).exp_m1(),
        };
        a[k] = substrate_albedo(p.substrate.0[k], &layer(kind, r[k], dsh), eta2, f);
        if !(a[k] <= 1.0 && r[k] <= 1.0) {
            return None;
        }
    }
    Some(SpectralComposition { flake_kind: kind, dsh, substrate_albedo: Spectrum(a), flake_reflectance: Spectrum(r) })
}

fn crossed(parameter: String, k: usize, v: f64) -> Option<Binding> {
    let lim = &LIMITS[k];
    let tol = 1e-12 * (1.0 + lim.hi.abs());
    if v < lim.lo - tol {
        Some(Binding { parameter, side: "lower", limit: lim.lo, needed: v })
    } else if v > lim.hi + tol {
        Some(Binding { parameter, side: "upper", limit: lim.hi, needed: v })
    } else {
        None
    }
}

/// The nearest paint inside the manufacturing limits (module notes): translucent flakes where
/// they can hold the paint, else opaque ones; every crossed limit is returned (per band as
/// `substrate_albedo.550nm`). The shape (η, w, δ_k) is clamped as the design code clamps it.
pub fn project(p: &SpectralPaint) -> Result<(SpectralPaint, SpectralComposition, Vec<Binding>)> {
    let c = composition(p, FlakeKind::Translucent).or_else(|| composition(p, FlakeKind::Opaque)).ok_or_else(|| {
        crate::Error::param("substrate", f64::NAN, "no substrate albedo ≤ 1 and flake reflectance ≤ 1 give these spectra (Eq. 5)")
    })?;
    let mut bind = Vec::new();
    let mut push = |b: Option<Binding>| bind.extend(b);
    let e = &p.rgb;
    push(crossed("eta".into(), ETA, e.eta));
    push(crossed("w".into(), W, e.w));
    let pops = p.populations();
    for (k, (d, _)) in pops.iter().enumerate() {
        push(crossed(if pops.len() == 1 { "delta".into() } else { format!("flakes[{k}].delta") }, DELTA, *d));
    }
    let density = c.flake_density();
    push(crossed("flake_density".into(), D, density));
    for k in 0..BANDS {
        push(crossed(format!("substrate_albedo.{}nm", wavelength_nm(k)), A, c.substrate_albedo.0[k]));
        push(crossed(format!("flake_reflectance.{}nm", wavelength_nm(k)), R, c.flake_reflectance.0[k]));
    }
    if bind.is_empty() {
        return Ok((p.clone(), c, bind));
    }
    let cl = |k: usize, x: f64| x.clamp(LIMITS[k].lo, LIMITS[k].hi);
    let (eta, w) = (cl(ETA, e.eta), cl(W, e.w));
    let dsh = c.dsh * cl(D, density) / density.max(f64::MIN_POSITIVE);
    let (inv_eta2, f) = (1.0 / (eta * eta), average_fresnel_internal(eta));
    let r_old = total_flakes(p);
    let mut sub = [0.0; BANDS];
    let mut a = [0.0; BANDS];
    let mut r = [0.0; BANDS];
    let mut scale = [0.0; BANDS];
    for k in 0..BANDS {
        a[k] = cl(A, c.substrate_albedo.0[k]);
        r[k] = cl(R, c.flake_reflectance.0[k]);
        let l = layer(c.flake_kind, r[k], dsh);
        sub[k] = effective_albedo(a[k], &l, inv_eta2, f);
        scale[k] = if r_old[k] > 0.0 { l.r_eff / r_old[k] } else { 0.0 };
    }
    let new_pops: Vec<(f64, Spectrum)> =
        pops.iter().map(|(d, s)| (cl(DELTA, *d), Spectrum(std::array::from_fn(|k| s.0[k] * scale[k])))).collect();
    let q = SpectralPaint::from_parts(Spectrum(sub), &new_pops, eta, w)?;
    let comp = SpectralComposition { flake_kind: c.flake_kind, dsh, substrate_albedo: Spectrum(a), flake_reflectance: Spectrum(r) };
    Ok((q, comp, bind))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paint(sub: f64, flake: f64) -> SpectralPaint {
        SpectralPaint::from_parts(Spectrum([sub; BANDS]), &[(0.01, Spectrum([flake; BANDS]))], 1.5, 0.03).unwrap()
    }

    #[test]
    fn a_grey_paint_has_the_rgb_composition_in_every_band() {
        // Independent expectation: the RGB composition of the same grey paint (composition.rs).
        let p = paint(0.2, 0.15);
        let c = composition(&p, FlakeKind::Translucent).unwrap();
        let rgb = crate::Composition::from_effective(&p.rgb, FlakeLoading::DEFAULT_SHAPE, FlakeKind::Translucent).unwrap();
        for k in 0..BANDS {
            assert!((c.substrate_albedo.0[k] - rgb.substrate_albedo[0]).abs() < 1e-12);
            assert!((c.flake_reflectance.0[k] - rgb.flake_reflectance[0]).abs() < 1e-12);
        }
        assert!((c.flake_density() - rgb.flake_density).abs() < 1e-6 * rgb.flake_density);
        let (q, _, bind) = project(&p).unwrap();
        assert!(bind.is_empty() && q == p, "{bind:?}");
    }

    #[test]
    fn a_too_dark_band_is_clamped_and_named() {
        let mut s = [0.2; BANDS];
        s[3] = 1e-5; // 430 nm: darker than carbon black
        let p = SpectralPaint::from_parts(Spectrum(s), &[(0.01, Spectrum([0.15; BANDS]))], 1.5, 0.03).unwrap();
        let (q, c, bind) = project(&p).unwrap();
        assert_eq!(bind.len(), 1, "{bind:?}");
        assert_eq!(bind[0].parameter, "substrate_albedo.430nm");
        assert!((c.substrate_albedo.0[3] - 0.005).abs() < 1e-15);
        assert!(q.substrate.0[3] > p.substrate.0[3] && (q.substrate.0[4] - p.substrate.0[4]).abs() < 1e-12);
        let (_, _, again) = project(&q).unwrap();
        assert!(again.is_empty(), "{again:?}");
    }
}
