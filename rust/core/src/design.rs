//! Appearance design: attributes ↔ composition within manufacturing limits ([Ershov2004]
//! Sects. 4 and 7, Fig. 4).
//!
//! The designer works in appearance terms; every paint the design produces can be made, i.e. its
//! composition lies inside [`LIMITS`]. The attributes, each a formula on the composition
//! (η is the binder's and is not moved by the design):
//!
//! | attribute | formula | unit |
//! |---|---|---|
//! | `shade_hue`, `shade_saturation`, `shade_lightness` | HSL of the shade's reflectance factor at 45° illumination, normal view (aspecular 45°): s = t_η(45°, 0°) a_eff | °, 1, 1 |
//! | `gloss_spread` | w in degrees (the gloss lobe is exp((cos Θ − 1)/w²) ≈ exp(−Θ²/2w²)) | ° |
//! | `glitter_hue`, `glitter_saturation`, `glitter_intensity` | HSL of the flake layer's colour g: 2 R_eff = 1 − e^{−2τh} for translucent flakes, R_eff = r(1 − e^{−D⟨S⟩h}) for opaque ones (each in [0, 1)); its lightness is the glitter intensity | °, 1, 1 |
//! | `glitter_spread` | √δ in degrees, δ the mean disalignment of all flake populations (moving it scales every population's spread alike) | ° |
//! | `glitter_sharpness` | the mean share of the sharpest population in the flake reflectance (1 for one population) | 1 |
//! | `sparkle_density` | flakes per mm² seen along the normal, not covered by a flake above: (1 − e^{−D⟨S⟩h}) / ⟨S⟩ | mm⁻² |
//! | `sparkle_size` | flake diameter 2√(⟨S⟩/π) | µm |
//!
//! Why the glitter's lightness *is* its intensity: the BRDF sees the flakes only through
//! τh = D⟨S⟩h·r per channel (Eq. 5), three numbers; the sparkle sees D·h and ⟨S⟩. So the flakes
//! have exactly five observable degrees of freedom, and a glitter colour of three numbers, an
//! intensity, a density and a size would be six: one would always move another. Here the three
//! lobe numbers are the glitter colour (hue, saturation, intensity), and density and size are
//! the sparkle; the flake reflectance r = τh/(D⟨S⟩h) follows, and the layer thickness h (which
//! nothing observable depends on, only D·h) stays as it is unless the flake density limit needs
//! a thicker layer.
//!
//! Moving one attribute keeps every other one (to rounding): e.g. raising the glitter intensity
//! shields the substrate, so the substrate albedo a rises to keep the shade colour (Eq. 5); more,
//! smaller flakes at the same intensity lower r. A move that would leave the limits is clamped to
//! the nearest feasible value of that attribute, and the result names the limit that binds.

use crate::composition::{layer, substrate_albedo, Composition, FlakeKind};
use crate::flakes::FlakeShape;
use crate::error::{Error, Result};
use crate::fresnel::{average_fresnel_internal, fresnel};
use crate::rgb::{hsl_to_rgb, rgb_to_hsl, Rgb};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// µm³ per mm³ (D per mm³, ⟨S⟩h in µm³) and µm² per mm².
const UM3_PER_MM3: f64 = 1e9;
const UM2_PER_MM2: f64 = 1e6;

/// One row of the manufacturing limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Limit {
    pub parameter: &'static str,
    pub lo: f64,
    pub hi: f64,
    pub unit: &'static str,
    pub reason: &'static str,
}

