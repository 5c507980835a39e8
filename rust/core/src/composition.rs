//! Paint composition ↔ effective parameters ([Ershov2004] Eqs. 3–5).
//!
//! | paper | code | unit |
//! |---|---|---|
//! | a | `substrate_albedo` | RGB, [0, 1] |
//! | r (t = 1 − r) | `flake_reflectance` | RGB, [0, 1] |
//! | D | `flake_density` | flakes per mm³ |
//! | ⟨S⟩ | `flake_area` | µm² (mean area of one flake) |
//! | h | `thickness` | µm (binder layer) |
//! | τh = D⟨S⟩hr | `tau_h` | dimensionless optical thickness, per channel |
//!
//! The BRDF fixes only τh per channel (Eq. 5), so a fitted paint is a family; D, ⟨S⟩ and h
//! separately are chosen by the sparkle attributes. [`FlakeLoading::DEFAULT_SHAPE`] is the
//! choice made when nothing else is known.

use crate::error::{check_range, Error, Result};
use crate::fresnel::average_fresnel_internal;
use crate::model::Effective;
use crate::rgb::Rgb;
use serde::{Deserialize, Serialize};

/// µm³ per mm³: D is given per mm³, ⟨S⟩ h in µm³.
const UM3_PER_MM3: f64 = 1e9;

/// The thirteen composition numbers of a two-layer paint (paper Table 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Composition {
    pub eta: f64,
    pub w: f64,
    pub delta: f64,
    pub substrate_albedo: Rgb,
    pub flake_reflectance: Rgb,
    pub flake_density: f64,
    pub flake_area: f64,
    pub thickness: f64,
}

/// How many flakes, how large, in how thick a layer: the part of the composition the BRDF does
/// not fix (only the product D⟨S⟩h r is fixed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlakeLoading {
    pub flake_area: f64,
    pub thickness: f64,
    /// Reflectance of the flakes' brightest channel; D follows from it.
    pub peak_reflectance: f64,
}

impl FlakeLoading {
    /// Aluminium-like flakes of 16 µm diameter (⟨S⟩ = π·8² µm²) with a peak reflectance of 0.9,
    /// in a 15 µm base coat: the middle of the ranges the appearance limits document.
    pub const DEFAULT_SHAPE: FlakeLoading = FlakeLoading {
        flake_area: std::f64::consts::PI * 64.0,
        thickness: 15.0,
        peak_reflectance: 0.9,
    };
}

