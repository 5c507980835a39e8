//! What instruments would read from a paint: multi-angle colour (CIELAB at the aspecular angles
//! of ASTM E2194 / E2539), the flop index, ISO 2813 gloss units, and CIEDE2000 differences.
//!
//! Deviations and simplifications, named:
//! - Colour is RGB (linear Rec.709), not spectral, so CIELAB is computed from the RGB reflectance
//!   factor through the Rec.709 → XYZ matrix of IEC 61966-2-1 with the white point taken as the
//!   XYZ of RGB (1, 1, 1) (D65). A true 10° observer needs spectra; with RGB paints the observer
//!   cannot be chosen, and a perfect white reads L* = 100, a* = b* = 0 as it must.
//! - Gloss: the receptor apertures of ISO 2813 are integrated over (the source is taken as
//!   collimated). The binder's specular reflection enters with the flux of a reflector,
//!   r_η(σ) per unit irradiance: the gloss lobe of Eq. 1 as printed reflects r_η(σ)·cos σ
//!   (README "The model, and where it deviates from the paper"), which no gloss meter would see, so the gloss term is divided by cos σ
//!   here. Shade and glitter enter as the model gives them.

use crate::fresnel::{fresnel, gauss_legendre_nodes};
use crate::geometry::specular_centred;
use crate::model::{fresnel_entering, Effective};
use crate::rgb::{Rgb, LUMA};
use serde::{Deserialize, Serialize};
use wide::f64x4;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Lab {
    pub l: f64,
    pub a: f64,
    pub b: f64,
}

/// Linear Rec.709 RGB → CIE XYZ (D65), IEC 61966-2-1.
pub fn rgb_to_xyz(c: Rgb) -> [f64; 3] {
    let [r, g, b] = c.0;
    [0.4124564 * r + 0.3575761 * g + 0.1804375 * b, LUMA[0] * r + LUMA[1] * g + LUMA[2] * b, 0.0193339 * r + 0.1191920 * g + 0.9503041 * b]
}

/// CIELAB of a reflectance factor given in linear RGB (1 = the perfect white diffuser).
pub fn lab_of_reflectance(c: Rgb) -> Lab {
    crate::colorimetry::xyz_to_lab(rgb_to_xyz(c), rgb_to_xyz(Rgb::splat(1.0)))
}

/// CIEDE2000 colour difference (CIE 142-2001; the implementation notes of Sharma, Wu, Dalal
/// 2005), with k_L = k_C = k_H = 1.
pub fn ciede2000(x: Lab, y: Lab) -> f64 {
    let [l, c, h] = ciede2000_terms(x, y);
    (l * l + c * c + h * h).sqrt()
}

/// CIEDE2000 as three terms whose squares add up to ΔE00²: ΔL'/S_L, ΔC'/S_C + ½R_T ΔH'/S_H and
/// √(1 − R_T²/4) ΔH'/S_H (the rotation term R_T (ΔC'/S_C)(ΔH'/S_H) completed to a square;
/// |R_T| ≤ 2, so the root is real). A least-squares fit of ΔE00 uses them as its residuals:
/// unlike ΔE00 itself they are smooth where two colours meet.
pub fn ciede2000_terms(x: Lab, y: Lab) -> [f64; 3] {
    use std::f64::consts::PI;
    let deg = PI / 180.0;
    let c1 = x.a.hypot(x.b);
    let c2 = y.a.hypot(y.b);
    let cbar = 0.5 * (c1 + c2);
    let c7 = cbar.powi(7);
    let g = 0.5 * (1.0 - (c7 / (c7 + 25f64.powi(7))).sqrt());
    let (a1, a2) = ((1.0 + g) * x.a, (1.0 + g) * y.a);
    let (cp1, cp2) = (a1.hypot(x.b), a2.hypot(y.b));
    let hue = |b: f64, a: f64| if b == 0.0 && a == 0.0 { 0.0 } else { b.atan2(a).rem_euclid(2.0 * PI) };
    let (h1, h2) = (hue(x.b, a1), hue(y.b, a2));
    let dl = y.l - x.l;
    let dc = cp2 - cp1;
    let dh = if cp1 * cp2 == 0.0 {
        0.0
    } else {
        let d = h2 - h1;
        if d > PI {
            d - 2.0 * PI
        } else if d < -PI {
            d + 2.0 * PI
        } else {
            d
        }
    };
    let dhh = 2.0 * (cp1 * cp2).sqrt() * (0.5 * dh).sin();
    let lbar = 0.5 * (x.l + y.l);
    let cpbar = 0.5 * (cp1 + cp2);
    let hbar = if cp1 * cp2 == 0.0 {
        h1 + h2
    } else if (h1 - h2).abs() <= PI {
        0.5 * (h1 + h2)
    } else if h1 + h2 < 2.0 * PI {
        0.5 * (h1 + h2 + 2.0 * PI)
    } else {
        0.5 * (h1 + h2 - 2.0 * PI)
    };
    let t = 1.0 - 0.17 * (hbar - 30.0 * deg).cos() + 0.24 * (2.0 * hbar).cos() + 0.32 * (3.0 * hbar + 6.0 * deg).cos()
        - 0.20 * (4.0 * hbar - 63.0 * deg).cos();
    let d_theta = 30.0 * deg * (-((hbar / deg - 275.0) / 25.0).powi(2)).exp();
    let cp7 = cpbar.powi(7);
    let rc = 2.0 * (cp7 / (cp7 + 25f64.powi(7))).sqrt();
    let l50 = (lbar - 50.0).powi(2);
    let sl = 1.0 + 0.015 * l50 / (20.0 + l50).sqrt();
    let sc = 1.0 + 0.045 * cpbar;
    let sh = 1.0 + 0.015 * cpbar * t;
    let rt = -(2.0 * d_theta).sin() * rc;
    let (c, h) = (dc / sc, dhh / sh);
    [dl / sl, c + 0.5 * rt * h, (1.0 - 0.25 * rt * rt).max(0.0).sqrt() * h]
}