/// The manufacturing limits of every composition parameter (a and r per channel). README.md
/// prints the same table.
pub const LIMITS: [Limit; 8] = [
    Limit { parameter: "eta", lo: 1.40, hi: 1.60, unit: "", reason: "refractive index of clear-coat binders: fluoropolymers 1.40, acrylics 1.49, polyurethanes 1.50, polyesters 1.52–1.55, epoxies 1.55–1.60 (polymer handbooks)" },
    Limit { parameter: "w", lo: 0.004, hi: 0.35, unit: "rad", reason: "gloss spread 0.23°–20°: a polished automotive clear coat (≈ 95 GU at 20°) to a satin finish (≈ 10 GU at 60°)" },
    Limit { parameter: "delta", lo: 3.0e-4, hi: 0.19, unit: "rad²", reason: "flake orientation spread √δ 1°–25°: from leafing aluminium in a thin film to a poorly oriented spray; measured automotive coatings lie at 5°–20°" },
    Limit { parameter: "substrate_albedo", lo: 0.005, hi: 0.95, unit: "", reason: "diffuse reflectance of a pigmented base: carbon-black mixtures reflect ≥ 0.5 %, rutile TiO₂ whites at most ≈ 95 %" },
    Limit { parameter: "flake_reflectance", lo: 0.0, hi: 0.95, unit: "", reason: "aluminium reflects ≈ 0.91 at normal incidence, silver 0.97, interference (mica, pearl) pigments 0.05–0.5 of one hue; no pigment flake exceeds 0.95" },
    Limit { parameter: "flake_density", lo: 0.0, hi: 5.0e6, unit: "mm⁻³", reason: "at most ≈ 25 % pigment volume of flakes ≥ 0.1 µm thick and ≥ 5 µm wide (≈ 2 µm³ each); 0 is a solid colour" },
    Limit { parameter: "flake_area", lo: 19.6, hi: 2830.0, unit: "µm²", reason: "flake diameters 5–60 µm: fine aluminium and pearl pigments (D50 ≈ 5–10 µm) to coarse sparkle grades (D50 ≈ 35–60 µm)" },
    Limit { parameter: "thickness", lo: 8.0, hi: 40.0, unit: "µm", reason: "dry film of a flake base coat: OEM automotive 12–20 µm, industrial and refinish coats up to 40 µm" },
];

const ETA: usize = 0;
const W: usize = 1;
const DELTA: usize = 2;
const A: usize = 3;
const R: usize = 4;
const D: usize = 5;
const S: usize = 6;
const H: usize = 7;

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
        ShadeHue, ShadeSaturation, ShadeLightness, GlossSpread, GlitterHue, GlitterSaturation, GlitterIntensity, GlitterSpread,
        SparkleDensity, SparkleSize, GlitterSharpness,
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

    pub fn from_name(name: &str) -> Result<Attribute> {
        Attribute::ALL.iter().copied().find(|a| a.name() == name).ok_or_else(|| {
            let names: Vec<&str> = Attribute::ALL.iter().map(|a| a.name()).collect();
            Error::param(name, f64::NAN, format!("unknown attribute (known: {}, and shade_hsl, glitter_hsl)", names.join(", ")))
        })
    }

    fn index(self) -> usize {
        self as usize
    }

    /// The values the attribute can take at all, whatever the limits ([lo, hi]); a value outside
    /// is an input error, not a clamp. The sparkle density's upper end depends on the flake size.
    fn domain(self, current: &Attributes) -> (f64, f64) {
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

fn flake_area_of(diameter_um: f64) -> f64 {
    0.25 * PI * diameter_um * diameter_um
}

/// Shade reflectance factor per unit a_eff at the reading geometry: t_η(45°, 0°) (module notes).
fn shade_factor(eta: f64) -> f64 {
    (1.0 - fresnel(std::f64::consts::FRAC_1_SQRT_2, eta)) * (1.0 - fresnel(1.0, eta))
}

/// The attributes of a composition (any composition, inside the limits or not).
pub fn attributes(c: &Composition) -> Attributes {
    let e = c.effective();
    let shade = rgb_to_hsl(e.a_eff * shade_factor(c.eta));
    let glitter = rgb_to_hsl(glitter_colour(c.flake_kind, e.r_eff));
    let coverage = c.flake_density * c.flake_area * c.thickness / UM3_PER_MM3;
    let density = -(-coverage).exp_m1() / c.flake_area * UM2_PER_MM2;
    let size = 2.0 * (c.flake_area / PI).sqrt();
    Attributes([
        shade[0], shade[1], shade[2], c.w.to_degrees(),
        glitter[0], glitter[1], glitter[2], c.delta.sqrt().to_degrees(),
        density, size, c.flakes.sharpest_share(),
    ])
}

/// The glitter colour g of the attribute table: the flake layer's reflectance scaled to [0, 1)
/// for its kind (2 R_eff for translucent flakes, R_eff for opaque ones).
pub fn glitter_colour(kind: FlakeKind, r_eff: Rgb) -> Rgb {
    r_eff * (1.0 / kind.r_eff_max())
}

/// A limit that a requested paint would cross.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Binding {
    /// The composition parameter, with its channel where it has one (`substrate_albedo.g`).
    pub parameter: String,
    /// "lower" or "upper".
    pub side: &'static str,
    /// The limit's value.
    pub limit: f64,
    /// The value the paint would need.
    pub needed: f64,
}

