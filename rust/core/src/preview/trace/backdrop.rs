//! How a backdrop surface reflects a light: Cycles' Principled BSDF (Blender 4.0 and later) of a
//! dielectric — a GGX specular layer over a Lambertian base of the surface's colour. The layer:
//! roughness r, α = r²; the dielectric Fresnel of the IOR that the Specular IOR Level adjusts
//! (F₀ of the IOR × 2 × level, level ½ the IOR itself, 0 no reflection); Smith's
//! height-correlated shadowing. The base is attenuated by what the layer reflects at the view,
//! 1 − E_s(cos ϑ_o), as Cycles layers its closures. Without a specular layer (a Diffuse BSDF, a
//! textured or missing material) the surface is Lambertian.
//!
//! The layer reflects a lamp as from its centre's direction, and the world by draws of its lobe
//! ([`Scene::layer_world`]); the environment's regions light the base alone.
//!
//! Deviations, named: single scattering (Cycles' multiscatter GGX adds about F_avg (1 − E)/E of
//! the lobe: ≈ 2 % of it at r 0.8 and IOR 1.5, a fraction of a percent of the floor); a lamp
//! reflected as a point at its centre; the tint, coat, sheen and subsurface inputs left out.

use super::lights::{add, dot, f32s, scale, unit, V3};
use super::{Point, Scene, Specular};
use crate::fresnel::fresnel;
use crate::random::SplitMix64;
use crate::rgb::Rgb;
use std::f64::consts::PI;

/// Nodes of the layer's albedo over the view cosine, 0 … 1 evenly.
const NODES: usize = 33;
/// Strata per axis of the albedo's quadrature over the half vector.
const STRATA: usize = 48;

/// A backdrop surface's specular layer, ready to shade.
pub(super) struct Layer {
    alpha: f64,
    eta: f64,
    /// E_s(cos ϑ_o) at [`NODES`] view cosines.
    albedo: Vec<f64>,
}

impl Layer {
    /// The layer of a Principled surface; None where it reflects nothing (level 0).
    pub(super) fn new(s: &Specular) -> Option<Layer> {
        let f0_ior = ((s.ior - 1.0) / (s.ior + 1.0)).powi(2);
        let f0 = (f0_ior * 2.0 * s.ior_level).min(0.99);
        if f0 <= 0.0 {
            return None;
        }
        let eta = (1.0 + f0.sqrt()) / (1.0 - f0.sqrt());
        let alpha = (s.roughness * s.roughness).max(1e-4);
        let mut layer = Layer { alpha, eta, albedo: Vec::new() };
        layer.albedo = (0..NODES).map(|i| layer.directional_albedo((i as f64 / (NODES - 1) as f64).max(1e-3))).collect();
        Some(layer)
    }

    fn lambda(&self, cos: f64) -> f64 {
        let t2 = (1.0 - cos * cos).max(0.0) / (cos * cos);
        0.5 * ((1.0 + self.alpha * self.alpha * t2).sqrt() - 1.0)
    }

    /// The layer's BRDF times cos ϑ_i, light `wi` and view `wo` in the surface's frame (z the normal).
    fn reflect_cos(&self, wi: V3, wo: V3) -> f64 {
        let (ci, co) = (wi[2], wo[2]);
        if ci <= 0.0 || co <= 0.0 {
            return 0.0;
        }
        let h = unit([wi[0] + wo[0], wi[1] + wo[1], wi[2] + wo[2]]);
        let a2 = self.alpha * self.alpha;
        let ch2 = h[2] * h[2];
        let d = a2 / (PI * (ch2 * (a2 - 1.0) + 1.0).powi(2));
        let g = 1.0 / (1.0 + self.lambda(ci) + self.lambda(co));
        fresnel(dot(wi, h), self.eta) * d * g / (4.0 * co)
    }

    /// E_s(cos ϑ_o) = ∫ f_s cos ϑ_i dω_i, over half vectors drawn from D(h) cos θ_h (strata in
    /// its two variables): E_s = mean of F G₂ (ω_o·h) / (cos ϑ_o cos θ_h) over those with ω_i
    /// above the surface.
    fn directional_albedo(&self, cos_o: f64) -> f64 {
        let mut sum = 0.0;
        for i in 0..STRATA {
            for j in 0..STRATA {
                let (u, phi) = ((i as f64 + 0.5) / STRATA as f64, 2.0 * PI * (j as f64 + 0.5) / STRATA as f64);
                sum += self.draw(cos_o, u, phi).map_or(0.0, |(_, w)| w);
            }
        }
        sum / (STRATA * STRATA) as f64
    }

