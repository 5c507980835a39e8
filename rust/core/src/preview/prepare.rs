//! The η-dependent preparation of a view: per pixel and light, what the kernel reads (structure
//! of arrays, f32), and the small vector and random helpers it needs.

use super::*;
use crate::fresnel::refracted_cos_at_least;
use crate::random::{hash_uniform, normal_quantile};

/// What the η-dependent preparation reads: the camera, the rig and the paint pixels' surface.
pub(super) struct View {
    pub(super) camera: gbuffer::Camera,
    pub(super) rig: Vec<Light>,
    /// Paint pixels (row-major index, top row first), padded to whole blocks with `u32::MAX`.
    pub(super) pixels: Vec<u32>,
    /// Position and shading normal of each paint pixel.
    pub(super) surface: Vec<([f32; 3], [f32; 3])>,
    /// The lights (the environment's regions) whose gloss and flakes the environment's
    /// reflection replaces (deviation 3): they light the shade alone.
    pub(super) reflected: Vec<bool>,
}

impl View {
    /// The directions at paint pixel `k` for every light (f64, from the f32 surface point), and
    /// the pixel's footprint on the surface (mm²).
    pub(super) fn directions(&self, k: usize, out: &mut Vec<Directions>) -> f64 {
        let cam = &self.camera;
        let (p, n32) = self.surface[k];
        let (n, _) = norm(n32.map(|v| v as f64));
        let (wo, dist) = if cam.ortho { (cam.forward.map(|v| -v), 1.0) } else { norm(sub(p, cam.position)) };
        let cos_theta = dot(n, wo);
        // The pixel's footprint: its solid angle (smaller off-axis by cos³) × distance² / cos ϑ.
        let off_axis = -dot(wo, cam.forward);
        let area_m2 = if cam.ortho {
            cam.pixel_scale * cam.pixel_scale / cos_theta.max(1e-3)
        } else {
            cam.pixel_scale * cam.pixel_scale * off_axis.powi(3).max(0.0) * dist * dist / cos_theta.max(1e-3)
        };
        out.clear();
        for light in &self.rig {
            let (wi, alpha2) = match light {
                Light::Point { position, radius, .. } => {
                    let (d, r) = norm(sub(p, *position));
                    (d, (radius / r.max(1e-9)).powi(2))
                }
                Light::Area { position, normal: ln, area, .. } => {
                    let (d, r) = norm(sub(p, *position));
                    // Solid angle A·cos/r² as a disc: α² = Ω/π.
                    let cos_l = (-dot(d, *ln)).max(0.0);
                    (d, area * cos_l / (PI * r * r).max(1e-18))
                }
                Light::Sun { direction, angle, .. } => (*direction, (0.5 * angle).powi(2)),
            };
            out.push(Directions {
                cos_sigma: dot(n, wi),
                cos_theta,
                dot: dot(wi, wo),
                alpha2,
                omega: (PI * alpha2).max(MIN_LIGHT_SOLID_ANGLE),
            });
        }
        area_m2 * 1e6
    }

    /// At paint pixel `k`, with the light at the mirror direction (deviation 3, `envgloss.rs`):
    /// r_η(ϑ) cos ϑ (the gloss), t_η (the flakes), ln 2η' (a flake lobe's width is 2η'√δ) and
    /// cos ϑ.
    pub(super) fn mirror_factors(&self, k: usize, eta: f64) -> [f32; 4] {
        let cam = &self.camera;
        let (p, n32) = self.surface[k];
        let (n, _) = norm(n32.map(|v| v as f64));
        let wo = if cam.ortho { cam.forward.map(|v| -v) } else { norm(sub(p, cam.position)).0 };
        let c = dot(n, wo).clamp(0.0, 1.0);
        let r = crate::fresnel::fresnel(c, eta);
        let c_in = refracted_cos_at_least(c, eta, 1e-12);
        [(r * c) as f32, ((1.0 - r) * (1.0 - r)) as f32, (2.0 * eta * (c_in / c.max(1e-6)).sqrt()).ln() as f32, c as f32]
    }