impl Binding {
    pub fn describe(&self) -> String {
        format!("{} would be {:.6} ({} limit {})", self.parameter, self.needed, self.side, self.limit)
    }
}

/// What stays fixed while attributes change: η, the flakes' kind and the shape of their
/// distribution (up to the sharpness), and the layer thickness to prefer.
#[derive(Debug, Clone, Copy)]
struct Frame {
    eta: f64,
    kind: FlakeKind,
    flakes: FlakeShape,
    /// F(η) of Eq. 3, computed once.
    f: f64,
    shade_factor: f64,
    thickness: f64,
}

impl Frame {
    fn of(c: &Composition) -> Frame {
        Frame {
            eta: c.eta,
            kind: c.flake_kind,
            flakes: c.flakes,
            f: average_fresnel_internal(c.eta),
            shade_factor: shade_factor(c.eta),
            thickness: c.thickness,
        }
    }
}

fn check(parameter: &'static str, channel: Option<usize>, k: usize, v: f64) -> std::result::Result<(), Binding> {
    let lim = &LIMITS[k];
    let tol = 1e-12 * (1.0 + lim.hi.abs());
    if v >= lim.lo - tol && v <= lim.hi + tol {
        return Ok(());
    }
    // Only a crossed limit builds its message.
    let parameter = match channel {
        Some(c) => format!("{parameter}.{}", CH[c]),
        None => parameter.to_string(),
    };
    let (side, limit) = if v <= lim.hi + tol { ("lower", lim.lo) } else { ("upper", lim.hi) };
    Err(Binding { parameter, side, limit, needed: v })
}

const CH: [&str; 3] = ["r", "g", "b"];
const POPULATION_DELTA: [&str; crate::flakes::MAX_LOBES] = ["flakes[0].delta", "flakes[1].delta", "flakes[2].delta", "flakes[3].delta"];

/// Every population's spread clamped into the limit of δ, each on its own (the limits are a
/// box in the populations' spreads, as in every other parameter): the new mean δ and shape.
fn project_spreads(delta: f64, flakes: &FlakeShape) -> (f64, FlakeShape) {
    let (lo, hi) = (LIMITS[DELTA].lo, LIMITS[DELTA].hi);
    if flakes.is_single() {
        return (delta.clamp(lo, hi), *flakes);
    }
    let mut lobes: Vec<crate::flakes::FlakeLobe> = flakes.lobes().to_vec();
    for l in lobes.iter_mut() {
        l.scale = (delta * l.scale).clamp(lo, hi);
    }
    // Two populations clamped to the same end merge into one.
    let mut merged: Vec<crate::flakes::FlakeLobe> = Vec::new();
    for l in lobes {
        match merged.last_mut() {
            Some(m) if (m.scale - l.scale).abs() <= 1e-15 * l.scale => m.share = m.share + l.share,
            _ => merged.push(l),
        }
    }
    let mean: f64 = merged.iter().map(|l| (l.share[0] + l.share[1] + l.share[2]) / 3.0 * l.scale).sum();
    for l in merged.iter_mut() {
        l.scale /= mean;
    }
    match FlakeShape::new(&merged, "flakes") {
        Ok(shape) => (mean, shape),
        Err(_) => (delta.clamp(lo, hi), *flakes),
    }
}

