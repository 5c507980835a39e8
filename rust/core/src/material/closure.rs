//! Cycles' Beckmann Glossy BSDF, written as Cycles computes it (the reference the Blender tests
//! check Cycles renders against).

use super::fidelity::FURNACE_NODES;
use crate::fit::lanes::Lanes;
use std::f64::consts::PI;

/// Cycles' rational approximation of the Beckmann Λ at a = 1/(α tan θ) (0 for a ≥ 1.6).
#[inline]
fn lambda_of(a: f64) -> f64 {
    if a < 1.6 {
        (1.0 - 1.259 * a + 0.396 * a * a) / (3.535 * a + 2.181 * a * a)
    } else {
        0.0
    }
}

/// Cycles' Beckmann microfacet BSDF (Glossy BSDF, `distribution = 'BECKMANN'`, Fresnel 1):
/// D G₂ / (4 cos σ cos ϑ), D = exp(−tan²θh/α²)/(π α² cos⁴θh), G₂ = 1/(1 + Λ(wi) + Λ(wo)) with
/// Cycles' rational approximation of the Beckmann Λ; α = roughness².
pub fn beckmann(wi: [f64; 3], wo: [f64; 3], alpha: f64) -> f64 {
    let (ci, co) = (wi[2], wo[2]);
    if ci <= 0.0 || co <= 0.0 {
        return 0.0;
    }
    let h = [wi[0] + wo[0], wi[1] + wo[1], wi[2] + wo[2]];
    let hl = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt();
    let ch = h[2] / hl;
    let a2 = alpha * alpha;
    let c2 = ch * ch;
    let tan2 = (1.0 - c2) / c2;
    let d = (-tan2 / a2).exp() / (PI * a2 * c2 * c2);
    let lambda = |c: f64| {
        let t2 = (1.0 - c * c).max(0.0) / (c * c);
        if t2 <= 0.0 {
            return 0.0;
        }
        lambda_of(1.0 / (alpha * t2.sqrt()))
    };
    let g = 1.0 / (1.0 + lambda(ci) + lambda(co));
    d * g / (4.0 * ci * co)
}

/// Cycles' anisotropic Beckmann Glossy BSDF with the tangent T = the view direction `wo`
/// (the node tree feeds `Geometry → Incoming` to the Tangent socket), anisotropy `aniso` ≥ 0:
/// Cycles builds the frame Y = normalize(N × T), X = Y × N (so X is `wo` projected onto the
/// surface) and sets α_x = α(1 − a), α_y = α/(1 − a) (a clamped to 0.99; isotropic for
/// |a| ≤ 1e-4). Then D = exp(−(h_x²/α_x² + h_y²/α_y²)/h_z²)/(π α_x α_y h_z⁴) and the Smith Λ of
/// each direction v at α² tan²θ → (α_x² v_x² + α_y² v_y²)/v_z², Cycles' rational Beckmann Λ.
pub fn beckmann_aniso(wi: [f64; 3], wo: [f64; 3], alpha: f64, aniso: f64) -> f64 {
    let a = aniso.clamp(-0.99, 0.99);
    let t = (wo[0] * wo[0] + wo[1] * wo[1]).sqrt();
    if a.abs() <= 1e-4 || t <= 0.0 {
        return beckmann(wi, wo, alpha);
    }
    let (ci, co) = (wi[2], wo[2]);
    if ci <= 0.0 || co <= 0.0 {
        return 0.0;
    }
    // Cycles' setup saturates both roughnesses.
    let (ax, ay) = if a >= 0.0 { (alpha * (1.0 - a), alpha / (1.0 - a)) } else { (alpha / (1.0 + a), alpha * (1.0 + a)) };
    let (ax, ay) = (ax.clamp(0.0, 1.0), ay.clamp(0.0, 1.0));
    let (xx, xy) = (wo[0] / t, wo[1] / t);
    let local = |v: [f64; 3]| (v[0] * xx + v[1] * xy, -v[0] * xy + v[1] * xx, v[2]);
    let h = [wi[0] + wo[0], wi[1] + wo[1], wi[2] + wo[2]];
    let hl = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt();
    let (hx, hy, hz) = local([h[0] / hl, h[1] / hl, h[2] / hl]);
    let d = (-((hx / ax).powi(2) + (hy / ay).powi(2)) / (hz * hz)).exp() / (PI * ax * ay * hz.powi(4));
    let lambda = |v: [f64; 3]| {
        let (vx, vy, vz) = local(v);
        let s = ((ax * vx).powi(2) + (ay * vy).powi(2)).sqrt() / vz;
        if s <= 0.0 {
            0.0
        } else {
            lambda_of(1.0 / s)
        }
    };
    d / (1.0 + lambda(wi) + lambda(wo)) / (4.0 * ci * co)
}

