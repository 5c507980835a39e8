//! The exact preview's pass traced by the core ([Ershov2004] Sect. 8 precomputes "for every view
//! and every pixel, all data required by the local illumination model"): the scene's triangles
//! in a BVH, camera rays at `aa × aa` points per pixel, and at the pixel's paint point the
//! irradiance E·cos·V of every light with its shadow. The result is the same G-buffer a Cycles
//! pass gives ([`GBuffer::from_blender`]), plus the pixel's paint coverage, so edges are
//! antialiased; the backdrop is shaded here too.
//!
//! Lights, in Cycles' units (its `light.cpp` and `kernel/light/*.h`):
//! - area light of power P and area A: a one-sided Lambertian emitter of radiance P/(πA). Its
//!   unshadowed irradiance is Lambert's polygon formula, E = L/2 Σ γᵢ n·(Rᵢ×Rᵢ₊₁)/|Rᵢ×Rᵢ₊₁|
//!   over the light's outline clipped to the surface's upper half (a disk or ellipse as a 32-gon
//!   of the same area);
//! - point light of power P: intensity P/4π, E = P cos θ/(4π d²) (exact for a sphere light fully
//!   above the horizon);
//! - sun of strength S (W/m², its irradiance at normal incidence) and angular diameter 2α: a
//!   uniform cap of radiance S/(π sin²α), E = S cos θ where the cap is above the horizon, the
//!   cap's integral where it straddles it.
//!
//! Shadows: E = E₀ · Σ wⱼVⱼ / Σ wⱼ over stratified points of the light (wⱼ the integrand's
//! cos·cos/r² at each), so a fully lit or fully shadowed pixel has no noise at all and only
//! penumbrae have some; each pixel's strata are shifted by a hash of the pixel (deterministic).
//! What noise a penumbra has is then filtered: each light's unshadowed share is averaged over the
//! pixel's neighbours on the same surface (`trace/denoise.rs`), as a shadow denoiser does.
//!
//! The backdrop (every pixel or part of a pixel that is not paint): a surface's base colour and,
//! for a Principled BSDF, its specular layer under the same lights and shadows
//! (`trace/backdrop.rs`), the world's colour where nothing is hit. Deviation from a Cycles pass,
//! named: the light the paint bounces onto the floor is not in it (on the default scene it moved
//! the floor's median by under 1 %); the paint itself is shaded exactly.

mod backdrop;
mod bvh;
mod denoise;
mod lights;
mod mirror;

use super::envgloss::{Prefiltered, WIDTHS};
use super::gbuffer::{EnvGloss, GBuffer, Meta, EDGE};
use crate::error::{Error, Result};
use crate::random::SplitMix64;
use crate::rgb::Rgb;
use bvh::Bvh;
pub use lights::Source;
use lights::{add, cross, dot, f32s, f64s, norm, scale, sub, unit, Prepared, V3};
use serde::Deserialize;
use std::f64::consts::PI;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The camera's image plane in world space, as Blender's `Camera.view_frame` gives it.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Frame {
    /// The camera's position (perspective rays start here).
    pub origin: [f64; 3],
    /// The image's top-left corner on the image plane.
    pub top_left: [f64; 3],
    /// One pixel to the right and one pixel down, on the image plane.
    pub right: [f64; 3],
    pub down: [f64; 3],
    /// The view axis (orthographic rays run along it from the image plane).
    pub forward: [f64; 3],
    pub ortho: bool,
    pub clip_start: f64,
    pub clip_end: f64,
}

/// What an object is: paint, or a backdrop surface of a base colour and, for a Principled BSDF,
/// its specular layer (`trace/backdrop.rs`); without `specular`, Lambertian.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Surface {
    pub paint: bool,
    pub albedo: [f64; 3],
    #[serde(default)]
    pub specular: Option<Specular>,
}

/// A Principled BSDF's specular inputs: Roughness, IOR and Specular IOR Level.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Specular {
    pub roughness: f64,
    pub ior: f64,
    pub ior_level: f64,
}