/// Attributes → composition (the inverse of [`attributes`]) for the binder η and preferred
/// thickness of `frame`; fails with the first limit the composition would cross.
fn composition_of(x: &Attributes, frame: &Frame) -> std::result::Result<Composition, Binding> {
    let eta = frame.eta;
    let w = x.get(GlossSpread).to_radians();
    let delta = x.get(GlitterSpread).to_radians().powi(2);
    check("eta", None, ETA, eta)?;
    check("w", None, W, w)?;
    let sharpness = x.get(GlitterSharpness);
    let flakes = if frame.flakes.is_single() {
        if (sharpness - 1.0).abs() > 1e-12 {
            // One population: all flakes are the sharpest ones.
            return Err(Binding { parameter: "flakes (one population)".into(), side: "lower", limit: 1.0, needed: sharpness });
        }
        frame.flakes
    } else {
        frame.flakes.with_sharpest_share(sharpness)
    };
    check_spreads(delta, &flakes)?;
    let a_eff = hsl_to_rgb([x.get(ShadeHue), x.get(ShadeSaturation), x.get(ShadeLightness)]) * (1.0 / frame.shade_factor);
    let g = hsl_to_rgb([x.get(GlitterHue), x.get(GlitterSaturation), x.get(GlitterIntensity)]);
    for c in 0..3 {
        if g[c] >= 1.0 {
            return Err(Binding { parameter: format!("flake_reflectance.{}", CH[c]), side: "upper", limit: LIMITS[R].hi, needed: f64::INFINITY });
        }
    }
    let area = flake_area_of(x.get(SparkleSize));
    check("flake_area", None, S, area)?;
    // Visible flakes N = (1 − e^{−c})/⟨S⟩ → coverage c = D⟨S⟩h = −ln(1 − N⟨S⟩).
    let n_s = x.get(SparkleDensity) / UM2_PER_MM2 * area;
    if n_s >= 1.0 {
        return Err(Binding { parameter: "flake_density".into(), side: "upper", limit: LIMITS[D].hi, needed: f64::INFINITY });
    }
    let coverage = -(-n_s).ln_1p();
    // D·h in mm⁻³·µm; keep h unless the density limit needs a thicker layer.
    let dh = coverage * UM3_PER_MM3 / area;
    let thickness = frame.thickness.max(dh / LIMITS[D].hi).clamp(LIMITS[H].lo, LIMITS[H].hi);
    let density = dh / thickness;
    check("flake_density", None, D, density)?;
    let mut r = Rgb::ZERO;
    let mut a = Rgb::ZERO;
    let eta2 = eta * eta;
    for c in 0..3 {
        let gc = g[c].max(0.0);
        r[c] = match frame.kind {
            // τh = D⟨S⟩hr = −½ ln(1 − g) (Eq. 5, with g = 2 R_eff).
            FlakeKind::Translucent => if gc == 0.0 { 0.0 } else { -0.5 * (-gc).ln_1p() / coverage },
            // g = R_eff = r (1 − e^{−D⟨S⟩h}) = r N⟨S⟩: the covered fraction is the visible flakes'.
            FlakeKind::Opaque => if gc == 0.0 { 0.0 } else { gc / n_s },
        };
        check("flake_reflectance", Some(c), R, r[c])?;
        a[c] = substrate_albedo(a_eff[c], &layer(frame.kind, r[c], coverage), eta2, frame.f); // Eq. 5
        check("substrate_albedo", Some(c), A, a[c])?;
    }
    let clamp01 = |v: Rgb| v.map(|x| x.clamp(0.0, 1.0));
    Ok(Composition {
        eta, w, delta, flakes, flake_kind: frame.kind,
        substrate_albedo: clamp01(a), flake_reflectance: clamp01(r), flake_density: density, flake_area: area, thickness,
    })
}

/// Every population's spread inside the limit of δ (one population: δ itself).
fn check_spreads(delta: f64, flakes: &FlakeShape) -> std::result::Result<(), Binding> {
    if flakes.is_single() {
        return check("delta", None, DELTA, delta);
    }
    for (k, l) in flakes.lobes().iter().enumerate() {
        check(POPULATION_DELTA[k], None, DELTA, delta * l.scale)?;
    }
    Ok(())
}

/// Every limit a composition crosses (empty when it can be manufactured).
pub fn violations(c: &Composition) -> Vec<Binding> {
    let mut out = Vec::new();
    let mut push = |r: std::result::Result<(), Binding>| {
        if let Err(b) = r {
            out.push(b);
        }
    };
    push(check("eta", None, ETA, c.eta));
    push(check("w", None, W, c.w));
    push(check_spreads(c.delta, &c.flakes));
    for k in 0..3 {
        push(check("substrate_albedo", Some(k), A, c.substrate_albedo[k]));
        push(check("flake_reflectance", Some(k), R, c.flake_reflectance[k]));
    }
    push(check("flake_density", None, D, c.flake_density));
    push(check("flake_area", None, S, c.flake_area));
    push(check("thickness", None, H, c.thickness));
    out
}

