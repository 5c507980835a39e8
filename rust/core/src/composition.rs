//! Paint composition ↔ effective parameters ([Ershov2004] Eqs. 3–5).
//!
//! | paper | code | unit |
//! |---|---|---|
//! | a | `substrate_albedo` | RGB, [0, 1] |
//! | r (t = 1 − r) | `flake_reflectance` | RGB, [0, 1] |
//! | D | `flake_density` | flakes per mm³ |
//! | ⟨S⟩ | `flake_area` | µm² (mean area of one flake) |
//! | h | `thickness` | µm (binder layer) |
//! | τh = D⟨S⟩h(1 − t) | `tau_h` | dimensionless optical thickness |
//! | t | [`FlakeKind`] | flake transmittance: t = 1 − r (translucent, the paper's) or t = 0 (opaque metal) |
//!
//! The flake layer seen from above and below (README "Opaque and translucent flakes"):
//! - translucent (t = 1 − r, Eq. 3 as printed): τh = D⟨S⟩hr per channel,
//!   R_eff = (1 − e^{−2τh})/2, the substrate is reached with e^{−2τh} and the layer reflects
//!   R_eff back down;
//! - opaque (t = 0, aluminium): τh = D⟨S⟩h for every channel; a flake's mirror reflection
//!   leaves through the column it entered, so it is attenuated once, not twice (the one
//!   deviation from Eq. 3's form): R_eff = r (1 − e^{−τh}), r times the covered fraction; the
//!   substrate is reached with e^{−2τh} and the flakes' undersides reflect r (1 − e^{−2τh})/2
//!   of the diffuse light back down (Eq. 3's form with t = 0).
//!
//! Both give a_eff = a η⁻² T / (1 − a (R_below + T F(η))) with T = e^{−2τh} (Eq. 3 rewritten;
//! the printed denominator 1 − ½a(1 + e^{−2hτ}[2F − 1]) is the translucent case) and invert in
//! closed form (Eq. 5). The BRDF fixes only R_eff per channel, so a fitted paint is a family;
//! D, ⟨S⟩ and h separately are chosen by the sparkle attributes. [`FlakeLoading::DEFAULT_SHAPE`]
//! is the choice made when nothing else is known.

use crate::error::{check_range, Error, Result};
use crate::flakes::FlakeShape;
use crate::fresnel::average_fresnel_internal;
use crate::model::Effective;
use crate::rgb::Rgb;
use serde::{Deserialize, Serialize};

/// µm³ per mm³: D is given per mm³, ⟨S⟩ h in µm³.
const UM3_PER_MM3: f64 = 1e9;

/// What the flakes do with the light they do not reflect (module notes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlakeKind {
    /// t = 1 − r: interference pigments, mica, the paper's Eq. 3. R_eff < 1/2.
    #[default]
    Translucent,
    /// t = 0: aluminium and other metal flakes. R_eff < r ≤ 1.
    Opaque,
}

impl FlakeKind {
    pub fn name(self) -> &'static str {
        match self {
            FlakeKind::Translucent => "translucent",
            FlakeKind::Opaque => "opaque",
        }
    }
    pub fn from_name(name: &str) -> Result<FlakeKind> {
        match name {
            "translucent" => Ok(FlakeKind::Translucent),
            "opaque" => Ok(FlakeKind::Opaque),
            other => Err(Error::param(
                "flake_kind",
                f64::NAN,
                format!("'{}' is not a flake kind (translucent, opaque)", crate::error::excerpt(other)),
            )),
        }
    }
    /// The largest effective flake reflectance these flakes can give.
    pub fn r_eff_max(self) -> f64 {
        match self {
            FlakeKind::Translucent => 0.5,
            FlakeKind::Opaque => 1.0,
        }
    }
}

/// The flake layer of one channel as the substrate and the viewer see it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layer {
    /// Effective flake reflectance seen from above (Eq. 3's R_eff).
    pub r_eff: f64,
    /// Transmission to the substrate and back, e^{−2τh}.
    pub t2: f64,
    /// Reflectance of the layer for diffuse light from below.
    pub r_below: f64,
}