/// The parts of [`beckmann`] that do not depend on α, for evaluating many roughnesses.
#[derive(Debug, Clone, Copy)]
struct BeckmannGeom {
    tan2_h: f64,
    /// 1/(π cos⁴θh · 4 cos σ cos ϑ)
    scale: f64,
    tan_i: f64,
    tan_o: f64,
    valid: bool,
}

impl BeckmannGeom {
    fn new(wi: [f64; 3], wo: [f64; 3]) -> BeckmannGeom {
        let (ci, co) = (wi[2], wo[2]);
        if ci <= 0.0 || co <= 0.0 {
            return BeckmannGeom { tan2_h: 0.0, scale: 0.0, tan_i: 0.0, tan_o: 0.0, valid: false };
        }
        let h = [wi[0] + wo[0], wi[1] + wo[1], wi[2] + wo[2]];
        let c2 = h[2] * h[2] / (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]);
        let tan = |c: f64| ((1.0 - c * c).max(0.0)).sqrt() / c;
        BeckmannGeom { tan2_h: (1.0 - c2) / c2, scale: 1.0 / (PI * c2 * c2 * 4.0 * ci * co), tan_i: tan(ci), tan_o: tan(co), valid: true }
    }
    /// The parts of [`beckmann_aniso`] that do not depend on α: the isotropic geometry with each
    /// squared tangent taken in the stretched frame (α_x = α(1 − a), α_y = α/(1 − a), so α_x α_y = α²),
    /// for roughnesses Cycles does not saturate (α_x, α_y ≤ 1: the table's fit keeps them there).
    fn with_anisotropy(wi: [f64; 3], wo: [f64; 3], aniso: f64) -> BeckmannGeom {
        let a = aniso.clamp(-0.99, 0.99);
        if a.abs() <= 1e-4 {
            return BeckmannGeom::new(wi, wo);
        }
        let mut g = BeckmannGeom::new(wi, wo);
        let t = (wo[0] * wo[0] + wo[1] * wo[1]).sqrt();
        if !g.valid || t <= 0.0 {
            return g;
        }
        // The frame: X along wo's projection, Y = N × X.
        let (xx, xy) = (wo[0] / t, wo[1] / t);
        let local = |v: [f64; 3]| (v[0] * xx + v[1] * xy, -v[0] * xy + v[1] * xx, v[2]);
        // α_x/α = 1 − a and α_y/α = 1/(1 − a) for a ≥ 0; (1/(1 + a), 1 + a) for a < 0.
        let (sx, sy) = if a >= 0.0 { (1.0 - a, 1.0 / (1.0 - a)) } else { (1.0 / (1.0 + a), 1.0 + a) };
        let h = [wi[0] + wo[0], wi[1] + wo[1], wi[2] + wo[2]];
        let (hx, hy, hz) = local(h);
        g.tan2_h = ((hx / sx).powi(2) + (hy / sy).powi(2)) / (hz * hz);
        let stretched_tan = |v: [f64; 3]| {
            let (vx, vy, vz) = local(v);
            ((sx * vx).powi(2) + (sy * vy).powi(2)).sqrt() / vz
        };
        g.tan_i = stretched_tan(wi);
        g.tan_o = stretched_tan(wo);
        g
    }
}

/// [`BeckmannGeom`] for many light directions at one view, held by field (structure of arrays)
/// and evaluated four at a time (`wide::f64x4`): the table's fit evaluates each lobe it tries at
/// every probe of a view.
pub(super) struct BeckmannBatch {
    tan2_h: Vec<f64>,
    /// 1/(π cos⁴θh · 4 cos σ cos ϑ); 0 where either direction is below the horizon.
    scale: Vec<f64>,
    /// 1/tan θ of the light and of the view (∞ at the normal, where Λ = 0).
    inv_tan_i: Vec<f64>,
    inv_tan_o: Vec<f64>,
}