/// The nearest paint inside the limits: every parameter clamped to its range (the limits are a
/// box in composition space, so this is the nearest point in every norm that weighs the
/// parameters separately). Returns it with the limits that were crossed.
pub fn project(c: &Composition) -> (Composition, Vec<Binding>) {
    let v = violations(c);
    let cl = |k: usize, x: f64| x.clamp(LIMITS[k].lo, LIMITS[k].hi);
    let spreads = project_spreads(c.delta, &c.flakes);
    let p = Composition {
        eta: cl(ETA, c.eta),
        w: cl(W, c.w),
        delta: spreads.0,
        flakes: spreads.1,
        flake_kind: c.flake_kind,
        substrate_albedo: c.substrate_albedo.map(|x| cl(A, x)),
        flake_reflectance: c.flake_reflectance.map(|x| cl(R, x)),
        flake_density: cl(D, c.flake_density),
        flake_area: cl(S, c.flake_area),
        thickness: cl(H, c.thickness),
    };
    (p, v)
}

/// The values an attribute can take now, with the others held, and what stops it at each end.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Range {
    pub lo: f64,
    pub hi: f64,
    /// The limit at the lower end (`None`: the attribute's own domain ends there).
    pub lo_binding: Option<Binding>,
    pub hi_binding: Option<Binding>,
}

/// Bisection steps for a range end: (domain width) · 2⁻⁴² is below 1e-10 of any domain here.
const BISECTIONS: usize = 42;

/// Largest step from `from` (feasible) towards `to` that stays feasible, with the binding limit.
fn reach(x: &Attributes, a: Attribute, from: f64, to: f64, frame: &Frame) -> (f64, Option<Binding>, Composition) {
    let mut y = *x;
    y.set(a, to);
    let first = composition_of(&y, frame);
    let mut binding = match first {
        Ok(c) if !matches!(a, ShadeHue | GlitterHue) => return (to, None, c),
        Ok(_) => None,
        Err(b) => Some(b),
    };
    let (mut ok, mut bad) = (from, to);
    y.set(a, from);
    let mut best = composition_of(&y, frame).expect("reach starts from a feasible paint");
    if matches!(a, ShadeHue | GlitterHue) {
        // The feasible hues need not be one interval. Within one 60° sextant of the hexcone
        // every channel is linear in the hue, and each limit bounds one channel from one side
        // (a and r are monotone in it), so there the feasible hues are an interval: walk the
        // path sextant by sextant to the first one whose end is infeasible, and bisect in it.
        let dir = if to > from { 1.0 } else { -1.0 };
        let mut seg_start = from;
        let mut found = false;
        while (to - seg_start) * dir > 0.0 {
            let next_edge = if dir > 0.0 { (seg_start / 60.0).floor() * 60.0 + 60.0 } else { (seg_start / 60.0).ceil() * 60.0 - 60.0 };
            let seg_end = if (next_edge - to) * dir > 0.0 { to } else { next_edge };
            y.set(a, seg_end);
            match composition_of(&y, frame) {
                Ok(c) => {
                    ok = seg_end;
                    best = c;
                    seg_start = seg_end;
                }
                Err(b) => {
                    bad = seg_end;
                    binding = Some(b);
                    found = true;
                    break;
                }
            }
        }
        if !found {
            return (to, None, best);
        }
    }
    let mut binding = binding.expect("an infeasible end");
    for _ in 0..BISECTIONS {
        let mid = 0.5 * (ok + bad);
        y.set(a, mid);
        match composition_of(&y, frame) {
            Ok(c) => {
                ok = mid;
                best = c;
            }
            Err(b) => {
                bad = mid;
                binding = b;
            }
        }
    }
    (ok, Some(binding), best)
}

/// A design session's view of one paint: its composition (inside the limits) and attributes.
#[derive(Debug, Clone, Copy)]
pub struct Design {
    composition: Composition,
    attributes: Attributes,
    frame: Frame,
}