/// The tracer's settings and scene description (JSON from the add-on).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Setup {
    pub frame: Frame,
    /// One per light of the G-buffer's rig, in its order.
    pub sources: Vec<Source>,
    /// Per object index of the triangles.
    pub objects: Vec<Surface>,
    /// The world: its uniform radiance, or the strength the environment image is multiplied by.
    pub world: [f64; 3],
    /// The angle (radians) about the vertical by which the image is turned (Blender's Mapping).
    #[serde(default)]
    pub world_rotation: f64,
    /// Camera rays per pixel along each axis (odd: the centre is one of them).
    #[serde(default = "default_aa")]
    pub aa: usize,
    /// Shadow rays per area or point light at a paint pixel (a square: 16 is 4 × 4).
    #[serde(default = "default_area")]
    pub area_samples: usize,
    /// Shadow rays per sun at a paint pixel.
    #[serde(default = "default_sun")]
    pub sun_samples: usize,
    /// The sources that are the environment's regions (indices into `sources`): with any, each
    /// paint pixel gets the world's radiance along its mirror direction for the gloss
    /// (`envgloss.rs`), and the preview takes the regions' gloss from it.
    #[serde(default)]
    pub environment_lights: Vec<usize>,
}

fn default_aa() -> usize {
    3
}
fn default_area() -> usize {
    16
}
fn default_sun() -> usize {
    // Not 2: a share Σ wV / Σ w from two rays of a cap across the horizon is biased (on the
    // close-up under studio, one direction's light came out 1.36× that from 4 rays).
    4
}

/// An equirectangular environment image (bottom row first, 3 or 4 channels).
pub struct Environment<'a> {
    pub pixels: &'a [f32],
    pub width: usize,
    pub height: usize,
    pub channels: usize,
}

struct Scene<'a> {
    bvh: Bvh,
    vertices: &'a [[f32; 3]],
    normals: &'a [[f32; 3]],
    objects: &'a [u32],
    surfaces: &'a [Surface],
    /// Per surface, its specular layer (a backdrop's Principled BSDF).
    layers: Vec<Option<backdrop::Layer>>,
    lights: Vec<Prepared>,
    /// Per light, whether it is a region of the environment (`Setup::environment_lights`).
    regions: Vec<bool>,
    env: Option<Environment<'a>>,
    /// The world prefiltered for the gloss, where the setup names environment lights.
    prefiltered: Option<Prefiltered>,
    setup: &'a Setup,
    /// How far shadow rays start off the surface (scales with the scene's extent).
    offset: f64,
}

/// A surface point a camera ray found.
struct Point {
    p: V3,
    /// Shading normal, facing the camera.
    n: V3,
    /// Geometric normal, facing the camera.
    ng: V3,
    object: usize,
}