    /// A light direction drawn from the layer's lobe for the view of cosine `co` (in the frame
    /// where the view lies in the x–z plane), from the half vector's distribution D(h) cos θ_h at
    /// (`u`, `phi`), and its weight f_s cos ϑ_i over the draw's density: the mean of the weights
    /// of draws of u uniform is E_s. None below the surface.
    fn draw(&self, co: f64, u: f64, phi: f64) -> Option<(V3, f64)> {
        let wo = [(1.0 - co * co).max(0.0).sqrt(), 0.0, co];
        let a2 = self.alpha * self.alpha;
        let ct = ((1.0 - u) / (1.0 + (a2 - 1.0) * u)).sqrt();
        let st = (1.0 - ct * ct).max(0.0).sqrt();
        let h = [st * phi.cos(), st * phi.sin(), ct];
        let oh = dot(wo, h);
        let wi = [2.0 * oh * h[0] - wo[0], 2.0 * oh * h[1] - wo[1], 2.0 * oh * h[2] - wo[2]];
        if wi[2] <= 0.0 || oh <= 0.0 || co <= 0.0 {
            return None;
        }
        let g = 1.0 / (1.0 + self.lambda(wi[2]) + self.lambda(co));
        Some((wi, fresnel(oh, self.eta) * g * oh / (co * ct)))
    }

    /// What the layer reflects at the view, E_s(cos ϑ_o), linear between the nodes.
    pub(super) fn albedo(&self, cos_o: f64) -> f64 {
        let x = cos_o.clamp(0.0, 1.0) * (NODES - 1) as f64;
        let i = (x as usize).min(NODES - 2);
        let t = x - i as f64;
        self.albedo[i] * (1.0 - t) + self.albedo[i + 1] * t
    }

    /// The layer's BRDF f_s (what multiplies a light's irradiance E₀ = L cos ϑ_i dω), for light
    /// direction `l`, view direction `v` (towards the camera) and normal `n`, unit vectors in
    /// world space.
    pub(super) fn brdf(&self, l: V3, v: V3, n: V3) -> f64 {
        let ci = dot(l, n);
        if ci <= 0.0 {
            return 0.0;
        }
        let (x, y) = view_frame(v, n);
        let local = |w: V3| [dot(w, x), dot(w, y), dot(w, n)];
        self.reflect_cos(local(l), local(v)) / ci
    }
}

/// The surface's frame for the view `v` at normal `n`: x in the plane of n and the view, y = n × x.
fn view_frame(v: V3, n: V3) -> (V3, V3) {
    let co = dot(v, n);
    let t = [v[0] - co * n[0], v[1] - co * n[1], v[2] - co * n[2]];
    let tl = dot(t, t).sqrt();
    let x = if tl > 1e-12 { [t[0] / tl, t[1] / tl, t[2] / tl] } else { super::lights::basis(n).0 };
    (x, super::lights::cross(n, x))
}

/// Draws of the layer's lobe per backdrop point for the world's reflection.
const WORLD_DRAWS: usize = 16;