/// The outcome of one attribute move.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Move {
    pub attribute: &'static str,
    pub requested: f64,
    pub before: f64,
    pub after: f64,
    /// The limit that stopped the move short of `requested` (`None`: it got there).
    pub binding: Option<Binding>,
    /// The attribute's feasible range after the move, the others held.
    pub range: Range,
}

impl Design {
    /// Starts a design from a composition inside the limits; fails naming the first crossed
    /// limit otherwise (use [`project`] first to start from the nearest feasible paint).
    pub fn new(c: Composition) -> Result<Design> {
        if let Some(b) = violations(&c).into_iter().next() {
            return Err(Error::param(&b.parameter, b.needed, format!("outside the manufacturing limits ({} limit {}); project the paint first", b.side, b.limit)));
        }
        Ok(Design { composition: c, attributes: attributes(&c), frame: Frame::of(&c) })
    }

    pub fn composition(&self) -> &Composition {
        &self.composition
    }
    pub fn attributes(&self) -> &Attributes {
        &self.attributes
    }

    /// The feasible range of `a` now, the other attributes held.
    pub fn range(&self, a: Attribute) -> Range {
        let (dlo, dhi) = a.domain(&self.attributes);
        let cur = self.attributes.get(a);
        let (lo, lo_binding, _) = reach(&self.attributes, a, cur, dlo, &self.frame);
        let (hi, hi_binding, _) = reach(&self.attributes, a, cur, dhi, &self.frame);
        Range { lo, hi, lo_binding, hi_binding }
    }

    /// Sets one attribute, keeping the others; clamps to the nearest feasible value.
    /// A value outside the attribute's domain (a saturation of 1.5, a negative spread) or not
    /// finite is an error, and the design is left as it was.
    pub fn set(&mut self, a: Attribute, value: f64) -> Result<Move> {
        let (dlo, dhi) = a.domain(&self.attributes);
        if !value.is_finite() || value < dlo || value > dhi {
            return Err(Error::param(a.name(), value, format!("must lie in [{dlo}, {dhi}] {}", a.unit())));
        }
        let before = self.attributes.get(a);
        let (after, binding, comp) = reach(&self.attributes, a, before, value, &self.frame);
        let mut attrs = self.attributes;
        attrs.set(a, after);
        // Keep the attribute values as the designer holds them (a hue survives a grey), the
        // composition as the limits allow, and the thickness the layer now has.
        self.composition = comp;
        self.attributes = attrs;
        self.frame.thickness = comp.thickness;
        Ok(Move { attribute: a.name(), requested: value, before, after, binding, range: self.range(a) })
    }
}

impl Design {
    /// The feasible range of every attribute now, in the order of [`Attribute::ALL`].
    pub fn ranges(&self) -> Vec<(&'static str, Range)> {
        Attribute::ALL.iter().map(|&a| (a.name(), self.range(a))).collect()
    }

    /// Sets several attributes at once (an HSL triple): in one step where the target is
    /// feasible, else one after the other, each clamped as [`Design::set`] does.
    pub fn set_many(&mut self, targets: &[(Attribute, f64)]) -> Result<Vec<Move>> {
        let mut y = self.attributes;
        for &(a, v) in targets {
            let (lo, hi) = a.domain(&y);
            if !v.is_finite() || v < lo || v > hi {
                return Err(Error::param(a.name(), v, format!("must lie in [{lo}, {hi}] {}", a.unit())));
            }
            y.set(a, v);
        }
        if let Ok(c) = composition_of(&y, &self.frame) {
            let before = self.attributes;
            self.composition = c;
            self.attributes = y;
            self.frame.thickness = c.thickness;
            return Ok(targets
                .iter()
                .map(|&(a, v)| Move { attribute: a.name(), requested: v, before: before.get(a), after: v, binding: None, range: self.range(a) })
                .collect());
        }
        let mut trial = *self;
        let moves = targets.iter().map(|&(a, v)| trial.set(a, v)).collect::<Result<Vec<_>>>()?;
        *self = trial;
        Ok(moves)
    }
}

/// One `--set` request: `name=value`, or `shade_hsl=h,s,l` / `glitter_hsl=h,s,l`.
#[derive(Debug, Clone, PartialEq)]
pub struct SetRequest {
    pub text: String,
    pub targets: Vec<(Attribute, f64)>,
}