impl Composition {
    /// Validates every parameter (η, w, δ as in [`Effective::new`]; a, r in [0, 1]; D ≥ 0;
    /// ⟨S⟩ and h > 0).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        eta: f64, w: f64, delta: f64, substrate_albedo: Rgb, flake_reflectance: Rgb,
        flake_density: f64, flake_area: f64, thickness: f64,
    ) -> Result<Self> {
        // η, w, δ are validated with the effective parameters.
        Effective::new(Rgb::ZERO, Rgb::ZERO, delta, eta, w)?;
        for c in 0..3 {
            check_range(&format!("substrate_albedo.{}", "rgb".as_bytes()[c] as char), substrate_albedo[c], 0.0, 1.0, false, false)?;
            check_range(&format!("flake_reflectance.{}", "rgb".as_bytes()[c] as char), flake_reflectance[c], 0.0, 1.0, false, false)?;
        }
        check_range("flake_density", flake_density, 0.0, 1e12, false, false)?;
        check_range("flake_area", flake_area, 0.0, 1e6, true, false)?;
        check_range("thickness", thickness, 0.0, 1e4, true, false)?;
        Ok(Composition { eta, w, delta, substrate_albedo, flake_reflectance, flake_density, flake_area, thickness })
    }

    /// Optical thickness τh = D⟨S⟩h r per channel (Eq. 3 with t = 1 − r, Sect. 6.1).
    pub fn tau_h(&self) -> Rgb {
        let dsh = self.flake_density * self.flake_area * self.thickness / UM3_PER_MM3;
        self.flake_reflectance * dsh
    }

    /// Surface density of flakes D·h, per mm² (the paper's "density of sparkles", Sect. 6.1).
    pub fn flakes_per_mm2(&self) -> f64 {
        self.flake_density * self.thickness * 1e-3
    }

    /// Composition → effective parameters, Eq. 3.
    pub fn effective(&self) -> Effective {
        let f = average_fresnel_internal(self.eta);
        let inv_eta2 = 1.0 / (self.eta * self.eta);
        let tau_h = self.tau_h();
        let mut a_eff = Rgb::ZERO;
        let mut r_eff = Rgb::ZERO;
        for c in 0..3 {
            let e = (-2.0 * tau_h[c]).exp();
            // R_eff = (1 − e^{−2τh})/(2τh) · D⟨S⟩hr = (1 − e^{−2τh})/2 for translucent flakes.
            r_eff[c] = -0.5 * (-2.0 * tau_h[c]).exp_m1();
            let a = self.substrate_albedo[c];
            a_eff[c] = a * inv_eta2 * e / (1.0 - 0.5 * a * (1.0 + e * (2.0 * f - 1.0)));
        }
        Effective { a_eff, r_eff, delta: self.delta, eta: self.eta, w: self.w }
    }

    /// Effective parameters → composition, Eq. 5, with the flake loading chosen by `loading`.
    /// Fails, naming the channel, where no physical substrate (a ≤ 1) gives the requested a_eff.
    pub fn from_effective(eff: &Effective, loading: FlakeLoading) -> Result<Composition> {
        let tau_h = tau_h_of(eff)?;
        let peak = tau_h.max_component();
        // Choose D so that the brightest channel's flake reflectance is `peak_reflectance`.
        let density = if peak > 0.0 {
            peak * UM3_PER_MM3 / (loading.flake_area * loading.thickness * loading.peak_reflectance)
        } else {
            0.0
        };
        Self::from_effective_with(eff, density, loading.flake_area, loading.thickness)
    }

    /// Effective parameters → composition, Eq. 5, for given D, ⟨S⟩, h (the inverse of
    /// [`Composition::effective`] for a composition with these three numbers).
    pub fn from_effective_with(eff: &Effective, flake_density: f64, flake_area: f64, thickness: f64) -> Result<Composition> {
        let tau_h = tau_h_of(eff)?;
        let f = average_fresnel_internal(eff.eta);
        let eta2 = eff.eta * eff.eta;
        let dsh = flake_density * flake_area * thickness / UM3_PER_MM3;
        let mut a = Rgb::ZERO;
        let mut r = Rgb::ZERO;
        for c in 0..3 {
            let ae = eff.a_eff[c];
            a[c] = substrate_albedo(ae, tau_h[c], eta2, f);
            if !(a[c] <= 1.0 + 1e-12) {
                return Err(Error::param(
                    &format!("a_eff.{}", "rgb".as_bytes()[c] as char),
                    ae,
                    format!(
                        "needs a substrate albedo a = {:.4} > 1 under flakes of optical thickness τh = {:.4}; \
                         the largest physical a_eff here is {:.4}",
                        a[c], tau_h[c], max_a_eff(eff.eta, tau_h[c])
                    ),
                ));
            }
            a[c] = a[c].min(1.0);
            r[c] = if tau_h[c] == 0.0 { 0.0 } else { tau_h[c] / dsh };
            if !(r[c].is_finite()) || r[c] > 1.0 + 1e-12 {
                return Err(Error::param(
                    "flake_density",
                    flake_density,
                    format!("too few flakes: D⟨S⟩h = {dsh:.4} cannot give τh = {:.4} with a flake reflectance ≤ 1", tau_h[c]),
                ));
            }
            r[c] = r[c].min(1.0);
        }
        Composition::new(eff.eta, eff.w, eff.delta, a, r, flake_density, flake_area, thickness)
    }

    /// The flake loading of this composition (to carry it through an edit of the effective parameters).
    pub fn loading(&self) -> (f64, f64, f64) {
        (self.flake_density, self.flake_area, self.thickness)
    }
}

