//! The appearance attributes: each a formula on the composition (the table of `design.rs`).

use super::UM2_PER_MM2;
use crate::composition::{Composition, FlakeKind};
use crate::error::{Error, Result};
use crate::fresnel::fresnel;
use crate::rgb::{rgb_to_hsl, Rgb};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// The appearance attributes, each one number.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Attribute {
    ShadeHue,
    ShadeSaturation,
    ShadeLightness,
    GlossSpread,
    GlitterHue,
    GlitterSaturation,
    GlitterIntensity,
    GlitterSpread,
    SparkleDensity,
    SparkleSize,
    GlitterSharpness,
}

use Attribute::*;

impl Attribute {
    pub const ALL: [Attribute; 11] = [
        ShadeHue,
        ShadeSaturation,
        ShadeLightness,
        GlossSpread,
        GlitterHue,
        GlitterSaturation,
        GlitterIntensity,
        GlitterSpread,
        SparkleDensity,
        SparkleSize,
        GlitterSharpness,
    ];

    pub fn name(self) -> &'static str {
        match self {
            ShadeHue => "shade_hue",
            ShadeSaturation => "shade_saturation",
            ShadeLightness => "shade_lightness",
            GlossSpread => "gloss_spread",
            GlitterHue => "glitter_hue",
            GlitterSaturation => "glitter_saturation",
            GlitterIntensity => "glitter_intensity",
            GlitterSpread => "glitter_spread",
            SparkleDensity => "sparkle_density",
            SparkleSize => "sparkle_size",
            GlitterSharpness => "glitter_sharpness",
        }
    }

    pub fn unit(self) -> &'static str {
        match self {
            ShadeHue | GlitterHue | GlossSpread | GlitterSpread => "deg",
            SparkleDensity => "1/mm²",
            SparkleSize => "µm",
            _ => "",
        }
    }

    /// The unit as a designer reads it beside a value ("°", "/mm²", "µm", or none).
    pub fn symbol(self) -> &'static str {
        match self.unit() {
            "deg" => "°",
            "1/mm²" => "/mm²",
            u => u,
        }
    }

    /// The attribute's name in the panel.
    pub fn label(self) -> &'static str {
        match self {
            ShadeHue => "Shade Hue",
            ShadeSaturation => "Shade Saturation",
            ShadeLightness => "Shade Lightness",
            GlossSpread => "Gloss Spread",
            GlitterHue => "Glitter Hue",
            GlitterSaturation => "Glitter Saturation",
            GlitterIntensity => "Glitter Intensity",
            GlitterSpread => "Glitter Spread",
            SparkleDensity => "Sparkle Density",
            SparkleSize => "Sparkle Size",
            GlitterSharpness => "Glitter Sharpness",
        }
    }

    /// What the attribute does to the look, and what moving it trades against (the tooltip).
    pub fn description(self) -> &'static str {
        match self {
            ShadeHue => "Hue of the colour seen away from the highlight (the pigmented substrate under the flakes)",
            ShadeSaturation => "How colourful the shade is; more saturation needs purer pigment",
            ShadeLightness => "How light the paint looks away from the highlight; limited by the pigment and carbon black loadings",
            GlossSpread => "Width of the clear coat's mirror highlight; wider reads as satin, narrower as wet",
            GlitterHue => "Hue of the flake glow around the highlight (the flakes' colour)",
            GlitterSaturation => "How colourful the flakes are; white aluminium has none, pearl interference some",
            GlitterIntensity => "How bright the flake glow is; more needs more flakes, which darkens the shade",
            GlitterSpread => "How far from the highlight the flakes still glow (their orientation spread); wider flop is softer",
            SparkleDensity => "Glints per mm² of paint; limited by the flake loading and the flake size",
            SparkleSize => "Diameter of one glint (the flake size); larger flakes sparkle coarser",
            GlitterSharpness => "Share of the flakes that lie flattest (the sharpest population); a flake grade and orientation choice",
        }
    }

    /// The range a slider spans by default (values outside it can still be typed, within
    /// `Attribute::domain`); the feasible range of a paint is narrower and shown beside it.
    pub fn slider_range(self) -> (f64, f64) {
        match self {
            ShadeHue | GlitterHue => (0.0, 360.0),
            ShadeSaturation | ShadeLightness | GlitterSaturation | GlitterIntensity | GlitterSharpness => (0.0, 1.0),
            GlossSpread => (0.23, 20.0),
            GlitterSpread => (1.0, 25.0),
            SparkleDensity => (0.0, 20000.0),
            SparkleSize => (5.0, 60.0),
        }
    }

    /// The values the attribute can take at all, for any paint: `Attribute::domain` with the
    /// sparkle density's upper end at the smallest flake size (a slider's hard range: a typed
    /// value beyond it is clamped there, as a drag is).
    pub fn any_domain(self) -> (f64, f64) {
        match self {
            SparkleDensity => (0.0, UM2_PER_MM2 / flake_area_of(Attribute::SparkleSize.any_domain().0)),
            a => a.domain(&Attributes([0.0; 11])),
        }
    }

    pub fn from_name(name: &str) -> Result<Attribute> {
        Attribute::ALL.iter().copied().find(|a| a.name() == name).ok_or_else(|| {
            let names: Vec<&str> = Attribute::ALL.iter().map(|a| a.name()).collect();
            Error::param(name, f64::NAN, format!("unknown attribute (known: {}, and shade_hsl, glitter_hsl)", names.join(", ")))
        })
    }

    pub(super) fn index(self) -> usize {
        self as usize
    }

    /// The values the attribute can take at all, whatever the limits ([lo, hi]); a value outside
    /// is an input error, not a clamp. The sparkle density's upper end depends on the flake size.
    pub(super) fn domain(self, current: &Attributes) -> (f64, f64) {
        match self {
            ShadeHue | GlitterHue => (0.0, 360.0),
            ShadeSaturation | ShadeLightness | GlitterSaturation | GlitterIntensity | GlitterSharpness => (0.0, 1.0),
            GlossSpread | GlitterSpread => (1e-3, 89.0),
            SparkleDensity => (0.0, UM2_PER_MM2 / flake_area_of(current.get(SparkleSize))),
            SparkleSize => (0.1, 1000.0),
        }
    }
}