/// Illumination angle of multi-angle spectrophotometers, degrees from the normal.
pub const ILLUMINATION_DEG: f64 = 45.0;
/// Aspecular angles (degrees; positive towards the illuminator) of ASTM E2194 / E2539.
pub const ASPECULAR_DEG: [f64; 6] = [-15.0, 15.0, 25.0, 45.0, 75.0, 110.0];

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AngleReading {
    pub aspecular_deg: f64,
    /// Reflectance factor π·BRDF, linear RGB.
    pub reflectance: Rgb,
    pub lab: Lab,
}

/// Multi-angle colour: CIELAB of π·BRDF at 45° illumination and each aspecular angle
/// (specular-centred θ = |γ|, φ = 0 towards the illuminator, 180 away; README "The model, and where it deviates from the paper").
pub fn multi_angle(p: &Effective) -> Vec<AngleReading> {
    ASPECULAR_DEG
        .iter()
        .map(|&g| {
            let (wi, wo) = specular_centred(ILLUMINATION_DEG, g.abs(), if g > 0.0 { 0.0 } else { 180.0 });
            let reflectance = p.eval(wi, wo) * std::f64::consts::PI;
            AngleReading { aspecular_deg: g, reflectance, lab: lab_of_reflectance(reflectance) }
        })
        .collect()
}

/// Flop index FI = 2.69 (L*15 − L*110)^1.11 / (L*45)^0.86 (X-Rite). For L*15 < L*110 the sign is
/// kept: −2.69 |ΔL*|^1.11 / L*45^0.86.
pub fn flop_index(readings: &[AngleReading]) -> f64 {
    let l_at = |g: f64| readings.iter().find(|r| r.aspecular_deg == g).map_or(f64::NAN, |r| r.lab.l);
    let d = l_at(15.0) - l_at(110.0);
    2.69 * d.signum() * d.abs().powf(1.11) / l_at(45.0).max(1e-9).powf(0.86)
}

/// ISO 2813 geometries: incidence (degrees) and the receptor aperture's full angular widths in
/// and perpendicular to the plane of incidence (degrees).
pub const GLOSS_GEOMETRIES: [(f64, f64, f64); 3] = [(20.0, 1.8, 3.6), (60.0, 4.4, 11.7), (85.0, 4.0, 6.0)];
/// Refractive index of the black glass standard (100 GU at every geometry).
pub const BLACK_GLASS_INDEX: f64 = 1.567;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GlossReading {
    pub incidence_deg: f64,
    pub gloss_units: f64,
}

/// Nodes and weights of 4-point Gauss–Legendre on [−1, 1] (positive half).
const GL4_X: [f64; 2] = [0.3399810435848563, 0.8611363115940526];
const GL4_W: [f64; 2] = [0.6521451548625461, 0.3478548451374538];

/// Up to 24 (node, weight) pairs on an axis of the aperture.
struct AxisNodes {
    n: usize,
    v: [(f64, f64); 24],
}

