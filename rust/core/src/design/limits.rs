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