    /// [`Preview::prepare`] for the blocks from `b0` on.
    pub(super) fn prepare(
        &self,
        eta: f64,
        b0: usize,
        blocks: &mut [Block],
        sparkle: &mut [SparkleBlock],
        shade: &mut [[[f32; LANES]; 3]],
        nl: usize,
    ) {
        let mut dirs = Vec::with_capacity(nl);
        for (bl, shade_b) in shade.iter_mut().enumerate() {
            let b = b0 + bl;
            *shade_b = [[0.0; LANES]; 3];
            for lane in 0..LANES {
                let k = b * LANES + lane;
                for l in 0..nl {
                    let mut unused = SparkleBlock::default();
                    let (blk, sp) = (&mut blocks[bl * nl + l], sparkle.get_mut(bl * nl + l).unwrap_or(&mut unused));
                    for f in [
                        &mut blk.r_gloss,
                        &mut blk.cs1,
                        &mut blk.gloss_a2,
                        &mut blk.f,
                        &mut blk.cb1,
                        &mut blk.flake_a2,
                        &mut sp.sparkle,
                        &mut sp.z,
                        &mut sp.u,
                    ] {
                        f[lane] = 0.0;
                    }
                }
                if self.pixels[k] == u32::MAX {
                    continue;
                }
                let footprint = self.directions(k, &mut dirs);
                for (l, d) in dirs.iter().enumerate() {
                    let mut unused = SparkleBlock::default();
                    let (blk, sp) = (&mut blocks[bl * nl + l], sparkle.get_mut(bl * nl + l).unwrap_or(&mut unused));
                    if d.cos_sigma <= 0.0 || d.cos_theta <= 0.0 {
                        continue; // below the horizon of the shading normal: no light (Eq. 1's domain)
                    }
                    let (cs, ct) = (d.cos_sigma.min(1.0), d.cos_theta.min(1.0));
                    let inv = Invariants {
                        cos_sigma: cs,
                        cos_theta: ct,
                        cos_theta_spec: 2.0 * cs * ct - d.dot,
                        cos_d: (0.5 * (1.0 + d.dot)).max(0.0).sqrt(),
                        t2: (2.0 + 2.0 * d.dot - (cs + ct) * (cs + ct)).max(0.0),
                    };
                    let (g, _) = Geometry::from_invariants(&inv, eta);
                    // Refracted cosines for the widening and the half-vector solid angle.
                    let cs_in = refracted_cos_at_least(cs, eta, 1e-12);
                    let ct_in = refracted_cos_at_least(ct, eta, 1e-12);
                    let dot_in = (d.dot - cs * ct) / (eta * eta) + cs_in * ct_in;
                    let cos_d_in = (0.5 * (1.0 + dot_in)).max(1e-6).sqrt();
                    let slope = cs / (2.0 * eta * cs_in);
                    // dω_h/dω_i: refraction cos σ/(η² cos σ̄), reflection's 1/(4 cos θd).
                    let jac = cs / (eta * eta * cs_in) / (4.0 * cos_d_in);
                    for c in 0..3 {
                        shade_b[c][lane] += blk.e[c][lane] * (g.t_eta / PI) as f32;
                    }
                    blk.r_gloss[lane] = if self.reflected[l] { 0.0 } else { g.r_gloss as f32 };
                    blk.cs1[lane] = (inv.cos_theta_spec - 1.0).min(0.0) as f32;
                    blk.gloss_a2[lane] = (0.25 * d.alpha2) as f32;
                    blk.f[lane] = if self.reflected[l] { 0.0 } else { g.f as f32 };
                    blk.cb1[lane] = (g.cos_beta - 1.0).min(0.0) as f32;
                    blk.flake_a2[lane] = (0.25 * d.alpha2 * slope * slope) as f32;
                    sp.sparkle[lane] = (footprint * d.omega * jac) as f32;
                    let u = hash_uniform(((self.pixels[k] as u64) << 8) ^ l as u64);
                    sp.u[lane] = u as f32;
                    sp.z[lane] = normal_quantile(u) as f32;
                }
            }
        }
    }
}

/// `v[r]`, or nothing where `v` is empty (the sparkle's data before a frame asked for it).
pub(super) fn part<T>(v: &[T], r: std::ops::Range<usize>) -> &[T] {
    if v.is_empty() {
        &[]
    } else {
        &v[r]
    }
}

/// The η-prepared pixels × lights.
#[derive(Clone)]
pub(super) struct Prepared {
    pub(super) blocks: Vec<Block>,
    pub(super) sparkle: Vec<SparkleBlock>,
    /// Per block of pixels: Σ_l E_l t_η/π per channel (the shade term without a_eff).
    pub(super) shade: Vec<[[f32; LANES]; 3]>,
}

pub(super) fn sub(a: [f32; 3], b: [f64; 3]) -> [f64; 3] {
    [b[0] - a[0] as f64, b[1] - a[1] as f64, b[2] - a[2] as f64]
}
pub(super) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
pub(super) fn norm(a: [f64; 3]) -> ([f64; 3], f64) {
    let l = dot(a, a).sqrt();
    ([a[0] / l, a[1] / l, a[2] / l], l)
}