impl BeckmannBatch {
    /// The geometry of Cycles' anisotropic Beckmann lobe ([`beckmann_aniso`]'s, `aniso` with the
    /// view as the tangent) for each light in `lights` and the view `wo`.
    pub(super) fn new(lights: &[[f64; 3]], wo: [f64; 3], aniso: f64) -> BeckmannBatch {
        let n = lights.len().div_ceil(4) * 4;
        let mut b = BeckmannBatch { tan2_h: vec![0.0; n], scale: vec![0.0; n], inv_tan_i: vec![0.0; n], inv_tan_o: vec![0.0; n] };
        for (k, &wi) in lights.iter().enumerate() {
            let g = BeckmannGeom::with_anisotropy(wi, wo, aniso);
            if g.valid {
                b.tan2_h[k] = g.tan2_h;
                b.scale[k] = g.scale;
                b.inv_tan_i[k] = if g.tan_i > 0.0 { 1.0 / g.tan_i } else { f64::INFINITY };
                b.inv_tan_o[k] = if g.tan_o > 0.0 { 1.0 / g.tan_o } else { f64::INFINITY };
            }
        }
        b
    }

    /// Cycles' Beckmann lobe of roughness α at each of the first `len` lights given to
    /// [`BeckmannBatch::new`].
    pub(super) fn eval(&self, alpha: f64, len: usize) -> Vec<f64> {
        let mut out = beckmann_batch(self, alpha);
        out.truncate(len);
        out
    }
}

lanes_dispatch! {
    /// [`BeckmannBatch::eval`] at every (padded) light, four at a time: 256-bit on AVX2, the same
    /// bits on SSE2 (it took a fifth of a table fit's time).
    fn beckmann_batch / beckmann_batch_avx2 (b: &BeckmannBatch, alpha: f64) -> Vec<f64> = beckmann_batch_with
}

#[inline(always)]
fn beckmann_batch_with<V: Lanes>(b: &BeckmannBatch, alpha: f64) -> Vec<f64> {
    let s = V::splat;
    let (inv_a, inv_a2) = (s(1.0 / alpha), s(1.0 / (alpha * alpha)));
    let lambda = |inv_t: V| {
        let a = inv_t * inv_a;
        let l = (s(1.0) - s(1.259) * a + s(0.396) * a * a) / (s(3.535) * a + s(2.181) * a * a);
        a.select_lt(s(1.6), l, s(0.0))
    };
    let mut out = Vec::with_capacity(b.scale.len());
    for (((t2, sc), ti), to) in
        b.tan2_h.chunks_exact(4).zip(b.scale.chunks_exact(4)).zip(b.inv_tan_i.chunks_exact(4)).zip(b.inv_tan_o.chunks_exact(4))
    {
        let d = (-V::load(t2) * inv_a2).exp() * V::load(sc) * inv_a2;
        let g = s(1.0) + lambda(V::load(ti)) + lambda(V::load(to));
        out.extend_from_slice(&(d / g).to_array());
    }
    out
}

const ALB_NC: usize = 33;
const ALB_NA: usize = 19;
const ALB_NR: usize = 25;
const ALB_ALPHA: (f64, f64) = (1e-3, 1.0);

fn alb_cos(i: usize) -> f64 {
    0.02 + 0.98 * i as f64 / (ALB_NC - 1) as f64
}

fn alb_aniso(j: usize) -> f64 {
    -0.9 + 1.8 * j as f64 / (ALB_NA - 1) as f64
}

fn alb_alpha(k: usize) -> f64 {
    ALB_ALPHA.0 * (ALB_ALPHA.1 / ALB_ALPHA.0).powf(k as f64 / (ALB_NR - 1) as f64)
}

