//! Fresnel reflectance of a smooth dielectric interface, exact and unpolarised ([Ershov2004]
//! Sect. 5, the expression below Eq. 2), and its hemispherical average F(η) (Eq. 4).

use std::f64::consts::FRAC_PI_2;

/// Unpolarised Fresnel reflectance r_η for light arriving at polar angle ϑ (given as `cos_theta`,
/// in [0, 1]) on an interface with relative refractive index `eta` = n_transmitted / n_incident.
/// Returns 1 beyond the critical angle (total internal reflection, possible when `eta` < 1).
///
/// Written with cosines instead of the printed sin²/tan² form (same value, no 0/0 at normal
/// incidence): r = ½ (r_s² + r_p²), r_s = (cos ϑ − η cos ϑ̄)/(cos ϑ + η cos ϑ̄),
/// r_p = (η cos ϑ − cos ϑ̄)/(η cos ϑ + cos ϑ̄).
pub fn fresnel(cos_theta: f64, eta: f64) -> f64 {
    let c = cos_theta.clamp(0.0, 1.0);
    let sin2_t = (1.0 - c * c) / (eta * eta); // Snell, Eq. 2: sin ϑ̄ = sin ϑ / η
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let ct = (1.0 - sin2_t).sqrt();
    let rs = (c - eta * ct) / (c + eta * ct);
    let rp = (eta * c - ct) / (eta * c + ct);
    0.5 * (rs * rs + rp * rp)
}

/// Cosine of the refracted polar angle ϑ̄ for a direction of polar cosine `cos_theta` entering a
/// medium of relative index `eta` ≥ 1 (Eq. 2).
pub fn refracted_cos(cos_theta: f64, eta: f64) -> f64 {
    refracted_cos_at_least(cos_theta, eta, 0.0)
}

/// [`refracted_cos`] with cos²ϑ̄ held at `floor` or above (the preview's per-pixel directions
/// keep it away from 0, where a grazing ray would divide by it).
#[inline]
pub fn refracted_cos_at_least(cos_theta: f64, eta: f64, floor: f64) -> f64 {
    (1.0 - (1.0 - cos_theta * cos_theta) / (eta * eta)).max(floor).sqrt()
}

/// F(η) = ∫₀^{π/2} r_{1/η}(ϑ) sin 2ϑ dϑ (Eq. 4): the average reflectance, for diffuse light, of
/// the binder–air interface seen from inside the binder, total internal reflection included.
///
/// Beyond the critical angle ϑc (sin ϑc = 1/η) the integrand is sin 2ϑ, whose integral is
/// cos² ϑc in closed form; below it the smooth part is integrated by Gauss–Legendre quadrature in
/// the variable u = sin² ϑ (d u = sin 2ϑ dϑ), where r is smooth on [0, sin² ϑc] up to a square-root
/// end point, which a split near the end keeps at 1e-13.
pub fn average_fresnel_internal(eta: f64) -> f64 {
    let inv = 1.0 / eta;
    let u_c = (inv * inv).min(1.0); // sin² ϑc
    let tir = 1.0 - u_c; // ∫_{ϑc}^{π/2} sin 2ϑ dϑ = cos² ϑc
                         // ∫₀^{u_c} r(√(1−u)) du. Substitute u = u_c (1 − s²) so the √ end point becomes smooth.
    let f = |s: f64| {
        let u = u_c * (1.0 - s * s);
        let cos_t = (1.0 - u).max(0.0).sqrt();
        fresnel(cos_t, inv) * 2.0 * s * u_c
    };
    tir + gauss_legendre(f, 0.0, 1.0, 8)
}

const GL_X: [f64; 8] = [
    0.0950125098376374,
    0.2816035507792589,
    0.4580167776572274,
    0.6178762444026438,
    0.755_404_408_355_003,
    0.8656312023878318,
    0.9445750230732326,
    0.9894009349916499,
];
const GL_W: [f64; 8] = [
    0.1894506104550685,
    0.1826034150449236,
    0.1691565193950025,
    0.1495959888165767,
    0.1246289712555339,
    0.0951585116824928,
    0.0622535239386479,
    0.0271524594117541,
];

/// Visits the nodes and weights of composite Gauss–Legendre quadrature (16 nodes per panel,
/// `panels` equal panels on [a, b]), for integrating several functions on the same nodes.
pub fn gauss_legendre_nodes(a: f64, b: f64, panels: usize, mut visit: impl FnMut(f64, f64)) {
    let h = (b - a) / panels as f64;
    let half = 0.5 * h;
    for p in 0..panels {
        let mid = a + (p as f64 + 0.5) * h;
        for k in 0..8 {
            visit(mid - half * GL_X[k], GL_W[k] * half);
            visit(mid + half * GL_X[k], GL_W[k] * half);
        }
    }
}