impl Scene<'_> {
    fn hit(&self, o: V3, d: V3) -> Option<Point> {
        let f = &self.setup.frame;
        let h = self.bvh.closest(f32s(o), f32s(d), f.clip_start as f32, f.clip_end as f32)?;
        let t = h.triangle as usize;
        let (a, b, c) = (f64s(self.vertices[3 * t]), f64s(self.vertices[3 * t + 1]), f64s(self.vertices[3 * t + 2]));
        let (u, v) = (h.u as f64, h.v as f64);
        let p = add(scale(a, 1.0 - u - v), add(scale(b, u), scale(c, v)));
        let mut ng = cross(sub(b, a), sub(c, a));
        let ln = norm(ng);
        if !(ln > 0.0) {
            return None;
        }
        ng = scale(ng, 1.0 / ln);
        let (na, nb, nc) = (f64s(self.normals[3 * t]), f64s(self.normals[3 * t + 1]), f64s(self.normals[3 * t + 2]));
        let mut n = add(scale(na, 1.0 - u - v), add(scale(nb, u), scale(nc, v)));
        let l = norm(n);
        n = if l > 1e-12 { scale(n, 1.0 / l) } else { ng };
        // Cycles turns both normals of a back face towards the ray.
        if dot(ng, d) > 0.0 {
            ng = scale(ng, -1.0);
            n = scale(n, -1.0);
        }
        Some(Point { p, n, ng, object: self.objects[t] as usize })
    }

    fn visible(&self, from: V3, to_dir: V3, dist: f64) -> bool {
        !self.bvh.occluded(f32s(from), f32s(to_dir), 0.0, (dist * (1.0 - 1e-5)) as f32)
    }

    /// The share of light `l` (unshadowed irradiance `e0`) not shadowed at `pt`, from `m` shadow
    /// rays, the strata shifted by two draws.
    fn unshadowed_share(&self, l: &Prepared, pt: &Point, e0: V3, m: usize, rng: &mut SplitMix64) -> f64 {
        let (r1, r2) = (rng.uniform(), rng.uniform());
        if e0.iter().all(|&v| v <= 0.0) {
            return 0.0;
        }
        let origin = add(pt.p, scale(pt.ng, self.offset));
        l.share(pt.p, pt.n, origin, m, r1, r2, &|o, d, dist| self.visible(o, d, dist))
    }

    /// Every light's unshadowed irradiance at `pt` and its unshadowed share into `out`, each sun
    /// (environment direction) with `suns` shadow rays and each area or point light with `areas`,
    /// but one ray for a light that gives less than 1 % of the point's unshadowed irradiance:
    /// the rays go where the light is.
    fn lighting(&self, pt: &Point, suns: usize, areas: usize, rng: &mut SplitMix64, mut out: impl FnMut(usize, V3, f64)) {
        let lum = |e: V3| Rgb(e).luminance();
        let e0: Vec<V3> = self.lights.iter().map(|l| l.unshadowed(pt.p, pt.n)).collect();
        let total: f64 = e0.iter().map(|e| lum(*e)).sum();
        for (k, (l, e)) in self.lights.iter().zip(&e0).enumerate() {
            let m = match l {
                _ if lum(*e) < 0.01 * total => 1,
                Prepared::Sun { .. } => suns,
                _ => areas,
            };
            out(k, *e, self.unshadowed_share(l, pt, *e, m, rng));
        }
    }

    /// The world seen along `d`.
    fn background(&self, d: V3) -> V3 {
        let w = self.setup.world;
        let Some(env) = &self.env else { return w };
        let (c, s) = (self.setup.world_rotation.cos(), self.setup.world_rotation.sin());
        let d = [c * d[0] - s * d[1], s * d[0] + c * d[1], d[2]];
        let v = super::envmap::equirect_bilinear(d, env.width, env.height, |x, y| {
            let i = (y * env.width + x) * env.channels;
            super::envmap::radiance(&env.pixels[i..i + 3])
        });
        [v[0] * w[0], v[1] * w[1], v[2] * w[2]]
    }

    fn camera_ray(&self, x: f64, y: f64) -> (V3, V3) {
        let f = &self.setup.frame;
        let q = add(f.top_left, add(scale(f.right, x), scale(f.down, y)));
        if f.ortho {
            (q, unit(f.forward))
        } else {
            (f.origin, unit(sub(q, f.origin)))
        }
    }
}

/// One pixel of the traced G-buffer.
#[derive(Clone, Default)]
struct Pixel {
    mask: f32,
    coverage: f32,
    position: [f32; 3],
    normal: [f32; 3],
    /// The world seen through the pixel, weighted by the share of its rays that see it.
    backdrop: [f32; 3],
    /// The backdrop surface's point (the ray nearest the centre), where one is seen: its
    /// Lambert term unshadowed and weighted by the share of rays that see it, and the share of
    /// that light not shadowed (both added to `backdrop` after [`denoise::shares`]).
    surface: denoise::Surfel,
    surface_lit: ([f32; 3], f32),
    /// At a paint pixel: the world's radiance along its mirror direction at each width of
    /// [`WIDTHS`], times that direction's visibility.
    env_gloss: [[f32; 3]; WIDTHS.len()],
}

