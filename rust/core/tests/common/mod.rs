//! A second, independent reference of the model, written from the paper's equations and the
//! README's deviations ("The model, and where it deviates from the paper"), not by calling the
//! core: the tests hold the core's `eval`, its SIMD batch, the exact preview's kernel and the
//! instrument readings against it. Also the test G-buffers' metadata.

// Each test binary that includes this module uses a part of it.
#![allow(dead_code)]

use flakelab_core::fresnel::gauss_legendre;
use flakelab_core::preview::gbuffer::{Camera, Light, Meta, FORMAT};
use flakelab_core::Rgb;
use std::f64::consts::PI;

/// Unpolarised Fresnel reflectance air → binder in the textbook sin/tan form (Eq. 2's angles).
pub fn fresnel_textbook(theta: f64, eta: f64) -> f64 {
    if theta < 1e-9 {
        return ((eta - 1.0) / (eta + 1.0)).powi(2);
    }
    let t = (theta.sin() / eta).asin();
    0.5 * ((theta - t).sin().powi(2) / (theta + t).sin().powi(2) + (theta - t).tan().powi(2) / (theta + t).tan().powi(2))
}

fn dot(u: [f64; 3], v: [f64; 3]) -> f64 {
    u[0] * v[0] + u[1] * v[1] + u[2] * v[2]
}

/// The README's model, from the equations, in the local frame (z = normal; `wi` towards the
/// light, `wo` towards the viewer): Eq. 1's gloss r_η(θd) exp((cos Θ − 1)/w²)/(2πw²) about the
/// mirror direction; the glitter t_η/(4η² cos σ̄ cos ϑ̄) Σ_k R_k P(β; δ_k) over the refracted
/// directions (Eq. 6) with each population's exponential lobe normalised over the hemisphere
/// (Eq. 13; deviation 4, one lobe per population); the shade t_η a_eff/π (deviation 1).
pub fn reference_brdf(a: Rgb, pops: &[(f64, Rgb)], eta: f64, w: f64, wi: [f64; 3], wo: [f64; 3]) -> Rgb {
    let mirror = [-wi[0], -wi[1], wi[2]];
    let h = {
        let s = [wi[0] + wo[0], wi[1] + wo[1], wi[2] + wo[2]];
        let n = dot(s, s).sqrt();
        [s[0] / n, s[1] / n, s[2] / n]
    };
    let theta_d = dot(wi, h).clamp(-1.0, 1.0).acos();
    let gloss = fresnel_textbook(theta_d, eta) * ((dot(wo, mirror) - 1.0) / (w * w)).exp() / (2.0 * PI * w * w);
    let (sigma, theta) = (wi[2].acos(), wo[2].acos());
    let t_eta = (1.0 - fresnel_textbook(sigma, eta)) * (1.0 - fresnel_textbook(theta, eta));
    // Refracted directions (Snell: tangential part / η), their half vector's polar angle β.
    let refract = |v: [f64; 3]| {
        let (x, y) = (v[0] / eta, v[1] / eta);
        [x, y, (1.0 - x * x - y * y).sqrt()]
    };
    let (ri, ro) = (refract(wi), refract(wo));
    let hb = [ri[0] + ro[0], ri[1] + ro[1], ri[2] + ro[2]];
    let cos_beta = hb[2] / dot(hb, hb).sqrt();
    let f = t_eta / (4.0 * eta * eta * ri[2] * ro[2]);
    let mut out = Rgb::splat(gloss) + a * (t_eta / PI);
    for &(d, r) in pops {
        let p = ((cos_beta - 1.0) / d).exp() / (2.0 * PI * d * (1.0 - (-1.0 / d).exp()));
        out = out + r * (f * p);
    }
    out
}

/// erf(x) = 2/√π ∫₀ˣ e^{−t²} dt (8 Gauss–Legendre panels: exact to f64 rounding for |x| ≤ 3).
pub fn erf(x: f64) -> f64 {
    2.0 / PI.sqrt() * gauss_legendre(|t: f64| (-t * t).exp(), 0.0, x, 8)
}

/// The metadata of a test G-buffer of `w` × `h` pixels.
pub fn meta(w: usize, h: usize, camera: Camera, lights: Vec<Light>) -> Meta {
    Meta {
        format: FORMAT.into(),
        view: "test".into(),
        scene_key: "k1".into(),
        width: w,
        height: h,
        camera,
        lights,
        paint_index: 1,
        group_prefix: String::new(),
        made_by: "test".into(),
    }
}