/// Parses `name=value` (or an HSL triple); the error names the request and what is wrong.
pub fn parse_set(text: &str) -> Result<SetRequest> {
    let bad = |why: String| Error::parse(&format!("--set {text}"), crate::error::Location::File, why);
    let (name, value) = text.split_once('=').ok_or_else(|| bad("expected NAME=VALUE".into()))?;
    let (name, value) = (name.trim(), value.trim());
    let numbers = value
        .split(',')
        .map(|v| v.trim().parse::<f64>().map_err(|_| bad(format!("'{}' is not a number", v.trim()))))
        .collect::<Result<Vec<f64>>>()?;
    if let Some(v) = numbers.iter().find(|v| !v.is_finite()) {
        return Err(bad(format!("{v} is not a finite number")));
    }
    let triple = match name {
        "shade_hsl" => Some([ShadeHue, ShadeSaturation, ShadeLightness]),
        "glitter_hsl" => Some([GlitterHue, GlitterSaturation, GlitterIntensity]),
        _ => None,
    };
    let targets = match triple {
        Some(t) => {
            if numbers.len() != 3 {
                return Err(bad(format!("{name} takes three numbers HUE,SATURATION,LIGHTNESS, got {}", numbers.len())));
            }
            t.iter().copied().zip(numbers).collect()
        }
        None => {
            let a = Attribute::from_name(name).map_err(|e| bad(e.to_string().replace(" = NaN", "")))?;
            if numbers.len() != 1 {
                return Err(bad(format!("{name} takes one number, got {}", numbers.len())));
            }
            vec![(a, numbers[0])]
        }
    };
    Ok(SetRequest { text: text.to_string(), targets })
}

/// A number for people: six significant digits, no trailing zeros.
fn short(v: f64) -> String {
    let t = format!("{:.*}", (5 - v.abs().max(1e-300).log10().floor() as i64).clamp(0, 12) as usize, v);
    if t.contains('.') { t.trim_end_matches('0').trim_end_matches('.').to_string() } else { t }
}

/// What a design run did: the limits the starting paint crossed (it was projected inside), each
/// move, and every attribute's feasible range at the end.
#[derive(Debug, Clone, Serialize)]
pub struct DesignReport {
    pub projected: Vec<Binding>,
    pub moves: Vec<Move>,
    pub attributes: Attributes,
    pub ranges: std::collections::BTreeMap<&'static str, Range>,
}