/// The flake layer of flakes of reflectance `r` and kind `kind`, with D⟨S⟩h = `dsh` (module notes).
pub fn layer(kind: FlakeKind, r: f64, dsh: f64) -> Layer {
    match kind {
        FlakeKind::Translucent => {
            let tau_h = dsh * r;
            let r_eff = -0.5 * (-2.0 * tau_h).exp_m1(); // Eq. 3: (1 − e^{−2τh})/2
            Layer { r_eff, t2: (-2.0 * tau_h).exp(), r_below: r_eff }
        }
        FlakeKind::Opaque => {
            let covered = -(-dsh).exp_m1(); // 1 − e^{−τh}, τh = D⟨S⟩h
            let t2 = (-2.0 * dsh).exp();
            Layer { r_eff: r * covered, t2, r_below: 0.5 * r * (1.0 - t2) }
        }
    }
}

/// a_eff = a η⁻² T / (1 − a (R_below + T F)) (Eq. 3, both kinds); `inv_eta2` = η⁻².
pub fn effective_albedo(a: f64, l: &Layer, inv_eta2: f64, f: f64) -> f64 {
    a * inv_eta2 * l.t2 / (1.0 - a * (l.r_below + l.t2 * f))
}

/// The thirteen composition numbers of a two-layer paint (paper Table 1), the flakes' kind and
/// the shape of their orientation distribution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Composition {
    pub eta: f64,
    pub w: f64,
    /// Mean flake disalignment δ of all populations (`flakes.rs`).
    pub delta: f64,
    /// The populations' relative spreads and shares; one lobe when absent (`flakelab.paint/1`).
    #[serde(default, skip_serializing_if = "FlakeShape::is_single")]
    pub flakes: FlakeShape,
    /// Translucent (the paper's, and every `flakelab.paint/1` file) or opaque flakes.
    #[serde(default)]
    pub flake_kind: FlakeKind,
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
    pub const DEFAULT_SHAPE: FlakeLoading =
        FlakeLoading { flake_area: std::f64::consts::PI * 64.0, thickness: 15.0, peak_reflectance: 0.9 };
}