impl AxisNodes {
    fn push(&mut self, x: f64, w: f64) {
        self.v[self.n] = (x, w);
        self.n += 1;
    }
    fn gl4(&mut self, lo: f64, hi: f64, scale: f64) {
        let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
        for k in 0..2 {
            self.push(mid - half * GL4_X[k], scale * half * GL4_W[k]);
            self.push(mid + half * GL4_X[k], scale * half * GL4_W[k]);
        }
    }
    /// [−h, h] for a lobe of width `w` at 0: 16 nodes on [−c, c], c = min(6w, 0.9h), and 4 on
    /// each side. With `half`, only x ≥ 0 with doubled weights (for an integrand even in x).
    fn lobe(h: f64, w: f64, half: bool) -> AxisNodes {
        let mut a = AxisNodes { n: 0, v: [(0.0, 0.0); 24] };
        let c = (6.0 * w).min(0.9 * h);
        let scale = if half { 2.0 } else { 1.0 };
        if !half {
            a.gl4(-h, -c, 1.0);
        }
        gauss_legendre_nodes(-c, c, 1, |x, wt| {
            if !half {
                a.push(x, wt);
            } else if x > 0.0 {
                a.push(x, scale * wt);
            }
        });
        a.gl4(c, h, scale);
        a
    }
    /// [−h, h] (or [0, h] doubled) for a smooth integrand: 4 nodes.
    fn smooth(h: f64, half: bool) -> AxisNodes {
        let mut a = AxisNodes { n: 0, v: [(0.0, 0.0); 24] };
        if half {
            a.gl4(0.0, h, 2.0);
        } else {
            a.gl4(-h, h, 1.0);
        }
        a
    }
    fn iter(&self) -> impl Iterator<Item = &(f64, f64)> {
        self.v[..self.n].iter()
    }
}

/// Specular gloss in gloss units at the three ISO 2813 geometries (see the module notes).
/// The aperture integral is split: the gloss lobe (sharp, width w) on nodes concentrated at the
/// mirror direction, the coloured terms (smooth over an aperture) on a 4 × 4 rule; the plane of
/// incidence is a mirror plane of the model, so only half the aperture across it is visited.
pub fn gloss_units(p: &Effective) -> Vec<GlossReading> {
    (0..GLOSS_GEOMETRIES.len()).map(|k| gloss_unit(p, k)).collect()
}