/// Applies `sets` in order to a paint. A paint outside the limits is first projected to the
/// nearest feasible one (reported). Fails, leaving nothing changed, on a paint without a
/// composition or an out-of-domain value.
pub fn design_paint(paint: &crate::paint::Paint, sets: &[SetRequest]) -> Result<(crate::paint::Paint, DesignReport)> {
    let c = paint.composition.ok_or_else(|| {
        Error::param("composition", f64::NAN, format!("paint '{}' has no composition to design: {}", paint.name, paint.composition_error.as_deref().unwrap_or("none")))
    })?;
    let (start, projected) = project(&c);
    let mut d = Design::new(start)?;
    let mut moves = Vec::new();
    let mut history: Vec<String> = projected.iter().map(|b| format!("projected into the limits: {}", b.describe())).collect();
    for req in sets {
        let m = d.set_many(&req.targets)?;
        for mv in &m {
            history.push(match &mv.binding {
                None => format!("{} {} → {}", mv.attribute, short(mv.before), short(mv.after)),
                Some(b) => format!("{} {} → {} (asked {}; {})", mv.attribute, short(mv.before), short(mv.after), short(mv.requested), b.describe()),
            });
        }
        moves.extend(m);
    }
    let out = paint.designed(*d.composition(), history);
    let report = DesignReport { projected, moves, attributes: *d.attributes(), ranges: d.ranges().into_iter().collect() };
    Ok((out, report))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn metallic() -> Composition {
        Composition::new(1.5, 0.02, 0.01, Rgb([0.5, 0.1, 0.05]), Rgb([0.8, 0.7, 0.6]), 1.0e5, 201.0, 15.0).unwrap()
    }

    #[test]
    fn attributes_round_trip_through_the_composition() {
        let c = metallic();
        let x = attributes(&c);
        let back = composition_of(&x, &Frame::of(&c)).unwrap();
        for k in 0..3 {
            assert!((back.substrate_albedo[k] - c.substrate_albedo[k]).abs() < 1e-12);
            assert!((back.flake_reflectance[k] - c.flake_reflectance[k]).abs() < 1e-12);
        }
        assert!((back.flake_density / c.flake_density - 1.0).abs() < 1e-12);
        assert!((back.flake_area / c.flake_area - 1.0).abs() < 1e-12);
        assert!((back.w - c.w).abs() < 1e-15 && (back.delta - c.delta).abs() < 1e-15);
    }

    #[test]
    fn sparkle_density_closed_form() {
        // 1e5 flakes/mm³ of 201 µm² in 15 µm: coverage 0.3015, N = (1 − e^{−0.3015})/201 µm⁻².
        let x = attributes(&metallic());
        let want = (1.0 - (-0.3015f64).exp()) / 201.0 * 1e6;
        assert!((x.get(SparkleDensity) - want).abs() < 1e-9 * want);
        assert!((x.get(SparkleSize) - 2.0 * (201.0 / PI).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn raising_glitter_intensity_raises_the_substrate_albedo() {
        let mut d = Design::new(metallic()).unwrap();
        let a0 = d.composition().substrate_albedo;
        let m = d.set(GlitterIntensity, d.attributes().get(GlitterIntensity) * 1.1).unwrap();
        assert!(m.binding.is_none(), "{m:?}");
        for k in 0..3 {
            assert!(d.composition().substrate_albedo[k] > a0[k]);
        }
        let before = attributes(&metallic());
        let after = attributes(d.composition());
        for at in Attribute::ALL {
            if at != GlitterIntensity {
                assert!((after.get(at) - before.get(at)).abs() <= 1e-9 * (1.0 + before.get(at).abs()), "{at:?}");
            }
        }
    }

    #[test]
    fn a_move_past_a_limit_is_clamped_and_names_it() {
        let mut d = Design::new(metallic()).unwrap();
        let m = d.set(ShadeLightness, 0.99).unwrap();
        let b = m.binding.expect("a shade that light needs a > 0.95");
        assert!(b.parameter.starts_with("substrate_albedo"), "{b:?}");
        assert!((m.after - m.range.hi).abs() < 1e-9 && m.after < 0.99);
        let c = d.composition();
        assert!(violations(c).is_empty());
        assert!((c.substrate_albedo.max_component() - 0.95).abs() < 1e-9, "{c:?}");
    }

    #[test]
    fn out_of_domain_values_are_errors_and_change_nothing() {
        let mut d = Design::new(metallic()).unwrap();
        let before = *d.attributes();
        assert!(d.set(ShadeSaturation, 1.5).is_err());
        assert!(d.set(GlitterSpread, -1.0).is_err());
        assert!(d.set(GlossSpread, f64::NAN).is_err());
        assert_eq!(*d.attributes(), before);
    }

    #[test]
    fn a_paint_outside_the_limits_is_refused_then_projected() {
        let c = Composition { eta: 1.24, ..metallic() };
        assert!(Design::new(c).is_err());
        let (p, v) = project(&c);
        assert_eq!(v.len(), 1);
        assert_eq!(v[0].parameter, "eta");
        assert_eq!(p.eta, 1.40);
        assert!(Design::new(p).is_ok());
    }
}

#[cfg(test)]
mod set_tests {
    use super::*;

    #[test]
    fn set_strings_parse_or_say_why_not() {
        let r = parse_set("glitter_spread=6").unwrap();
        assert_eq!(r.targets, vec![(GlitterSpread, 6.0)]);
        let r = parse_set("shade_hsl=210,0.5,0.2").unwrap();
        assert_eq!(r.targets, vec![(ShadeHue, 210.0), (ShadeSaturation, 0.5), (ShadeLightness, 0.2)]);
        for (text, why) in [
            ("glitter_spread", "expected NAME=VALUE"),
            ("glitter_spread=six", "'six' is not a number"),
            ("shade_hsl=210,0.5", "takes three numbers"),
            ("sparkle=3", "unknown attribute"),
            ("gloss_spread=1,2", "takes one number"),
            ("gloss_spread=nan", "not a finite number"),
        ] {
            let e = parse_set(text).unwrap_err().to_string();
            assert!(e.contains(why) && e.contains(text), "{text}: {e}");
        }
    }
}