impl Composition {
    /// Validates every parameter (η, w, δ as in [`Effective::new`]; a, r in [0, 1]; D ≥ 0;
    /// ⟨S⟩ and h > 0).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        eta: f64,
        w: f64,
        delta: f64,
        substrate_albedo: Rgb,
        flake_reflectance: Rgb,
        flake_density: f64,
        flake_area: f64,
        thickness: f64,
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
        Ok(Composition {
            eta,
            w,
            delta,
            flakes: FlakeShape::SINGLE,
            flake_kind: FlakeKind::Translucent,
            substrate_albedo,
            flake_reflectance,
            flake_density,
            flake_area,
            thickness,
        })
    }

    /// D⟨S⟩h, the flakes' area per unit area of the layer (dimensionless).
    pub fn dsh(&self) -> f64 {
        self.flake_density * self.flake_area * self.thickness / UM3_PER_MM3
    }

    /// Flakes per mm² seen along the normal and not covered by a flake above (Poisson placement):
    /// (1 − e^{−D⟨S⟩h}) / ⟨S⟩ — the `sparkle_density` attribute and the sparkle's glints.
    pub fn visible_flakes_per_mm2(&self) -> f64 {
        -(-self.dsh()).exp_m1() / self.flake_area * 1e6
    }

    /// Surface density of flakes D·h, per mm² (the paper's "density of sparkles", Sect. 6.1).
    pub fn flakes_per_mm2(&self) -> f64 {
        self.flake_density * self.thickness * 1e-3
    }

    /// Composition → effective parameters, Eq. 3 (both kinds of flakes, module notes).
    pub fn effective(&self) -> Effective {
        let f = average_fresnel_internal(self.eta);
        let inv_eta2 = 1.0 / (self.eta * self.eta);
        let dsh = self.dsh();
        let mut a_eff = Rgb::ZERO;
        let mut r_eff = Rgb::ZERO;
        for c in 0..3 {
            let l = layer(self.flake_kind, self.flake_reflectance[c], dsh);
            r_eff[c] = l.r_eff;
            a_eff[c] = effective_albedo(self.substrate_albedo[c], &l, inv_eta2, f);
        }
        Effective { a_eff, r_eff, delta: self.delta, flakes: self.flakes, eta: self.eta, w: self.w }
    }

    /// Effective parameters → composition, Eq. 5, with the flake loading chosen by `loading`.
    /// Fails, naming the channel, where no physical substrate (a ≤ 1) or flake (r ≤ 1) of this
    /// kind gives the requested a_eff and R_eff.
    pub fn from_effective(eff: &Effective, loading: FlakeLoading, kind: FlakeKind) -> Result<Composition> {
        let first = Self::from_effective_at(eff, loading, kind);
        if first.is_ok() || kind == FlakeKind::Translucent {
            return first;
        }
        // Opaque flakes: brighter flakes cover less of the layer and show more of the substrate,
        // so where the default peak reflectance needs a > 1, the brightest flakes made are tried.
        for peak in [0.95, 0.99] {
            if let Ok(c) = Self::from_effective_at(eff, FlakeLoading { peak_reflectance: peak, ..loading }, kind) {
                return Ok(c);
            }
        }
        first
    }

    fn from_effective_at(eff: &Effective, loading: FlakeLoading, kind: FlakeKind) -> Result<Composition> {
        let peak = eff.r_eff.max_component();
        let dsh = match kind {
            // Choose D so that the brightest channel's flake reflectance is `peak_reflectance`.
            FlakeKind::Translucent => {
                if peak >= 0.5 {
                    return Err(Error::param("r_eff", peak, "translucent flakes reflect less than 0.5 (R_eff); these need opaque flakes"));
                }
                tau_h_of(eff)?.max_component() / loading.peak_reflectance
            }
            // The covered fraction R_max/r_peak; the brightest flakes stay below 1 as the
            // coverage nears its ceiling (a dense aluminium layer).
            FlakeKind::Opaque => {
                check_range("r_eff", peak, 0.0, 1.0, false, true)?;
                let covered = (peak / loading.peak_reflectance).min(OPAQUE_MAX_COVER);
                -(-covered).ln_1p()
            }
        };
        let density = if peak > 0.0 { dsh * UM3_PER_MM3 / (loading.flake_area * loading.thickness) } else { 0.0 };
        Self::from_effective_with(eff, kind, density, loading.flake_area, loading.thickness)
    }

    /// Effective parameters → composition, Eq. 5, for given kind, D, ⟨S⟩, h (the inverse of
    /// [`Composition::effective`] for a composition with these numbers).
    pub fn from_effective_with(
        eff: &Effective,
        kind: FlakeKind,
        flake_density: f64,
        flake_area: f64,
        thickness: f64,
    ) -> Result<Composition> {
        let f = average_fresnel_internal(eff.eta);
        let eta2 = eff.eta * eff.eta;
        let dsh = flake_density * flake_area * thickness / UM3_PER_MM3;
        let mut a = Rgb::ZERO;
        let mut r = Rgb::ZERO;
        for c in 0..3 {
            let re = eff.r_eff[c];
            check_range("r_eff", re, 0.0, kind.r_eff_max(), false, true).map_err(|_| {
                Error::param(
                    &format!("r_eff.{}", CH[c]),
                    re,
                    format!("{} flakes reflect less than {} (R_eff); these need opaque flakes", kind.name(), kind.r_eff_max()),
                )
            })?;
            r[c] = match kind {
                FlakeKind::Translucent => {
                    let tau_h = -0.5 * (-2.0 * re).ln_1p(); // Eq. 5: D⟨S⟩hr = −½ ln(1 − 2R_eff)
                    if tau_h == 0.0 {
                        0.0
                    } else {
                        tau_h / dsh
                    }
                }
                FlakeKind::Opaque => {
                    if re == 0.0 {
                        0.0
                    } else {
                        re / -(-dsh).exp_m1()
                    }
                }
            };
            if !(r[c].is_finite()) || r[c] > 1.0 + 1e-12 {
                return Err(Error::param(
                    "flake_density",
                    flake_density,
                    format!("too few flakes: D⟨S⟩h = {dsh:.4} cannot give R_eff.{} = {re:.4} with a flake reflectance ≤ 1", CH[c]),
                ));
            }
            r[c] = r[c].min(1.0);
            let l = layer(kind, r[c], dsh);
            let ae = eff.a_eff[c];
            a[c] = substrate_albedo(ae, &l, eta2, f);
            if !(a[c] <= 1.0 + 1e-12) {
                return Err(Error::param(
                    &format!("a_eff.{}", CH[c]),
                    ae,
                    format!(
                        "needs a substrate albedo a = {:.4} > 1 under {} flakes (R_eff {:.4}); the largest physical a_eff here is {:.4}",
                        a[c],
                        kind.name(),
                        re,
                        effective_albedo(1.0, &l, 1.0 / eta2, f)
                    ),
                ));
            }
            a[c] = a[c].min(1.0);
        }
        let c = Composition::new(eff.eta, eff.w, eff.delta, a, r, flake_density, flake_area, thickness)?;
        Ok(Composition { flakes: eff.flakes, flake_kind: kind, ..c })
    }

    /// The flake loading of this composition (to carry it through an edit of the effective parameters).
    pub fn loading(&self) -> (f64, f64, f64) {
        (self.flake_density, self.flake_area, self.thickness)
    }
}