/// The attribute values of one paint, indexed by [`Attribute`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attributes(pub [f64; 11]);

impl Attributes {
    pub fn get(&self, a: Attribute) -> f64 {
        self.0[a.index()]
    }
    pub fn set(&mut self, a: Attribute, v: f64) {
        self.0[a.index()] = v;
    }
    /// As (name, value) pairs in the order of [`Attribute::ALL`].
    pub fn named(&self) -> Vec<(&'static str, f64)> {
        Attribute::ALL.iter().map(|&a| (a.name(), self.get(a))).collect()
    }
}

impl Serialize for Attributes {
    fn serialize<Se: serde::Serializer>(&self, s: Se) -> std::result::Result<Se::Ok, Se::Error> {
        use serde::ser::SerializeMap;
        let mut m = s.serialize_map(Some(Attribute::ALL.len()))?;
        for (k, v) in self.named() {
            m.serialize_entry(k, &v)?;
        }
        m.end()
    }
}

impl<'de> Deserialize<'de> for Attributes {
    fn deserialize<De: serde::Deserializer<'de>>(d: De) -> std::result::Result<Self, De::Error> {
        let map = std::collections::BTreeMap::<String, f64>::deserialize(d)?;
        let mut out = Attributes([0.0; 11]);
        for a in Attribute::ALL {
            // `flakelab.paint/1` files have no sharpness: one population.
            let v = match (map.get(a.name()), a) {
                (Some(v), _) => *v,
                (None, GlitterSharpness) => 1.0,
                (None, _) => return Err(serde::de::Error::missing_field(a.name())),
            };
            out.set(a, v);
        }
        Ok(out)
    }
}

pub(super) fn flake_area_of(diameter_um: f64) -> f64 {
    0.25 * PI * diameter_um * diameter_um
}

/// Shade reflectance factor per unit a_eff at the reading geometry: t_η(45°, 0°) (module notes).
pub(super) fn shade_factor(eta: f64) -> f64 {
    (1.0 - fresnel(std::f64::consts::FRAC_1_SQRT_2, eta)) * (1.0 - fresnel(1.0, eta))
}

/// The attributes of a composition (any composition, inside the limits or not).
pub fn attributes(c: &Composition) -> Attributes {
    let e = c.effective();
    let shade = rgb_to_hsl(e.a_eff * shade_factor(c.eta));
    let glitter = rgb_to_hsl(glitter_colour(c.flake_kind, e.r_eff));
    let density = c.visible_flakes_per_mm2();
    let size = 2.0 * (c.flake_area / PI).sqrt();
    Attributes([
        shade[0],
        shade[1],
        shade[2],
        c.w.to_degrees(),
        glitter[0],
        glitter[1],
        glitter[2],
        c.delta.sqrt().to_degrees(),
        density,
        size,
        c.flakes.sharpest_share(),
    ])
}

/// The glitter colour g of the attribute table: the flake layer's reflectance scaled to [0, 1)
/// for its kind (2 R_eff for translucent flakes, R_eff for opaque ones).
pub fn glitter_colour(kind: FlakeKind, r_eff: Rgb) -> Rgb {
    r_eff * (1.0 / kind.r_eff_max())
}