/// [`gloss_units`] at one ISO 2813 geometry (`k` indexes [`GLOSS_GEOMETRIES`]: 0 = 20°, 1 = 60°,
/// 2 = 85°), for a solver that needs one.
pub fn gloss_unit(p: &Effective, k: usize) -> GlossReading {
    let at = |&(sigma, along, across): &(f64, f64, f64)| {
        let s = sigma.to_radians();
        let (wi, mirror) = specular_centred(sigma, 0.0, 0.0);
        let e1 = [s.cos(), 0.0, s.sin()];
        let cos_sigma = wi[2];
        // ∫ over the aperture of BRDF cos ϑ dω, the aperture a rectangle in (α in plane,
        // β across): wo = cos β (cos α s + sin α e1) + sin β y, dω = cos β dα dβ.
        let (ha, hb) = ((0.5 * along).to_radians(), (0.5 * across).to_radians());
        let wo_at = |alpha: f64, beta: f64| {
            let (sa, ca) = alpha.sin_cos();
            let (sb, cb) = beta.sin_cos();
            ([cb * (ca * mirror[0] + sa * e1[0]), sb, cb * (ca * mirror[2] + sa * e1[2])], ca * cb, cb)
        };
        let (inv_w2, norm) = (1.0 / (p.w * p.w), 1.0 / (2.0 * std::f64::consts::PI * p.w * p.w));
        let mut flux = 0.0;
        // The gloss lobe: r_η(θd) exp((cos Θ − 1)/w²)/(2πw²), cos Θ = wo · mirror = cos α cos β.
        let (na, nb) = (AxisNodes::lobe(ha, p.w, false), AxisNodes::lobe(hb, p.w, true));
        // Four β nodes at a time (f64x4); padding nodes carry weight 0.
        let lanes = nb.n.div_ceil(4);
        // Only cos β: sin β enters through wo_y alone, which wi (in the x–z plane) does not see.
        let (mut cbv, mut wbv) = ([[1.0; 4]; 6], [[0.0; 4]; 6]);
        for (k, &(beta, wb)) in nb.iter().enumerate() {
            let cb = beta.cos();
            (cbv[k / 4][k % 4], wbv[k / 4][k % 4]) = (cb, wb * cb);
        }
        let (eta, inv_eta) = (f64x4::splat(p.eta), f64x4::splat(1.0 / p.eta));
        let (one, half, zero) = (f64x4::splat(1.0), f64x4::splat(0.5), f64x4::splat(0.0));
        for &(alpha, wa) in na.iter() {
            let (sa, ca) = alpha.sin_cos();
            let (px, pz) = (ca * mirror[0] + sa * e1[0], ca * mirror[2] + sa * e1[2]);
            let mut row = zero;
            for l in 0..lanes {
                let cb = f64x4::from(cbv[l]);
                let (wo_x, wo_z) = (cb * f64x4::splat(px), cb * f64x4::splat(pz));
                let cos_d = (half * (one + f64x4::splat(wi[0]) * wo_x + f64x4::splat(wi[2]) * wo_z)).max(zero).sqrt();
                let r = fresnel_entering(cos_d, eta, inv_eta).0;
                let lobe = ((f64x4::splat(ca) * cb - one) * f64x4::splat(inv_w2)).exp();
                row += f64x4::from(wbv[l]) * r * lobe * wo_z.max(zero);
            }
            flux += wa * row.reduce_add() * norm / cos_sigma;
        }
        // Shade and glitter. Gloss meters have a photopic detector: they enter by luminance.
        let (na, nb) = (AxisNodes::smooth(ha, false), AxisNodes::smooth(hb, true));
        for &(alpha, wa) in na.iter() {
            for &(beta, wb) in nb.iter() {
                let (wo, _, cb) = wo_at(alpha, beta);
                if wo[2] > 0.0 {
                    let t = p.terms(wi, wo);
                    let coloured = t.glitter + t.shade;
                    flux += wa * wb * cb * coloured.luminance() * wo[2];
                }
            }
        }
        let glass = fresnel(cos_sigma, BLACK_GLASS_INDEX);
        GlossReading { incidence_deg: sigma, gloss_units: 100.0 * flux / glass }
    };
    at(&GLOSS_GEOMETRIES[k.min(GLOSS_GEOMETRIES.len() - 1)])
}

/// Every reading of a paint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Readings {
    pub illumination_deg: f64,
    pub multi_angle: Vec<AngleReading>,
    pub flop_index: f64,
    pub gloss: Vec<GlossReading>,
}

pub fn readings(p: &Effective) -> Readings {
    let multi_angle = multi_angle(p);
    Readings { illumination_deg: ILLUMINATION_DEG, flop_index: flop_index(&multi_angle), multi_angle, gloss: gloss_units(p) }
}

