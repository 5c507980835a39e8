//! Sparkle: discrete flakes as balls around the points of a jittered 3D grid (README "The paint
//! material").

use std::f64::consts::PI;

/// Parameters of the node tree's discrete flakes (sparkle), from the composition.
///
/// Flakes are balls of radius r around the points of Blender's Voronoi grid (one point uniform in
/// each cell, ρ cells per mm³), cut by the paint's surface: a cut is a disc of mean area ⅔πr²,
/// which is set to the flake area ⟨S⟩; discs per mm² are 2rρ (any stationary point process),
/// which is set to the visible flake density N. The area fraction f they cover is that of the
/// jittered grid, not of a Poisson process (whose 1 − e^{−N⟨S⟩} would be 20 % low at r ≈ 0.45
/// cells): [`jitter_coverage`] measures it once by Monte Carlo.
/// Inside a flake the narrow flake lobe is replaced by one glint of its colour ÷ f, roughness
/// `glint` × the lobe's, normal tilted by Gaussian slopes making up the rest of the lobe's
/// width, so that averaged over many flakes the glints give the lobe back.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Sparkle {
    /// Voronoi cells per metre (Blender units).
    pub cells_per_m: f64,
    /// Flake radius in cell units.
    pub radius_cells: f64,
    /// Area fraction f covered by flakes.
    pub coverage: f64,
    /// A glint's Beckmann α relative to the flake lobe's.
    pub glint: f64,
}

/// A glint's roughness relative to the lobe's: sharp enough to sparkle, broad enough that a few
/// thousand flakes average to the lobe.
pub const GLINT: f64 = 0.75;

pub fn sparkle(c: &crate::composition::Composition) -> Sparkle {
    let n = c.visible_flakes_per_mm2().max(1e-9); // per mm²
    let area = c.flake_area * 1e-6; // mm²
    let r = (1.5 * area / PI).sqrt(); // mm: ⅔πr² = ⟨S⟩
    let rho = n / (2.0 * r); // per mm³
    let cells_per_mm = rho.cbrt();
    let radius_cells = r * cells_per_mm;
    Sparkle { cells_per_m: cells_per_mm * 1e3, radius_cells, coverage: jitter_coverage(radius_cells), glint: GLINT }
}

/// Fraction of space within `r` (cell units) of the nearest point of a jittered grid (one point
/// uniform in each unit cell, as Blender's Voronoi texture with randomness 1): a table over
/// r ∈ [0, 1.5] by Monte Carlo (fixed seed, 40 000 points per entry, σ ≈ 0.0025), built once,
/// interpolated linearly.
pub fn jitter_coverage(r: f64) -> f64 {
    static TABLE: std::sync::OnceLock<Vec<f64>> = std::sync::OnceLock::new();
    const N: usize = 61;
    const R_MAX: f64 = 1.5;
    let table = TABLE.get_or_init(|| {
        let point = |c: [i64; 3]| {
            let mut h = crate::random::SplitMix64(
                (c[0] as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
                    ^ (c[1] as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
                    ^ (c[2] as u64).wrapping_mul(0x1656_67B1_9E37_79F9),
            );
            [c[0] as f64 + h.uniform(), c[1] as f64 + h.uniform(), c[2] as f64 + h.uniform()]
        };
        let mut rng = crate::random::SplitMix64(2004);
        let samples = 40_000;
        let mut nearest: Vec<f64> = (0..samples)
            .map(|_| {
                let x = [rng.range(0.0, 64.0), rng.range(0.0, 64.0), rng.range(0.0, 64.0)];
                let base = x.map(|v| v.floor() as i64);
                let mut best = f64::INFINITY;
                for dx in -1..=1 {
                    for dy in -1..=1 {
                        for dz in -1..=1 {
                            let p = point([base[0] + dx, base[1] + dy, base[2] + dz]);
                            best = best.min((0..3).map(|k| (p[k] - x[k]).powi(2)).sum::<f64>());
                        }
                    }
                }
                best.sqrt()
            })
            .collect();
        nearest.sort_by(|a, b| a.total_cmp(b));
        (0..N).map(|k| nearest.partition_point(|&d| d < R_MAX * k as f64 / (N - 1) as f64) as f64 / samples as f64).collect()
    });
    let x = (r / R_MAX).clamp(0.0, 1.0) * (N - 1) as f64;
    let k = (x.floor() as usize).min(N - 2);
    table[k] + (table[k + 1] - table[k]) * (x - k as f64)
}
