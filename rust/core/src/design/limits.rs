//! The manufacturing limits of every composition parameter, the limits a paint crosses, and the
//! nearest paint inside them.

use crate::composition::Composition;
use crate::flakes::FlakeShape;
use serde::Serialize;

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

pub(super) const ETA: usize = 0;
pub(super) const W: usize = 1;
pub(super) const DELTA: usize = 2;
pub(super) const A: usize = 3;
pub(super) const R: usize = 4;
pub(super) const D: usize = 5;
pub(super) const S: usize = 6;
pub(super) const H: usize = 7;

/// A limit that a requested paint would cross. Serialised with `words`, the limit in a
/// designer's words ([`Binding::words`]).
#[derive(Debug, Clone, PartialEq)]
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

    /// The limit as a designer reads it: what cannot go further, and why, in units
    /// ("the base cannot be darker in blue: carbon-black mixtures reflect at least 0.5 %").
    pub fn words(&self) -> String {
        let (base, rest) = self.parameter.split_once('.').unwrap_or((self.parameter.as_str(), ""));
        // A channel, or a spectral paint's band (`.550nm`, merged bands `.400–450nm`).
        let colour = match rest {
            "r" => " in red".to_string(),
            "g" => " in green".to_string(),
            "b" => " in blue".to_string(),
            band if band.ends_with("nm") => format!(" at {} nm", band.trim_end_matches("nm")),
            _ => String::new(),
        };
        let population = base.strip_prefix("flakes[").and_then(|t| t.strip_suffix(']')).and_then(|k| k.parse::<usize>().ok());
        let upper = self.side == "upper";
        match (population.map(|_| "delta").unwrap_or(base), upper) {
            ("eta", false) => "the clear coat cannot reflect less: no binder has an index below 1.40 (fluoropolymers)".into(),
            ("eta", true) => "the clear coat cannot reflect more: no binder has an index above 1.60 (epoxies)".into(),
            ("w", false) => "the gloss cannot be sharper: 0.23° is a polished automotive clear coat".into(),
            ("w", true) => "the gloss cannot be broader: 20° is a satin finish".into(),
            ("delta", false) => match population {
                Some(k) => format!("flake population {} cannot lie flatter: 1° of spread is leafing aluminium in a thin film", k + 1),
                None => "the flakes cannot lie flatter: 1° of spread is leafing aluminium in a thin film".into(),
            },
            ("delta", true) => match population {
                Some(k) => format!("flake population {} cannot be more disordered: 25° of spread is a poorly oriented spray", k + 1),
                None => "the flakes cannot be more disordered: 25° of spread is a poorly oriented spray".into(),
            },
            ("substrate_albedo", false) => format!("the base cannot be darker{colour}: carbon-black mixtures reflect at least 0.5 %"),
            ("substrate_albedo", true) => format!("the base cannot be lighter{colour}: rutile white reflects at most 95 %"),
            ("flake_reflectance", false) => format!("the flakes already reflect no light{colour}"),
            ("flake_reflectance", true) => {
                format!("the flakes cannot reflect more{colour}: no pigment flake reflects above 95 % (aluminium 91 %)")
            }
            ("flake_density", false) => "there are no flakes left to take away: this is a solid colour".into(),
            ("flake_density", true) => "no more flakes fit in the layer: about 25 % pigment volume (5 million flakes per mm³)".into(),
            ("flake_area", false) => "the flakes cannot be smaller: 5 µm is the finest aluminium and pearl grade".into(),
            ("flake_area", true) => "the flakes cannot be larger: 60 µm is the coarsest sparkle grade".into(),
            ("thickness", false) => "the base coat cannot be thinner: 8 µm of dry film".into(),
            ("thickness", true) => "the base coat cannot be thicker: 40 µm of dry film".into(),
            ("flakes (one population)", _) => {
                "this paint has one flake population: all its flakes are the sharpest; a paint fitted with several can trade them".into()
            }
            _ => format!("{} is at its {} limit {}", self.parameter, self.side, self.limit),
        }
    }
}

impl Serialize for Binding {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut m = s.serialize_struct("Binding", 5)?;
        m.serialize_field("parameter", &self.parameter)?;
        m.serialize_field("side", self.side)?;
        m.serialize_field("limit", &self.limit)?;
        m.serialize_field("needed", &self.needed)?;
        m.serialize_field("words", &self.words())?;
        m.end()
    }
}

pub(super) fn check(parameter: &'static str, channel: Option<usize>, k: usize, v: f64) -> std::result::Result<(), Binding> {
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

pub(super) const CH: [&str; 3] = ["r", "g", "b"];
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

/// Every population's spread inside the limit of δ (one population: δ itself).
pub(super) fn check_spreads(delta: f64, flakes: &FlakeShape) -> std::result::Result<(), Binding> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_limit_has_words_for_both_sides_and_every_channel() {
        for lim in LIMITS {
            let channels: &[&str] =
                if matches!(lim.parameter, "substrate_albedo" | "flake_reflectance") { &[".r", ".g", ".b"] } else { &[""] };
            for ch in channels {
                for (side, limit) in [("lower", lim.lo), ("upper", lim.hi)] {
                    let b = Binding { parameter: format!("{}{ch}", lim.parameter), side, limit, needed: limit };
                    let w = b.words();
                    assert!(!w.contains(" is at its "), "{} {side}: no words ({w})", b.parameter);
                    assert!(!w.contains('_'), "{} {side}: an engineering name in '{w}'", b.parameter);
                    let colour = match *ch {
                        ".r" => "red",
                        ".g" => "green",
                        ".b" => "blue",
                        _ => "",
                    };
                    assert!(w.contains(colour), "{} {side}: '{w}' does not name the colour", b.parameter);
                }
            }
        }
        let b = Binding { parameter: "flakes[1].delta".into(), side: "upper", limit: 0.19, needed: 0.3 };
        assert!(b.words().starts_with("flake population 2 cannot be more disordered"), "{}", b.words());
        let band = Binding { parameter: "substrate_albedo.400–450nm".into(), side: "upper", limit: 0.95, needed: 0.97 };
        assert_eq!(band.words(), "the base cannot be lighter at 400–450 nm: rutile white reflects at most 95 %");
        let json = serde_json::to_value(&b).unwrap();
        assert_eq!(json["words"], b.words());
        assert_eq!(json["parameter"], "flakes[1].delta");
    }
}