/// The substrate albedo under flakes of optical thickness τh that gives the effective albedo
/// a_eff: a = e^{2τh} η² a_eff / (1 + ½ η² a_eff (e^{2τh} + 2F − 1))   (Eq. 5); `eta2` = η²,
/// `f` = F(η). Infinite (or negative) where no substrate gives a_eff.
pub(crate) fn substrate_albedo(a_eff: f64, tau_h: f64, eta2: f64, f: f64) -> f64 {
    let e2 = (2.0 * tau_h).exp();
    let denom = 1.0 + 0.5 * eta2 * a_eff * (e2 + 2.0 * f - 1.0);
    if denom <= 0.0 {
        return f64::INFINITY;
    }
    e2 * eta2 * a_eff / denom
}

/// τh = −½ ln(1 − 2 R_eff) per channel (Eq. 5).
pub fn tau_h_of(eff: &Effective) -> Result<Rgb> {
    let mut t = Rgb::ZERO;
    for c in 0..3 {
        check_range("r_eff", eff.r_eff[c], 0.0, 0.5, false, true)?;
        t[c] = -0.5 * (-2.0 * eff.r_eff[c]).ln_1p();
    }
    Ok(t)
}

/// The largest effective albedo a white substrate (a = 1) gives under flakes of optical
/// thickness `tau_h`: 2η⁻² e^{−2τh} / (1 − e^{−2τh}(2F − 1)) (Eq. 3 with a = 1).
pub fn max_a_eff(eta: f64, tau_h: f64) -> f64 {
    let f = average_fresnel_internal(eta);
    let e = (-2.0 * tau_h).exp();
    2.0 * e / (eta * eta * (1.0 - e * (2.0 * f - 1.0)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Composition {
        Composition::new(1.48, 0.05, 0.02, Rgb([0.6, 0.3, 0.1]), Rgb([0.9, 0.7, 0.4]), 9.0e4, 201.0, 15.0).unwrap()
    }

    #[test]
    fn round_trip_composition_effective_composition() {
        let c = sample();
        let e = c.effective();
        let (d, s, h) = c.loading();
        let back = Composition::from_effective_with(&e, d, s, h).unwrap();
        for k in 0..3 {
            assert!((back.substrate_albedo[k] - c.substrate_albedo[k]).abs() < 1e-12);
            assert!((back.flake_reflectance[k] - c.flake_reflectance[k]).abs() < 1e-12);
        }
    }

    #[test]
    fn white_substrate_without_flakes() {
        // DESIGN.md Sect. 4: a = 1, no flakes → a_eff = η⁻²/(1 − F(η)) ≈ 1.09 at η = 1.45.
        let c = Composition::new(1.45, 0.05, 0.01, Rgb::splat(1.0), Rgb::ZERO, 0.0, 201.0, 15.0).unwrap();
        let e = c.effective();
        let expect = 1.0 / (1.45f64.powi(2) * (1.0 - average_fresnel_internal(1.45)));
        assert!((e.a_eff[0] - expect).abs() < 1e-14);
        assert!((e.a_eff[0] - 1.09).abs() < 0.01);
        assert_eq!(e.r_eff, Rgb::ZERO);
        assert!((max_a_eff(1.45, 0.0) - expect).abs() < 1e-12);
    }

    #[test]
    fn unphysical_effective_albedo_is_named() {
        let e = Effective::new(Rgb([1.5, 0.2, 0.2]), Rgb::splat(0.1), 0.01, 1.5, 0.05).unwrap();
        let err = Composition::from_effective(&e, FlakeLoading::DEFAULT_SHAPE).unwrap_err();
        assert!(err.to_string().contains("a_eff.r"), "{err}");
    }
}
