//! Measurement geometries → directions in the local frame (z = paint normal, `wi` towards the
//! light, `wo` towards the viewer; README "The model, and where it deviates from the paper"). Angles in degrees at this boundary.

/// A direction is valid (strictly above the horizon) when its z exceeds this.
pub const HORIZON_EPS: f64 = 1e-9;

/// Specular-centred coordinates ([Ershov2004] Fig. 3): incidence σ, and the viewer at angle θ
/// from the mirror direction s, rotated by φ about s; φ = 0 tilts towards the normal and the light.
/// `wi = (sin σ, 0, cos σ)`, `s = (−sin σ, 0, cos σ)`, `e1 = (cos σ, 0, sin σ)`,
/// `wo = cos θ s + sin θ (cos φ e1 + sin φ y)`.
pub fn specular_centred(sigma_deg: f64, theta_deg: f64, phi_deg: f64) -> ([f64; 3], [f64; 3]) {
    let (ss, cs) = sigma_deg.to_radians().sin_cos();
    let (st, ct) = theta_deg.to_radians().sin_cos();
    let (sp, cp) = phi_deg.to_radians().sin_cos();
    let wi = [ss, 0.0, cs];
    let wo = [-ct * ss + st * cp * cs, st * sp, ct * cs + st * cp * ss];
    (wi, wo)
}

/// Spherical coordinates of both directions (polar angle from the normal, azimuth).
pub fn spherical(theta_i_deg: f64, phi_i_deg: f64, theta_o_deg: f64, phi_o_deg: f64) -> ([f64; 3], [f64; 3]) {
    (polar_dir(theta_i_deg, phi_i_deg), polar_dir(theta_o_deg, phi_o_deg))
}

fn polar_dir(theta_deg: f64, phi_deg: f64) -> [f64; 3] {
    let (st, ct) = theta_deg.to_radians().sin_cos();
    let (sp, cp) = phi_deg.to_radians().sin_cos();
    [st * cp, st * sp, ct]
}

/// Rusinkiewicz half/difference angles (radians) of an isotropic BRDF with φh = 0 → (wi, wo).
/// The half vector is h = (sin θh, 0, cos θh); the difference vector (sin θd cos φd,
/// sin θd sin φd, cos θd) is `wi` in the frame where h is the pole; `wo` is `wi` mirrored about h.
pub fn half_diff(theta_h: f64, theta_d: f64, phi_d: f64) -> ([f64; 3], [f64; 3]) {
    let (sh, ch) = theta_h.sin_cos();
    let (sd, cd) = theta_d.sin_cos();
    let (sp, cp) = phi_d.sin_cos();
    let d = [sd * cp, sd * sp, cd];
    // Rotate about y by θh: z → h.
    let wi = [ch * d[0] + sh * d[2], d[1], -sh * d[0] + ch * d[2]];
    let h = [sh, 0.0, ch];
    let k = 2.0 * (wi[0] * h[0] + wi[2] * h[2]);
    let wo = [k * h[0] - wi[0], -wi[1], k * h[2] - wi[2]];
    (wi, wo)
}

/// ∫ f(ω) dω over the upper hemisphere (z ≥ 0) by the midpoint rule, uniform in cos θ (`nc`
/// nodes) and φ (`np`): a reference for the tests' lobe integrals.
#[cfg(test)]
pub(crate) fn hemisphere_midpoint(nc: usize, np: usize, mut f: impl FnMut([f64; 3]) -> f64) -> f64 {
    let mut sum = 0.0;
    for i in 0..nc {
        let c = (i as f64 + 0.5) / nc as f64;
        let s = (1.0 - c * c).sqrt();
        for j in 0..np {
            let ph = 2.0 * std::f64::consts::PI * (j as f64 + 0.5) / np as f64;
            sum += f([s * ph.cos(), s * ph.sin(), c]);
        }
    }
    sum * 2.0 * std::f64::consts::PI / (nc * np) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
        a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    }

    #[test]
    fn specular_centred_conventions() {
        // θ is the angle from the mirror direction; φ = 0 tilts towards the normal and the light.
        let (wi, wo) = specular_centred(45.0, 0.0, 0.0);
        assert!((wo[0] + wi[0]).abs() < 1e-15 && (wo[2] - wi[2]).abs() < 1e-15);
        let (wi, wo) = specular_centred(30.0, 30.0, 0.0);
        assert!((wo[2] - 1.0).abs() < 1e-15, "φ = 0, θ = σ points at the normal: {wo:?}");
        let (_, wo) = specular_centred(30.0, 60.0, 0.0);
        assert!((dot(wo, wi) - 1.0).abs() < 1e-15, "θ = 2σ at φ = 0 is the light itself");
        let (_, wo) = specular_centred(30.0, 60.0, 180.0);
        assert!(wo[2].abs() < 1e-15, "φ = 180 tilts away, to the horizon at θ = 90 − σ");
        let (wi, wo) = specular_centred(20.0, 17.0, 73.0);
        let s = [-wi[0], -wi[1], wi[2]];
        assert!((dot(wo, s) - 17f64.to_radians().cos()).abs() < 1e-14);
        assert!((dot(wo, wo) - 1.0).abs() < 1e-14);
    }

    #[test]
    fn half_diff_round_trip() {
        let (th, td, pd) = (0.3_f64, 0.5_f64, 1.1_f64);
        let (wi, wo) = half_diff(th, td, pd);
        let h = [wi[0] + wo[0], wi[1] + wo[1], wi[2] + wo[2]];
        let n = dot(h, h).sqrt();
        assert!((h[2] / n - th.cos()).abs() < 1e-14);
        assert!((h[1] / n).abs() < 1e-14);
        assert!((dot(wi, [h[0] / n, h[1] / n, h[2] / n]) - td.cos()).abs() < 1e-14);
        assert!((dot(wi, wi) - 1.0).abs() < 1e-14 && (dot(wo, wo) - 1.0).abs() < 1e-14);
    }
}
