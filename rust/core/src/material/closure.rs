//! Cycles' Beckmann Glossy BSDF, written as Cycles computes it (the reference the Blender tests
//! check Cycles renders against).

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
pub(super) struct BeckmannGeom {
    tan2_h: f64,
    /// 1/(π cos⁴θh · 4 cos σ cos ϑ)
    scale: f64,
    tan_i: f64,
    tan_o: f64,
    valid: bool,
}

impl BeckmannGeom {
    pub(super) fn new(wi: [f64; 3], wo: [f64; 3]) -> BeckmannGeom {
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
    pub(super) fn with_anisotropy(wi: [f64; 3], wo: [f64; 3], aniso: f64) -> BeckmannGeom {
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

    /// [`beckmann`] at this geometry.
    #[inline]
    pub(super) fn eval(&self, alpha: f64) -> f64 {
        if !self.valid {
            return 0.0;
        }
        let a2 = alpha * alpha;
        let lambda = |t: f64| {
            if t <= 0.0 {
                return 0.0;
            }
            lambda_of(1.0 / (alpha * t))
        };
        (-self.tan2_h / a2).exp() * self.scale / a2 / (1.0 + lambda(self.tan_i) + lambda(self.tan_o))
    }
}