/// Composite Gauss–Legendre quadrature of `f` (16 nodes per panel, `panels` panels on [a, b]).
pub fn gauss_legendre(f: impl Fn(f64) -> f64, a: f64, b: f64, panels: usize) -> f64 {
    let mut sum = 0.0;
    gauss_legendre_nodes(a, b, panels, |x, w| sum += w * f(x));
    sum
}

/// The hemispherical average of the *external* reflectance, ∫₀^{π/2} r_η(ϑ) sin 2ϑ dϑ.
pub fn average_fresnel_external(eta: f64) -> f64 {
    let f = |t: f64| fresnel(t.cos(), eta) * (2.0 * t).sin();
    gauss_legendre(f, 0.0, FRAC_PI_2, 16)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refraction_follows_snell() {
        // 60° into η = 1.5: sin ϑ̄ = sin 60° / 1.5 = 1/√3, cos ϑ̄ = √(2/3) (Eq. 2).
        // 1e-15 here and below: f64 rounding of a closed form (measured: equal).
        let c = refracted_cos(0.5, 1.5);
        assert!((c - (2.0f64 / 3.0).sqrt()).abs() < 1e-15, "cos ϑ̄ at 60° into η 1.5: {c}");
        assert_eq!(refracted_cos(1.0, 1.5), 1.0, "cos ϑ̄ at normal incidence");
        // Grazing into η = 1: cos ϑ̄ = 0, held at the floor's square root.
        assert_eq!(refracted_cos_at_least(0.0, 1.0, 0.01), 0.1, "floored cos ϑ̄ at grazing into η 1");
        assert!((refracted_cos_at_least(0.5, 1.5, 0.01) - c).abs() < 1e-15, "floored cos ϑ̄ above the floor");
    }

    #[test]
    fn normal_incidence_matches_closed_form() {
        for eta in [1.3f64, 1.45, 1.5, 1.6, 2.0] {
            let expect = ((eta - 1.0) / (eta + 1.0)).powi(2);
            // f64 rounding (measured ≤ 1.4e-17).
            assert!((fresnel(1.0, eta) - expect).abs() < 1e-15, "r_η(0) at η {eta}: {} vs {expect}", fresnel(1.0, eta));
            // The same from inside: r_{1/η}(0) is the same number.
            assert!((fresnel(1.0, 1.0 / eta) - expect).abs() < 1e-15, "r_1/η(0) at η {eta}: {} vs {expect}", fresnel(1.0, 1.0 / eta));
        }
    }

    #[test]
    fn brewster_angle_kills_p_polarisation() {
        // At Brewster's angle r_p = 0, so r = ½ r_s², r_s = cos(ϑ+ϑ̄)/… known closed form:
        // r_s = (1 − η²)/(1 + η²) at tan ϑ_B = η.
        let eta: f64 = 1.5;
        let theta_b = eta.atan();
        let rs = (1.0 - eta * eta) / (1.0 + eta * eta);
        // f64 rounding through cos(atan η) (measured: equal).
        assert!((fresnel(theta_b.cos(), eta) - 0.5 * rs * rs).abs() < 1e-14, "r at Brewster's angle: {}", fresnel(theta_b.cos(), eta));
    }

    #[test]
    fn total_internal_reflection_and_grazing() {
        assert_eq!(fresnel(0.5, 1.0 / 1.5), 1.0, "r at 60° inside glass"); // beyond ϑc = 41.8°
                                                                           // At grazing both polarisations reflect all (measured: exactly 1).
        assert!((fresnel(0.0, 1.5) - 1.0).abs() < 1e-12, "r at grazing: {}", fresnel(0.0, 1.5));
    }

    #[test]
    fn average_fresnel_of_binder() {
        // README "The model, and where it deviates from the paper" quotes F(1.45) ≈ 0.5645.
        // 5e-5: the README's figure is rounded to four decimals (measured 2.7e-6 from it).
        let f = average_fresnel_internal(1.45);
        assert!((f - 0.5645).abs() < 5e-5, "F(1.45) = {f} vs the README's 0.5645");
        // Identity between the inside and outside averages (Stokes/étendue):
        // 1 − F_int(η) = (1 − F_ext(η)) / η².
        for eta in [1.3, 1.45, 1.55, 1.8] {
            let lhs = 1.0 - average_fresnel_internal(eta);
            let rhs = (1.0 - average_fresnel_external(eta)) / (eta * eta);
            // Two 256-node quadratures of smooth integrands: measured ≤ 1.1e-16, so 1e-14.
            assert!((lhs - rhs).abs() < 1e-14, "1 − F_int vs (1 − F_ext)/η² at η {eta}: {lhs} vs {rhs}");
        }
    }
}