impl Scene<'_> {
    /// What the backdrop surface at `pt`, seen along `d`, reflects of the lights unshadowed, and
    /// the share of that not shadowed: the base colour (less what the specular layer reflects
    /// at the view) and the layer's BRDF at each light's direction, under each light's E₀.
    pub(super) fn backdrop_light(&self, pt: &Point, d: V3, rng: &mut SplitMix64) -> (V3, f64) {
        let setup = self.setup;
        let view = scale(d, -1.0);
        let layer = self.layers[pt.object].as_ref();
        let base = scale(self.surfaces[pt.object].albedo, (1.0 - layer.map_or(0.0, |l| l.albedo(dot(view, pt.n)))) / PI);
        // A lamp's reflection is read at its centre; the environment's regions, too large for
        // that (read at their centres, or as their radiance averaged with the lobe's weights
        // there, the studio HDRI's floor came out up to 1.5× Cycles'), light the base alone, and
        // the layer reflects the world itself (`layer_world`).
        let (mut e0, mut e) = ([0.0; 3], [0.0; 3]);
        self.lighting(pt, setup.sun_samples, setup.area_samples, rng, |k, l0, v| {
            let f = match layer {
                Some(l) if !self.regions[k] => l.brdf(self.lights[k].direction(pt.p), view, pt.n),
                _ => 0.0,
            };
            let reflected: V3 = std::array::from_fn(|c| (base[c] + f) * l0[c]);
            e0 = add(e0, reflected);
            e = add(e, scale(reflected, v));
        });
        let share = if Rgb(e0).luminance() > 0.0 { Rgb(e).luminance() / Rgb(e0).luminance() } else { 0.0 };
        (e0, share)
    }

    /// What the specular layer at `pt`, seen along `d`, reflects of the world: the mean over
    /// [`WORLD_DRAWS`] draws of its lobe (the strata's midpoints in the half vector's polar
    /// variable, the azimuth by the golden angle: the same draws at every point, so that the
    /// floor shows no grain; jittered per point, they speckled it) of the draw's weight times
    /// the world along it, prefiltered at half the lobe's α, where nothing in the scene hides
    /// it. Zero without a layer or an environment.
    pub(super) fn layer_world(&self, pt: &Point, d: V3) -> V3 {
        let (Some(layer), Some(pre)) = (self.layers[pt.object].as_ref(), self.prefiltered.as_ref()) else {
            return [0.0; 3];
        };
        let view = scale(d, -1.0);
        let co = dot(view, pt.n);
        if co <= 0.0 {
            return [0.0; 3];
        }
        let (x, y) = view_frame(view, pt.n);
        let origin = add(pt.p, scale(pt.ng, self.offset));
        let mut sum = [0.0; 3];
        for j in 0..WORLD_DRAWS {
            let u = (j as f64 + 0.5) / WORLD_DRAWS as f64;
            let Some((wi, weight)) = layer.draw(co, u, 2.399_963 * j as f64) else { continue };
            let w = add(add(scale(x, wi[0]), scale(y, wi[1])), scale(pt.n, wi[2]));
            if dot(w, pt.ng) <= 0.0 || self.bvh.occluded(f32s(origin), f32s(w), 0.0, f32::MAX) {
                continue;
            }
            sum = add(sum, scale(pre.lookup_width(0.5 * layer.alpha, w), weight));
        }
        scale(sum, 1.0 / WORLD_DRAWS as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layer(roughness: f64, ior: f64, level: f64) -> Layer {
        Layer::new(&Specular { roughness, ior, ior_level: level }).expect("a layer that reflects")
    }

    /// The albedo table against an independent quadrature of the BRDF over the light's
    /// hemisphere (uniform in cos ϑ_i and φ, 1600 × 800 nodes) for lobes that grid resolves.
    #[test]
    fn the_layer_albedo_is_the_lobe_integrated_over_the_hemisphere() {
        for (r, ior, cos_o) in [(0.8, 1.5, 1.0), (0.8, 1.5, 0.3), (0.5, 1.5, 0.7), (0.9, 1.33, 0.15), (0.6, 2.0, 0.5)] {
            let l = layer(r, ior, 0.5);
            let wo = [(1.0f64 - cos_o * cos_o).sqrt(), 0.0, cos_o];
            let want = crate::geometry::hemisphere_midpoint(1600, 800, |wi| l.reflect_cos(wi, wo));
            let got = l.albedo(cos_o);
            assert!((got - want).abs() < 0.01 * want + 2e-4, "r {r}, IOR {ior}, cos {cos_o}: table {got:.5}, quadrature {want:.5}");
        }
    }

    /// Closed forms: at normal incidence of a smooth lobe the albedo is F₀ = ((η − 1)/(η + 1))²
    /// (0.04 at IOR 1.5); the level scales F₀ (level 1: 0.08) and level 0 reflects nothing; the
    /// rough floor's layer reflects a small share at every view; the BRDF is reciprocal.
    #[test]
    fn the_level_scales_the_normal_reflectance() {
        assert!((layer(0.05, 1.5, 0.5).albedo(1.0) - 0.04).abs() < 5e-4);
        assert!((layer(0.05, 1.5, 1.0).albedo(1.0) - 0.08).abs() < 1e-3);
        assert!(Layer::new(&Specular { roughness: 0.8, ior: 1.5, ior_level: 0.0 }).is_none());
        let l = layer(0.8, 1.5, 0.5);
        for i in 0..=20 {
            let e = l.albedo(i as f64 / 20.0);
            assert!(e > 0.0 && e < 0.5, "cos {}: {e}", i as f64 / 20.0);
        }
        // Reciprocity of the BRDF (its value over cos ϑ_i), light and view exchanged.
        let (a, b) = (unit([0.3, 0.1, 0.8]), unit([-0.5, 0.2, 0.4]));
        let n = [0.0, 0.0, 1.0];
        assert!((l.brdf(a, b, n) - l.brdf(b, a, n)).abs() < 1e-12);
    }
}