impl Scene<'_> {
    /// What the ray through the pixel's centre sees: 0 nothing, else 1 + the surface's index.
    fn class(&self, x: usize, y: usize) -> u32 {
        let (o, d) = self.camera_ray(x as f64 + 0.5, y as f64 + 0.5);
        self.hit(o, d).map_or(0, |pt| 1 + pt.object as u32)
    }

    /// One pixel: `full` traces `aa × aa` camera rays (a pixel on an edge), else the centre's.
    /// `lit` gets each light's unshadowed irradiance at the paint point and its share not
    /// shadowed (multiplied after [`denoise::shares`]).
    fn pixel(&self, x: usize, y: usize, full: bool, lit: &mut [([f32; 3], f32)]) -> Pixel {
        let setup = self.setup;
        let aa = if full { setup.aa.max(1) } else { 1 };
        let mut rng = SplitMix64(((y as u64) << 32 | x as u64) ^ 0x5EED_F1A4_E1AB);
        let centre = (aa * aa) / 2;
        let (mut paint, mut surface): (Option<(usize, Point)>, Option<(usize, Point, V3)>) = (None, None);
        let (mut n_paint, mut n_surface) = (0usize, 0usize);
        let mut sky = [0.0; 3];
        for j in 0..aa {
            for i in 0..aa {
                let s = j * aa + i;
                let dist = s.abs_diff(centre);
                let (o, d) = self.camera_ray(x as f64 + (i as f64 + 0.5) / aa as f64, y as f64 + (j as f64 + 0.5) / aa as f64);
                match self.hit(o, d) {
                    Some(pt) if self.surfaces[pt.object].paint => {
                        n_paint += 1;
                        if paint.as_ref().is_none_or(|(k, _)| dist < *k) {
                            paint = Some((dist, pt));
                        }
                    }
                    Some(pt) => {
                        n_surface += 1;
                        if surface.as_ref().is_none_or(|(k, _, _)| dist < *k) {
                            surface = Some((dist, pt, d));
                        }
                    }
                    None => sky = add(sky, self.background(d)),
                }
            }
        }
        let total = (aa * aa) as f64;
        let mut px = Pixel::default();
        let mut backdrop = scale(sky, 1.0 / total);
        if let Some((_, pt, d)) = &surface {
            let (lit, share) = self.backdrop_light(pt, *d, &mut rng);
            px.surface = Some((f32s(pt.p), f32s(pt.n)));
            px.surface_lit = (f32s(scale(lit, n_surface as f64 / total)), share as f32);
            backdrop = add(backdrop, scale(self.layer_world(pt, *d), n_surface as f64 / total));
        }
        px.backdrop = f32s(backdrop);
        if let Some((_, pt)) = &paint {
            px.coverage = (n_paint as f64 / total) as f32;
            px.mask = if n_paint == aa * aa { 1.0 } else { EDGE };
            px.position = f32s(pt.p);
            px.normal = f32s(pt.n);
            self.lighting(pt, setup.sun_samples, setup.area_samples, &mut rng, |k, e0, v| lit[k] = (f32s(e0), v as f32));
            if let Some(pre) = &self.prefiltered {
                px.env_gloss = self.mirror_radiance(pt, pre, &mut rng);
            }
        }
        px
    }
}

/// Runs `f(y, row)` over the rows on `threads` threads, a row at a time; each row is handed to
/// one thread only.
fn rows_in_parallel<R: Send>(threads: usize, rows: Vec<R>, f: impl Fn(usize, &mut R) + Sync) {
    let next = AtomicUsize::new(0);
    let rows: Vec<std::sync::Mutex<R>> = rows.into_iter().map(std::sync::Mutex::new).collect();
    std::thread::scope(|s| {
        for _ in 0..threads.max(1) {
            s.spawn(|| loop {
                let y = next.fetch_add(1, Ordering::Relaxed);
                if y >= rows.len() {
                    break;
                }
                let mut row = rows[y].lock().unwrap_or_else(|e| e.into_inner());
                f(y, &mut row);
            });
        }
    });
}

fn param(what: &str, reason: String) -> Error {
    Error::param(what, f64::NAN, reason)
}