/// CIEDE2000 between two paints at each aspecular angle: (angle, ΔE00).
pub fn delta_e_per_angle(a: &Effective, b: &Effective) -> Vec<(f64, f64)> {
    multi_angle(a).iter().zip(multi_angle(b)).map(|(x, y)| (x.aspecular_deg, ciede2000(x.lab, y.lab))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sharma, Wu, Dalal 2005, Table 1: L1 a1 b1 L2 a2 b2 ΔE00.
    const SHARMA: [[f64; 7]; 34] = [
        [50.0000, 2.6772, -79.7751, 50.0000, 0.0000, -82.7485, 2.0425],
        [50.0000, 3.1571, -77.2803, 50.0000, 0.0000, -82.7485, 2.8615],
        [50.0000, 2.8361, -74.0200, 50.0000, 0.0000, -82.7485, 3.4412],
        [50.0000, -1.3802, -84.2814, 50.0000, 0.0000, -82.7485, 1.0000],
        [50.0000, -1.1848, -84.8006, 50.0000, 0.0000, -82.7485, 1.0000],
        [50.0000, -0.9009, -85.5211, 50.0000, 0.0000, -82.7485, 1.0000],
        [50.0000, 0.0000, 0.0000, 50.0000, -1.0000, 2.0000, 2.3669],
        [50.0000, -1.0000, 2.0000, 50.0000, 0.0000, 0.0000, 2.3669],
        [50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0009, 7.1792],
        [50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0010, 7.1792],
        [50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0011, 7.2195],
        [50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0012, 7.2195],
        [50.0000, -0.0010, 2.4900, 50.0000, 0.0009, -2.4900, 4.8045],
        [50.0000, -0.0010, 2.4900, 50.0000, 0.0010, -2.4900, 4.8045],
        [50.0000, -0.0010, 2.4900, 50.0000, 0.0011, -2.4900, 4.7461],
        [50.0000, 2.5000, 0.0000, 50.0000, 0.0000, -2.5000, 4.3065],
        [50.0000, 2.5000, 0.0000, 73.0000, 25.0000, -18.0000, 27.1492],
        [50.0000, 2.5000, 0.0000, 61.0000, -5.0000, 29.0000, 22.8977],
        [50.0000, 2.5000, 0.0000, 56.0000, -27.0000, -3.0000, 31.9030],
        [50.0000, 2.5000, 0.0000, 58.0000, 24.0000, 15.0000, 19.4535],
        [50.0000, 2.5000, 0.0000, 50.0000, 3.1736, 0.5854, 1.0000],
        [50.0000, 2.5000, 0.0000, 50.0000, 3.2972, 0.0000, 1.0000],
        [50.0000, 2.5000, 0.0000, 50.0000, 1.8634, 0.5757, 1.0000],
        [50.0000, 2.5000, 0.0000, 50.0000, 3.2592, 0.3350, 1.0000],
        [60.2574, -34.0099, 36.2677, 60.4626, -34.1751, 39.4387, 1.2644],
        [63.0109, -31.0961, -5.8663, 62.8187, -29.7946, -4.0864, 1.2630],
        [61.2901, 3.7196, -5.3901, 61.4292, 2.2480, -4.9620, 1.8731],
        [35.0831, -44.1164, 3.7933, 35.0232, -40.0716, 1.5901, 1.8645],
        [22.7233, 20.0904, -46.6940, 23.0331, 14.9730, -42.5619, 2.0373],
        [36.4612, 47.8580, 18.3852, 36.2715, 50.5065, 21.2231, 1.4146],
        [90.8027, -2.0831, 1.4410, 91.1528, -1.6435, 0.0447, 1.4441],
        [90.9257, -0.5406, -0.9208, 88.6381, -0.8985, -0.7239, 1.5381],
        [6.7747, -0.2908, -2.4247, 5.8714, -0.0985, -2.2286, 0.6377],
        [2.0776, 0.0795, -1.1350, 0.9033, -0.0636, -0.5514, 0.9082],
    ];

    /// The aperture integral by brute force (144 × 144 nodes of the full model), to check the
    /// split quadrature of [`gloss_units`].
    fn gloss_units_reference(p: &Effective) -> Vec<f64> {
        GLOSS_GEOMETRIES
            .iter()
            .map(|&(sigma, along, across)| {
                let s = sigma.to_radians();
                let (wi, mirror) = specular_centred(sigma, 0.0, 0.0);
                let e1 = [s.cos(), 0.0, s.sin()];
                let (ha, hb) = ((0.5 * along).to_radians(), (0.5 * across).to_radians());
                let nodes = |h: f64| {
                    let c = (8.0 * p.w).min(0.9 * h);
                    let mut v = Vec::new();
                    for (lo, hi) in [(-h, -c), (-c, c), (c, h)] {
                        gauss_legendre_nodes(lo, hi, 3, |x, w| v.push((x, w)));
                    }
                    v
                };
                let mut flux = 0.0;
                for &(alpha, wa) in &nodes(ha) {
                    for &(beta, wb) in &nodes(hb) {
                        let (sa, ca) = alpha.sin_cos();
                        let (sb, cb) = beta.sin_cos();
                        let wo = [cb * (ca * mirror[0] + sa * e1[0]), sb, cb * (ca * mirror[2] + sa * e1[2])];
                        let t = p.terms(wi, wo);
                        let f = t.gloss / wi[2] + (t.glitter + t.shade).luminance();
                        flux += wa * wb * cb * f * wo[2];
                    }
                }
                100.0 * flux / fresnel(wi[2], BLACK_GLASS_INDEX)
            })
            .collect()
    }

    #[test]
    fn split_gloss_quadrature_matches_brute_force() {
        let mut rng = crate::synth::SplitMix64(9);
        for _ in 0..40 {
            let p = Effective::new(
                Rgb([rng.range(0.0, 0.8), rng.range(0.0, 0.8), rng.range(0.0, 0.8)]),
                Rgb([rng.range(0.0, 0.4), rng.range(0.0, 0.4), rng.range(0.0, 0.4)]),
                rng.range(1.0, 25.0).to_radians().powi(2),
                rng.range(1.4, 1.6),
                rng.range(0.3, 20.0).to_radians(),
            )
            .unwrap();
            for (fast, slow) in gloss_units(&p).iter().zip(gloss_units_reference(&p)) {
                // 0.02 GU + 0.1 %, the README's figure: a tenth of a gloss meter's last digit;
                // measured ≤ 0.0085 GU, at most 7 % of the allowance.
                assert!(
                    (fast.gloss_units - slow).abs() < 0.02 + 1e-3 * slow,
                    "gloss units at {}°, split quadrature {} vs brute force {slow} for {p:?}",
                    fast.incidence_deg,
                    fast.gloss_units
                );
            }
        }
    }

    #[test]
    fn ciede2000_matches_the_published_test_pairs() {
        for (k, r) in SHARMA.iter().enumerate() {
            let (x, y) = (Lab { l: r[0], a: r[1], b: r[2] }, Lab { l: r[3], a: r[4], b: r[5] });
            // 5e-5: the published ΔE00 are rounded to four decimals (measured ≤ 4.95e-5).
            assert!((ciede2000(x, y) - r[6]).abs() < 5e-5, "ΔE00 of pair {}: {} vs {}", k + 1, ciede2000(x, y), r[6]);
            assert!((ciede2000(y, x) - r[6]).abs() < 5e-5, "ΔE00 of pair {} reversed: {} vs {}", k + 1, ciede2000(y, x), r[6]);
        }
    }

    #[test]
    fn white_and_grey_are_neutral() {
        // f64 rounding (measured: exact); 49.496 is L* of Y = 0.18 to three decimals (measured
        // 1.1e-4 from it).
        let w = lab_of_reflectance(Rgb::splat(1.0));
        assert!((w.l - 100.0).abs() < 1e-9 && w.a.abs() < 1e-9 && w.b.abs() < 1e-9, "CIELAB of the white {w:?}");
        let g = lab_of_reflectance(Rgb::splat(0.18));
        assert!((g.l - 49.496).abs() < 5e-4 && g.a.abs() < 1e-9, "CIELAB of a grey of 0.18 {g:?} vs L* 49.496");
    }

    #[test]
    fn smooth_binder_reads_the_black_glass_ratio() {
        // A perfectly smooth binder (w → 0) of n = 1.5 over a black substrate: 82.0 / 89.1 / 99.0 GU.
        let p = Effective::new(Rgb::ZERO, Rgb::ZERO, 0.01, 1.5, 1e-3).unwrap();
        let gu = gloss_units(&p);
        for (r, want) in gu.iter().zip([82.0, 89.1, 99.0]) {
            let closed =
                100.0 * fresnel(r.incidence_deg.to_radians().cos(), 1.5) / fresnel(r.incidence_deg.to_radians().cos(), BLACK_GLASS_INDEX);
            // w = 1e-3 is not quite a mirror, and the quadrature's tolerance is 0.02 GU (above):
            // measured ≤ 0.0045 GU from the Fresnel ratio. The README's figures have one decimal:
            // 0.05 (measured ≤ 0.044, at 20°).
            assert!((r.gloss_units - closed).abs() < 0.02, "gloss units of a smooth binder {r:?} vs the Fresnel ratio {closed}");
            assert!((r.gloss_units - want).abs() < 0.05, "gloss units of a smooth binder {r:?} vs the README's {want}");
        }
    }

    #[test]
    fn hazier_binder_reads_lower_gloss_and_flakes_raise_flop() {
        let clear = Effective::new(Rgb::splat(0.1), Rgb::ZERO, 0.01, 1.5, 0.01).unwrap();
        let hazy = Effective { w: 0.05, ..clear };
        for (c, h) in gloss_units(&clear).iter().zip(gloss_units(&hazy)) {
            assert!(h.gloss_units < c.gloss_units, "gloss units hazy {h:?} vs clear {c:?}");
        }
        let solid = readings(&clear).flop_index;
        let metallic = Effective { r_eff: Rgb::splat(0.2), a_eff: Rgb::splat(0.02), ..clear };
        let fi = readings(&metallic).flop_index;
        // Without flakes L* changes from 15° to 110° only through the Fresnel factors and the
        // gloss lobe's tail: measured FI 0.19.
        assert!(solid.abs() < 0.5, "a paint without flakes has FI ≈ 0, got {solid}");
        // A bright metallic's flop (measured 18.1), far from a solid's 0.
        assert!(fi > 5.0, "a bright metallic flops, got {fi}");
    }
}