/// The most of the layer opaque flakes cover when a composition is chosen for a fitted paint
/// (1 − e^{−τh} at τh ≈ 4.6): denser layers are not made (the flakes would stack ≈ 5 deep).
const OPAQUE_MAX_COVER: f64 = 0.99;

const CH: [&str; 3] = ["r", "g", "b"];

/// The substrate albedo under the flake layer `l` that gives the effective albedo a_eff
/// (Eq. 5, both kinds): a = a_eff / (T/η² + a_eff (R_below + T F)); for translucent flakes this
/// is the printed e^{2τh} η² a_eff / (1 + ½ η² a_eff (e^{2τh} + 2F − 1)). `eta2` = η², `f` = F(η).
/// Infinite where no substrate gives a_eff.
pub(crate) fn substrate_albedo(a_eff: f64, l: &Layer, eta2: f64, f: f64) -> f64 {
    let denom = l.t2 / eta2 + a_eff * (l.r_below + l.t2 * f);
    if denom <= 0.0 {
        return f64::INFINITY;
    }
    a_eff / denom
}

/// τh = −½ ln(1 − 2 R_eff) per channel (Eq. 5, translucent flakes).
pub fn tau_h_of(eff: &Effective) -> Result<Rgb> {
    let mut t = Rgb::ZERO;
    for c in 0..3 {
        check_range("r_eff", eff.r_eff[c], 0.0, 0.5, false, true)?;
        t[c] = -0.5 * (-2.0 * eff.r_eff[c]).ln_1p();
    }
    Ok(t)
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
        assert_same_recipe(&Composition::from_effective_with(&e, FlakeKind::Translucent, d, s, h).unwrap(), &c);
    }

    /// The substrate albedo and flake reflectance a round trip gives back, per channel. Eqs. 3 and
    /// 5 inverted in closed form: f64 rounding (measured ≤ 1.1e-16).
    fn assert_same_recipe(back: &Composition, c: &Composition) {
        for k in 0..3 {
            let (a, r) = (back.substrate_albedo[k], back.flake_reflectance[k]);
            assert!((a - c.substrate_albedo[k]).abs() < 1e-12, "{:?} substrate albedo[{k}] round trip: {a}", c.flake_kind);
            assert!((r - c.flake_reflectance[k]).abs() < 1e-12, "{:?} flake reflectance[{k}] round trip: {r}", c.flake_kind);
        }
    }

    #[test]
    fn white_substrate_without_flakes() {
        // README "The model, and where it deviates from the paper": a = 1, no flakes → a_eff = η⁻²/(1 − F(η)) ≈ 1.09 at η = 1.45.
        let c = Composition::new(1.45, 0.05, 0.01, Rgb::splat(1.0), Rgb::ZERO, 0.0, 201.0, 15.0).unwrap();
        let e = c.effective();
        let expect = 1.0 / (1.45f64.powi(2) * (1.0 - average_fresnel_internal(1.45)));
        // The same closed form (measured: equal); 1.09 is the README's figure to two decimals
        // (measured 2.1e-3 from it).
        assert!((e.a_eff[0] - expect).abs() < 1e-14, "a_eff of a white substrate {} vs η⁻²/(1 − F(η)) = {expect}", e.a_eff[0]);
        assert!((e.a_eff[0] - 1.09).abs() < 0.005, "a_eff of a white substrate {} vs the README's 1.09", e.a_eff[0]);
        assert_eq!(e.r_eff, Rgb::ZERO, "R_eff without flakes");
    }

    #[test]
    fn opaque_round_trip_and_a_dense_aluminium_layer() {
        let c = Composition { flake_kind: FlakeKind::Opaque, ..sample() };
        let e = c.effective();
        // R_eff = r (1 − e^{−D⟨S⟩h}): the covered fraction times the flake reflectance.
        let covered = 1.0 - (-c.dsh()).exp();
        // 1e-14 and 1e-12 below: f64 rounding of closed forms and their inverses (measured: equal).
        for k in 0..3 {
            assert!((e.r_eff[k] - c.flake_reflectance[k] * covered).abs() < 1e-14, "opaque R_eff[{k}] {} vs r·(1 − e^−D⟨S⟩h)", e.r_eff[k]);
        }
        let (d, s, h) = c.loading();
        assert_same_recipe(&Composition::from_effective_with(&e, FlakeKind::Opaque, d, s, h).unwrap(), &c);
        // A bright silver metallic: R_eff 0.7 has no translucent composition, an opaque one.
        // (Under flakes covering 80 % the substrate is seen through e^{−2τh} ≈ 4 %: a_eff ≤ 0.031.)
        let bright = Effective::new(Rgb::splat(0.02), Rgb([0.68, 0.7, 0.72]), 0.01, 1.5, 0.02).unwrap();
        let err = Composition::from_effective(&bright, FlakeLoading::DEFAULT_SHAPE, FlakeKind::Translucent).unwrap_err();
        assert!(err.to_string().contains("opaque"), "{err}");
        let al = Composition::from_effective(&bright, FlakeLoading::DEFAULT_SHAPE, FlakeKind::Opaque).unwrap();
        assert!(
            (al.flake_reflectance.max_component() - 0.9).abs() < 1e-12,
            "brightest flake reflectance {:?} vs aluminium's 0.9",
            al.flake_reflectance
        );
        let again = al.effective();
        for k in 0..3 {
            assert!(
                (again.r_eff[k] - bright.r_eff[k]).abs() < 1e-12 && (again.a_eff[k] - bright.a_eff[k]).abs() < 1e-12,
                "R_eff[{k}], a_eff[{k}] of the opaque composition {}, {} vs {}, {}",
                again.r_eff[k],
                again.a_eff[k],
                bright.r_eff[k],
                bright.a_eff[k]
            );
        }
    }

    #[test]
    fn opaque_layer_conserves_energy_from_above() {
        // Ideal mirror flakes (r = 1): what the covered part reflects plus what reaches the
        // substrate through the holes is all the light, R_eff + e^{−τh} = 1.
        for dsh in [0.0, 0.1, 1.0, 4.0] {
            // f64 rounding of the same exponentials (measured: equal).
            let l = layer(FlakeKind::Opaque, 1.0, dsh);
            assert!(
                (l.r_eff + (-dsh).exp() - 1.0).abs() < 1e-15,
                "R_eff + e^−τh of mirror flakes at D⟨S⟩h {dsh}: {}",
                l.r_eff + (-dsh).exp()
            );
            assert!((l.t2 - (-2.0 * dsh).exp()).abs() < 1e-15, "T at D⟨S⟩h {dsh}: {}", l.t2);
        }
        // The translucent layer is the printed Eq. 3.
        let l = layer(FlakeKind::Translucent, 0.8, 0.5);
        assert!((l.r_eff - (1.0 - (-2.0f64 * 0.4).exp()) / 2.0).abs() < 1e-15, "translucent R_eff {} vs Eq. 3", l.r_eff);
    }

    #[test]
    fn unphysical_effective_albedo_is_named() {
        let e = Effective::new(Rgb([1.5, 0.2, 0.2]), Rgb::splat(0.1), 0.01, 1.5, 0.05).unwrap();
        let err = Composition::from_effective(&e, FlakeLoading::DEFAULT_SHAPE, FlakeKind::Translucent).unwrap_err();
        assert!(err.to_string().contains("a_eff.r"), "{err}");
    }

    #[test]
    fn flake_kinds_read_back_by_the_names_the_files_write() {
        for kind in [FlakeKind::Translucent, FlakeKind::Opaque] {
            let file = serde_json::to_string(&kind).unwrap();
            assert_eq!(file, format!("\"{}\"", kind.name()), "the paint file's name of {kind:?}");
            assert_eq!(FlakeKind::from_name(kind.name()).unwrap(), kind, "--flake-kind {}", kind.name());
        }
        let err = FlakeKind::from_name("metallic").unwrap_err().to_string();
        assert!(err.contains("flake_kind") && err.contains("'metallic'"), "{err}");
    }
}