/// Traces a view's G-buffer: `vertices` and `normals` three per triangle (world space),
/// `objects` one index into `setup.objects` per triangle. `threads` 0: all cores.
pub fn trace(
    meta: Meta,
    setup: &Setup,
    vertices: &[[f32; 3]],
    normals: &[[f32; 3]],
    objects: &[u32],
    env: Option<Environment<'_>>,
    threads: usize,
) -> Result<GBuffer> {
    meta.validate("<g-buffer meta>")?;
    let nt = objects.len();
    if vertices.len() != 3 * nt || normals.len() != 3 * nt {
        return Err(param(
            "triangles",
            format!("{} vertices and {} normals for {nt} triangles (three each)", vertices.len(), normals.len()),
        ));
    }
    if let Some(t) = objects.iter().position(|&o| o as usize >= setup.objects.len()) {
        return Err(param("triangles", format!("triangle {t} names object {}, of {} objects", objects[t], setup.objects.len())));
    }
    if let Some(k) = vertices.iter().chain(normals).position(|v| !v.iter().all(|c| c.is_finite())) {
        return Err(param("triangles", format!("triangle {}: a vertex or normal is not finite", (k % (3 * nt)) / 3)));
    }
    if setup.sources.len() != meta.lights.len() {
        return Err(param("lights", format!("{} light sources for a rig of {} lights", setup.sources.len(), meta.lights.len())));
    }
    if !(1..=15).contains(&setup.aa) || !(1..=1024).contains(&setup.area_samples) || !(1..=1024).contains(&setup.sun_samples) {
        return Err(param(
            "samples",
            format!("aa {} (1–15), area {} and sun {} samples (1–1024)", setup.aa, setup.area_samples, setup.sun_samples),
        ));
    }
    let f = &setup.frame;
    let finite = |v: &V3| v.iter().all(|c| c.is_finite());
    if ![f.origin, f.top_left, f.right, f.down, f.forward].iter().all(finite) || !(f.clip_start >= 0.0 && f.clip_end > f.clip_start) {
        return Err(param("camera", "a camera frame of finite vectors and clip start < clip end is needed".into()));
    }
    if setup.sources.iter().any(|s| match s {
        Source::Area { position, u, v, normal, strength, .. } => {
            ![*position, *u, *v, *normal, *strength].iter().all(finite) || norm(*normal) == 0.0
        }
        Source::Point { position, radius, strength } => !finite(position) || !finite(strength) || !(*radius >= 0.0),
        Source::Sun { direction, angle, strength } => {
            !finite(direction) || !finite(strength) || norm(*direction) == 0.0 || !(*angle >= 0.0 && *angle < PI)
        }
    }) {
        return Err(param("lights", "a light with a position, direction, size or strength that is not finite".into()));
    }
    if let Some((k, _)) = setup.objects.iter().enumerate().find(|(_, o)| {
        !o.albedo.iter().all(|c| c.is_finite())
            || o.specular.as_ref().is_some_and(|s| {
                !((0.0..=1.0).contains(&s.roughness) && s.ior > 0.0 && s.ior.is_finite() && s.ior_level >= 0.0 && s.ior_level.is_finite())
            })
    }) {
        return Err(param(
            "objects",
            format!("object {k}: a colour that is not finite, or a roughness outside 0–1, an IOR not above 0 or a specular level below 0"),
        ));
    }
    if let Some(&k) = setup.environment_lights.iter().find(|&&k| k >= setup.sources.len()) {
        return Err(param("lights", format!("environment light {k} of {} sources", setup.sources.len())));
    }
    if let Some(e) = &env {
        let n = e.width.checked_mul(e.height).and_then(|n| n.checked_mul(e.channels));
        if e.width == 0 || e.height == 0 || !(e.channels == 3 || e.channels == 4) || n != Some(e.pixels.len()) {
            return Err(param("environment", format!("{} floats for a {}×{}×{} image", e.pixels.len(), e.width, e.height, e.channels)));
        }
        if let Some(i) = e.pixels.iter().position(|v| !v.is_finite()) {
            let (x, y) = ((i / e.channels) % e.width, i / e.channels / e.width);
            return Err(param("environment", format!("pixel ({x}, {y}) is not finite")));
        }
    }
    let extent = vertices.iter().flat_map(|v| v.iter()).fold(1.0f64, |m, &c| m.max(c.abs() as f64));
    let threads = if threads == 0 { std::thread::available_parallelism().map_or(1, |n| n.get()) } else { threads };
    let prefiltered = (!setup.environment_lights.is_empty()).then(|| match &env {
        Some(e) => Prefiltered::new(e, setup.world, setup.world_rotation, threads),
        None => Prefiltered::uniform(setup.world),
    });
    let scene = Scene {
        bvh: Bvh::new(vertices),
        vertices,
        normals,
        objects,
        surfaces: &setup.objects,
        layers: setup.objects.iter().map(|s| s.specular.as_ref().and_then(backdrop::Layer::new)).collect(),
        lights: setup.sources.iter().map(Prepared::new).collect(),
        regions: (0..setup.sources.len()).map(|k| setup.environment_lights.contains(&k)).collect(),
        env,
        prefiltered,
        setup,
        offset: 2e-5 * extent,
    };
    let (w, h, nl) = (meta.width, meta.height, meta.lights.len());
    let mut pixels = vec![Pixel::default(); w * h];
    let mut lit = vec![([0.0f32; 3], 0.0f32); w * h * nl];
    // First what each pixel's centre sees; then a pixel whose 8 neighbours all see the same
    // surface (or sky) as it is traced through its centre alone, and one on an edge with
    // `aa × aa` rays for its coverage.
    let mut class = vec![0u32; w * h];
    rows_in_parallel(threads, class.chunks_mut(w).collect(), |y, row: &mut &mut [u32]| {
        for (x, c) in row.iter_mut().enumerate() {
            *c = scene.class(x, y);
        }
    });
    let edge = |x: usize, y: usize| {
        let c = class[y * w + x];
        (y.saturating_sub(1)..(y + 2).min(h)).any(|yy| (x.saturating_sub(1)..(x + 2).min(w)).any(|xx| class[yy * w + xx] != c))
    };
    let lit_rows: Vec<&mut [([f32; 3], f32)]> =
        if nl > 0 { lit.chunks_mut(w * nl).collect() } else { (0..h).map(|_| &mut [][..]).collect() };
    rows_in_parallel(threads, pixels.chunks_mut(w).zip(lit_rows).collect(), |y, (px, row): &mut (&mut [Pixel], &mut [([f32; 3], f32)])| {
        for x in 0..w {
            px[x] = scene.pixel(x, y, edge(x, y), &mut row[x * nl..(x + 1) * nl]);
        }
    });
    let paint: Vec<denoise::Surfel> = pixels.iter().map(|p| (p.mask > 0.0).then_some((p.position, p.normal))).collect();
    denoise::shares(&paint, &mut lit, w, h, nl, &meta.camera, threads);
    let surfaces: Vec<denoise::Surfel> = pixels.iter().map(|p| p.surface).collect();
    let mut surface_lit: Vec<([f32; 3], f32)> = pixels.iter().map(|p| p.surface_lit).collect();
    denoise::shares(&surfaces, &mut surface_lit, w, h, 1, &meta.camera, threads);
    for (p, (e0, v)) in pixels.iter_mut().zip(surface_lit) {
        p.backdrop = std::array::from_fn(|c| p.backdrop[c] + e0[c] * v);
    }
    let g = GBuffer {
        mask: pixels.iter().map(|p| p.mask).collect(),
        coverage: pixels.iter().map(|p| p.coverage).collect(),
        position: pixels.iter().map(|p| p.position).collect(),
        normal: pixels.iter().map(|p| p.normal).collect(),
        backdrop: pixels.iter().map(|p| p.backdrop).collect(),
        irradiance: (0..nl).map(|l| (0..w * h).map(|i| lit[i * nl + l].0.map(|c| c * lit[i * nl + l].1)).collect()).collect(),
        env: scene.prefiltered.as_ref().map(|_| EnvGloss {
            lights: setup.environment_lights.clone(),
            widths: WIDTHS.to_vec(),
            radiance: (0..WIDTHS.len()).map(|k| pixels.iter().map(|p| p.env_gloss[k]).collect()).collect(),
        }),
        meta,
    };
    Ok(g)
}

#[cfg(test)]
mod tests;