/// The directional albedo of Cycles' anisotropic Beckmann lobe (tangent the view, as in
/// [`beckmann_aniso`]): ∫ f cos σ dωi at view cosine `cos_view` (clamped to 0.02–1), roughness
/// α (10⁻³–1) and anisotropy `aniso` (±0.9), interpolated in a table computed once per process
/// (33 view cosines × 19 anisotropies × 25 roughnesses by `fidelity::mirror_quadrature`, ≈ 80 ms):
/// what the closure reflects of a uniform world, which the table's fit matches to the model's.
pub(super) fn beckmann_albedo(cos_view: f64, alpha: f64, aniso: f64) -> f64 {
    use std::sync::OnceLock;
    static TABLE: OnceLock<Vec<f64>> = OnceLock::new();
    let t = TABLE.get_or_init(|| {
        let mut t = vec![0.0; ALB_NC * ALB_NA * ALB_NR];
        for i in 0..ALB_NC {
            let c = alb_cos(i);
            let wo = [(1.0 - c * c).sqrt(), 0.0, c];
            let (dirs, weights) = super::fidelity::mirror_quadrature(wo, FURNACE_NODES.0, FURNACE_NODES.1, true);
            for j in 0..ALB_NA {
                let batch = BeckmannBatch::new(&dirs, wo, alb_aniso(j));
                for k in 0..ALB_NR {
                    let v = batch.eval(alb_alpha(k), dirs.len());
                    t[(i * ALB_NA + j) * ALB_NR + k] = v.iter().zip(&weights).map(|(a, b)| a * b).sum();
                }
            }
        }
        t
    });
    let x = ((cos_view.clamp(0.02, 1.0) - 0.02) / 0.98 * (ALB_NC - 1) as f64).clamp(0.0, (ALB_NC - 1) as f64);
    let y = ((aniso.clamp(-0.9, 0.9) + 0.9) / 1.8 * (ALB_NA - 1) as f64).clamp(0.0, (ALB_NA - 1) as f64);
    let z = ((alpha.clamp(ALB_ALPHA.0, ALB_ALPHA.1) / ALB_ALPHA.0).ln() / (ALB_ALPHA.1 / ALB_ALPHA.0).ln() * (ALB_NR - 1) as f64)
        .clamp(0.0, (ALB_NR - 1) as f64);
    let (i, j, k) = ((x as usize).min(ALB_NC - 2), (y as usize).min(ALB_NA - 2), (z as usize).min(ALB_NR - 2));
    let (fx, fy, fz) = (x - i as f64, y - j as f64, z - k as f64);
    let mut v = 0.0;
    for (di, wx) in [(0, 1.0 - fx), (1, fx)] {
        for (dj, wy) in [(0, 1.0 - fy), (1, fy)] {
            for (dk, wz) in [(0, 1.0 - fz), (1, fz)] {
                v += wx * wy * wz * t[((i + di) * ALB_NA + j + dj) * ALB_NR + k + dk];
            }
        }
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use wide::f64x4;

    #[test]
    fn the_batch_computes_cycles_beckmann_lobe() {
        // Every light of a view's hemisphere, the normal and the horizon included, against the
        // reference [`beckmann_aniso`]: isotropic and stretched either way, narrow to rough.
        let mut lights = vec![[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.3, 0.2, -0.1]];
        for i in 0..13 {
            for j in 0..9 {
                let (t, p) = ((3.0 + 7.0 * i as f64).to_radians(), (40.0 * j as f64).to_radians());
                lights.push([t.sin() * p.cos(), t.sin() * p.sin(), t.cos()]);
            }
        }
        for view in [0.0f64, 20.0, 55.0, 80.0] {
            let v = view.to_radians();
            let wo = [v.sin(), 0.0, v.cos()];
            for a in [0.0, 0.4, -0.3] {
                let batch = BeckmannBatch::new(&lights, wo, a);
                for alpha in [0.02, 0.15, 0.6] {
                    // The SSE2 way and the way this CPU takes (AVX2 where it has it): the same bits.
                    let (sse2, here) = (beckmann_batch_with::<f64x4>(&batch, alpha), beckmann_batch(&batch, alpha));
                    assert!(sse2.iter().zip(&here).all(|(x, y)| x.to_bits() == y.to_bits()));
                    for (wi, got) in lights.iter().zip(batch.eval(alpha, lights.len())) {
                        let want = beckmann_aniso(*wi, wo, alpha, a);
                        assert!((got - want).abs() <= 1e-12 * (1.0 + want), "view {view}, a {a}, α {alpha}, wi {wi:?}: {got} vs {want}");
                    }
                }
            }
        }
    }

    #[test]
    fn the_albedo_table_is_the_lobe_integrated_over_the_hemisphere() {
        // Against an independent quadrature of the reference lobe (uniform in cos σ and φ,
        // 1200 × 720 nodes) for lobes that grid resolves, and → 1 for a narrow lobe at a
        // moderate view (G₂ → 1, all of the lobe above the horizon).
        for (view, alpha, a) in
            [(0.0f64, 0.3, 0.0), (45.0, 0.2, 0.0), (60.0, 0.45, 0.5), (75.0, 0.3, -0.4), (84.0, 0.6, 0.0), (30.0, 0.9, 0.0)]
        {
            let v = view.to_radians();
            let wo = [v.sin(), 0.0, v.cos()];
            let want = crate::geometry::hemisphere_midpoint(1200, 720, |wi| beckmann_aniso(wi, wo, alpha, a) * wi[2]);
            let got = beckmann_albedo(v.cos(), alpha, a);
            assert!((got - want).abs() < 0.01 * want + 2e-3, "view {view}, α {alpha}, a {a}: table {got:.4}, quadrature {want:.4}");
        }
        let narrow = beckmann_albedo(45f64.to_radians().cos(), 0.002, 0.0);
        assert!((narrow - 1.0).abs() < 0.01, "a narrow lobe at 45°: {narrow}");
    }
}
