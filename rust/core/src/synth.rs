//! Synthetic measurements from the model: the paper's measurement grid, deterministic noise.
//! Used by the recovery tests, the benchmarks and the README's sample measurement.

use crate::geometry::{specular_centred, HORIZON_EPS};
use crate::measurement::{GeometryKind, Measurement, Sample};
use crate::model::Effective;
use crate::rgb::Rgb;

/// The measurement grid of [Ershov2004] Sect. 8.1: 7 σ × 5 φ × 28 θ = 980 directions.
pub const PAPER_SIGMA: [f64; 7] = [0.0, 10.0, 20.0, 30.0, 45.0, 60.0, 90.0];
pub const PAPER_PHI: [f64; 5] = [0.0, 45.0, 90.0, 135.0, 180.0];
pub const PAPER_THETA: [f64; 28] = [
    0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0, 55.0, 60.0, 65.0, 70.0, 75.0,
    80.0, 85.0, 90.0, 180.0,
];

/// All 980 grid geometries (σ, θ, φ) in degrees, in file order (σ, then φ, then θ).
pub fn paper_grid() -> Vec<[f64; 3]> {
    let mut g = Vec::with_capacity(980);
    for &s in &PAPER_SIGMA {
        for &p in &PAPER_PHI {
            for &t in &PAPER_THETA {
                g.push([s, t, p]);
            }
        }
    }
    g
}

pub use crate::random::SplitMix64;

/// The model sampled at the valid directions of the paper's grid, each value multiplied by
/// (1 + `noise`·N(0, 1)) with a generator seeded by `seed` (noise = 0.01 is 1 % noise).
pub fn paper_grid_measurement(paint: &Effective, noise: f64, seed: u64) -> Measurement {
    sample_grid(&paper_grid(), |wi, wo| paint.eval(wi, wo), noise, seed)
}

/// Any BRDF sampled on specular-centred geometries, invalid ones left out.
pub fn sample_grid(grid: &[[f64; 3]], brdf: impl Fn([f64; 3], [f64; 3]) -> Rgb, noise: f64, seed: u64) -> Measurement {
    let mut rng = SplitMix64(seed);
    let mut samples = Vec::new();
    for (k, g) in grid.iter().enumerate() {
        let (wi, wo) = specular_centred(g[0], g[1], g[2]);
        if wi[2] <= HORIZON_EPS || wo[2] <= HORIZON_EPS {
            continue;
        }
        let mut v = brdf(wi, wo);
        for c in 0..3 {
            v[c] *= (1.0 + noise * rng.normal()).max(0.0);
        }
        samples.push(Sample { wi, wo, value: v, coords: [g[0], g[1], g[2], 0.0], origin: k + 1 });
    }
    let total_valid = samples.len();
    Measurement {
        kind: GeometryKind::SpecularCentred,
        samples,
        source: "synthetic".into(),
        sha256: String::new(),
        dropped_invalid: 0,
        total_valid,
    }
}

/// The built-in reference paint of the demo and the README: a red metallic (a_eff (0.30, 0.08,
/// 0.05), R_eff (0.20, 0.12, 0.05), √δ = 6°, η = 1.5, w = 0.05), the Blender fidelity baseline.
pub fn sample_paint() -> Effective {
    Effective {
        a_eff: Rgb([0.30, 0.08, 0.05]),
        r_eff: Rgb([0.20, 0.12, 0.05]),
        delta: 6f64.to_radians().powi(2),
        eta: 1.5,
        w: 0.05,
        flakes: crate::flakes::FlakeShape::SINGLE,
    }
}

/// Name of [`sample_paint`].
pub const SAMPLE_PAINT_NAME: &str = "sample-red-metallic";
