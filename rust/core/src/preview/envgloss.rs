//! The environment's reflection in the gloss and the flakes (deviation 3 of `preview.rs`): the
//! world's radiance seen along each paint pixel's mirror direction, prefiltered by a lobe at a
//! ladder of widths, with that direction's visibility from the pass.
//!
//! Under an environment the gloss term of Eq. 1 integrates the world's radiance over the lobe:
//! ∫ r_η(θd) e^{(cos Θ − 1)/w²}/(2π w²) L(ωi) V(ωi) cos σ dωi ≈ r_η(ϑ) cos ϑ · V(m) · L_w(m), with m
//! the mirror direction of the view and L_w the radiance averaged by the kernel e^{(cos Θ − 1)/w²}
//! about m (Fresnel factor, cosine and visibility taken at m, exact as w → 0). The flake term,
//! written over the flake normal h (dωi = dωh / (dωh/dωi), the Jacobian of `prepare.rs`), is
//! ∫ R_k t_η cos θd̄/cos ϑ̄ P_k(β) L dωh ≈ t_η(ϑ, ϑ) R_k V(m) L_{w_k}(m) at the mirror direction,
//! P_k normalised over h; a flake tilted by β turns the light by about 2η'β, η' = η √(cos ϑ̄/cos ϑ)
//! (the refraction's magnification, η across the plane and η cos ϑ̄/cos ϑ along it, as a
//! geometric mean), so P_k's e^{(cos β − 1)/δ_k} is the kernel of width w_k = 2η'√δ_k.
//! The environment's 16 median-cut regions keep the shade, as point lights, and lose their gloss
//! and flakes: a region of 1–2 sr widened by its tile spread a glow over every pixel whose mirror
//! direction fell in it, where Cycles shows the floor or the world's dark lower half (README
//! "Exact preview").

use super::trace::Environment;
use std::f64::consts::PI;

/// The ladder of lobe widths w (radians) the radiance is prefiltered at, 0.01 × 2.4^j; a lobe
/// between two rungs blends them linearly in log w, below the first or above the last takes
/// that rung.
pub const WIDTHS: [f64; 6] = [0.01, 0.024, 0.0576, 0.13824, 0.331776, 0.7962624];

/// `widths` as (ln w₀, 1/ln ratio) where they are log-uniform (a rung's index is then
/// (ln w − ln w₀)/ln ratio), else `None`.
pub fn log_ladder(widths: &[f64]) -> Option<(f32, f32)> {
    if widths.len() < 2 {
        return None;
    }
    let step = (widths[1] / widths[0]).ln();
    let uniform = widths.windows(2).all(|p| ((p[1] / p[0]).ln() - step).abs() < 1e-6 * step.abs());
    (uniform && step > 0.0).then(|| (widths[0].ln() as f32, (1.0 / step) as f32))
}

/// The view cosines' axis of the albedo tables: `c` as a node index and the next node's weight.
#[inline]
pub fn cos_node(c: f32) -> (usize, f32) {
    let x = ((c - 0.02) / 0.98 * (NC - 1) as f32).clamp(0.0, (NC - 1) as f32);
    let i = (x as usize).min(NC - 2);
    (i, x - i as f32)
}

/// Nodes on the albedo tables' view-cosine axis.
pub const COS_NODES: usize = NC;

/// The kernel's support: e^{(cos Θ − 1)/w²} < e^{−8} beyond Θ = 4w.
const SUPPORT: f64 = 4.0;

/// A paint's w as two rungs of `widths` (increasing) and the second's weight.
pub fn blend_in(widths: &[f64], w: f64) -> (usize, usize, f32) {
    let n = widths.len();
    if n == 0 || !(w > widths[0]) {
        return (0, 0, 0.0);
    }
    if w >= widths[n - 1] {
        return (n - 1, n - 1, 0.0);
    }
    let k = widths.iter().rposition(|&x| x <= w).unwrap_or(0);
    let t = (w / widths[k]).ln() / (widths[k + 1] / widths[k]).ln();
    (k, k + 1, t as f32)
}

/// One rung: an equirectangular image (top row at elevation +90°, as `envmap` orders rows
/// bottom first: row 0 is the lowest), the radiance averaged by the kernel of width w.
struct Rung {
    width: usize,
    height: usize,
    rgb: Vec<[f64; 3]>,
}

/// Direction of texel (x, y) of a `w × h` equirectangular image, rows bottom first, with the
/// same convention as the tracer's background lookup: φ = π − 2π(x + ½)/w, elevation from
/// −90° at the bottom.
fn texel_direction(x: usize, y: usize, w: usize, h: usize) -> ([f64; 3], f64) {
    let phi = PI - 2.0 * PI * (x as f64 + 0.5) / w as f64;
    let el = ((y as f64 + 0.5) / h as f64 - 0.5) * PI;
    ([el.cos() * phi.cos(), el.cos() * phi.sin(), el.sin()], el)
}

/// The world's radiance prefiltered at every rung: the image (strength and rotation applied as
/// the tracer's background does), or a uniform world.
pub struct Prefiltered {
    rungs: Vec<Rung>,
    uniform: Option<[f64; 3]>,
    rotation: f64,
}

impl Prefiltered {
    /// A uniform world of radiance `rgb`: the same at every width and direction.
    pub fn uniform(rgb: [f64; 3]) -> Prefiltered {
        Prefiltered { rungs: Vec::new(), uniform: Some(rgb), rotation: 0.0 }
    }

    /// The image `env` times `strength`, turned by `rotation` about the vertical.
    pub fn new(env: &Environment, strength: [f64; 3], rotation: f64, threads: usize) -> Prefiltered {
        let rungs = WIDTHS
            .iter()
            .enumerate()
            .map(|(k, &w)| {
                // Texels of about w/1.5, at most the image's own. The first rung is the image
                // itself (at most 1024 × 512): a mirror, the kernel about a texel wide.
                let width = if k == 0 { 1024 } else { ((2.0 * PI * 1.5 / w).ceil() as usize).clamp(32, 1024) };
                let width = width.min(env.width.max(2));
                let width = width + width % 2;
                let height = (width / 2).max(1);
                let src = downsample(env, width, height, strength);
                let rgb = if k == 0 { src } else { convolve(&src, width, height, w, threads) };
                Rung { width, height, rgb }
            })
            .collect();
        Prefiltered { rungs, uniform: None, rotation }
    }

    /// The prefiltered radiance along world direction `d` at rung `k` (bilinear).
    pub fn lookup(&self, k: usize, d: [f64; 3]) -> [f64; 3] {
        if let Some(u) = self.uniform {
            return u;
        }
        let r = &self.rungs[k];
        let (c, s) = (self.rotation.cos(), self.rotation.sin());
        let d = [c * d[0] - s * d[1], s * d[0] + c * d[1], d[2]];
        super::envmap::equirect_bilinear(d, r.width, r.height, |x, y| r.rgb[y * r.width + x])
    }
}

/// The image averaged over the texels of a `width × height` grid (each source texel weighed by
/// its solid angle, cos of its elevation), times `strength`.
fn downsample(env: &Environment, width: usize, height: usize, strength: [f64; 3]) -> Vec<[f64; 3]> {
    let mut sum = vec![[0.0f64; 4]; width * height];
    for y in 0..env.height {
        let el = ((y as f64 + 0.5) / env.height as f64 - 0.5) * PI;
        let wgt = el.cos().max(1e-9);
        let ty = (y * height / env.height).min(height - 1);
        for x in 0..env.width {
            let tx = (x * width / env.width).min(width - 1);
            let i = (y * env.width + x) * env.channels;
            let v = super::envmap::radiance(&env.pixels[i..i + 3]);
            let s = &mut sum[ty * width + tx];
            for c in 0..3 {
                s[c] += wgt * v[c];
            }
            s[3] += wgt;
        }
    }
    sum.iter().map(|s| std::array::from_fn(|c| if s[3] > 0.0 { strength[c] * s[c] / s[3] } else { 0.0 })).collect()
}

/// The kernel e^{(cos Θ − 1)/w²}, weighed by each texel's solid angle, normalised to a mean.
fn convolve(src: &[[f64; 3]], width: usize, height: usize, w: f64, threads: usize) -> Vec<[f64; 3]> {
    let dirs: Vec<([f64; 3], f64)> = (0..height).flat_map(|y| (0..width).map(move |x| texel_direction(x, y, width, height))).collect();
    let radius = (SUPPORT * w).min(PI);
    let (cos_r, inv_w2) = (radius.cos(), 1.0 / (w * w));
    let dy = PI / height as f64;
    let mut out = vec![[0.0f64; 3]; width * height];
    let rows: Vec<&mut [[f64; 3]]> = out.chunks_mut(width).collect();
    let next = std::sync::atomic::AtomicUsize::new(0);
    let rows: Vec<std::sync::Mutex<&mut [[f64; 3]]>> = rows.into_iter().map(std::sync::Mutex::new).collect();
    std::thread::scope(|s| {
        for _ in 0..threads.max(1) {
            s.spawn(|| loop {
                let ty = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                if ty >= height {
                    break;
                }
                let mut row = rows[ty].lock().unwrap_or_else(|e| e.into_inner());
                let el_t = dirs[ty * width].1;
                let (y_lo, y_hi) = (
                    ((el_t - radius) / dy + height as f64 / 2.0 - 0.5).floor().max(0.0) as usize,
                    (((el_t + radius) / dy + height as f64 / 2.0 - 0.5).ceil().max(0.0) as usize).min(height - 1),
                );
                for (tx, o) in row.iter_mut().enumerate() {
                    let (d_t, _) = dirs[ty * width + tx];
                    let (mut acc, mut norm) = ([0.0f64; 3], 0.0f64);
                    for sy in y_lo..=y_hi {
                        let el_s = dirs[sy * width].1;
                        // The columns within the support: cos dist = sin el_t sin el_s + cos el_t cos el_s cos Δφ.
                        let (a, b) = (el_t.sin() * el_s.sin(), el_t.cos() * el_s.cos());
                        let half = if b <= 1e-12 {
                            width
                        } else {
                            let c = (cos_r - a) / b;
                            if c <= -1.0 {
                                width
                            } else if c >= 1.0 {
                                0
                            } else {
                                ((c.acos() / (2.0 * PI) * width as f64).ceil() as usize + 1).min(width)
                            }
                        };
                        let omega = el_s.cos();
                        let cols: Box<dyn Iterator<Item = usize>> = if 2 * half + 1 >= width {
                            Box::new(0..width)
                        } else {
                            Box::new((0..=2 * half).map(|j| (tx + width + j - half) % width))
                        };
                        for sx in cols {
                            let (d_s, _) = dirs[sy * width + sx];
                            let cos_t = d_t[0] * d_s[0] + d_t[1] * d_s[1] + d_t[2] * d_s[2];
                            if cos_t < cos_r {
                                continue;
                            }
                            let k = ((cos_t - 1.0) * inv_w2).exp() * omega;
                            let v = src[sy * width + sx];
                            for c in 0..3 {
                                acc[c] += k * v[c];
                            }
                            norm += k;
                        }
                    }
                    *o = if norm > 0.0 { acc.map(|v| v / norm) } else { src[ty * width + tx] };
                }
            });
        }
    });
    out
}

/// View cosines of the albedo tables: 0.02 … 1, evenly.
const NC: usize = 41;
/// Lobe widths of the tables (gloss w, or a flake population's √δ), log-spaced.
const NW: usize = 25;
const W_MIN: f64 = 0.004;
const W_MAX: f64 = 1.0;

/// How much of a lobe's reflection of a uniform world the mirror-direction approximation keeps:
/// the gloss's ∫ r_η e^{(cos Θ − 1)/w²}/(2π w²) cos σ dωi over r_η(ϑ) cos ϑ, and a flake
/// population's ∫ f P_δ(β) cos σ dωi over t_η(ϑ, ϑ), per view cosine and width, for one η. Both
/// are 1 as the width goes to 0; a broad lobe at an oblique view loses what falls beyond the
/// horizon and where t_η(σ) and the Fresnel factor differ from theirs at the mirror direction
/// (white pearl at 60°: 0.72 of it). The environment's reflection is multiplied by it, so that a
/// uniform world reflects as the model integrated over the hemisphere.
pub struct Albedo {
    pub eta: f64,
    gloss: Vec<f64>,
    flakes: Vec<f64>,
}

fn node_c(i: usize) -> f64 {
    0.02 + 0.98 * i as f64 / (NC - 1) as f64
}

fn node_w(j: usize) -> f64 {
    W_MIN * (W_MAX / W_MIN).powf(j as f64 / (NW - 1) as f64)
}

impl Albedo {
    /// The tables for `eta`, computed once per process and η (every view of a batch shares the
    /// binder's η; a table takes about 0.25 s).
    pub fn shared(eta: f64) -> std::sync::Arc<Albedo> {
        use std::sync::{Arc, Mutex, OnceLock};
        static CACHE: OnceLock<Mutex<Vec<Arc<Albedo>>>> = OnceLock::new();
        let mut cache = CACHE.get_or_init(Default::default).lock().unwrap_or_else(|e| e.into_inner());
        if let Some(a) = cache.iter().find(|a| a.eta.to_bits() == eta.to_bits()) {
            return a.clone();
        }
        let a = Arc::new(Albedo::new(eta));
        if cache.len() >= 4 {
            cache.remove(0);
        }
        cache.push(a.clone());
        a
    }

    pub fn new(eta: f64) -> Albedo {
        let (mut gloss, mut flakes) = (vec![0.0; NC * NW], vec![0.0; NC * NW]);
        for i in 0..NC {
            let c = node_c(i);
            let s = (1.0 - c * c).sqrt();
            let wo = [s, 0.0, c];
            let r = crate::fresnel::fresnel(c, eta);
            let t = (1.0 - r) * (1.0 - r);
            let c_in = crate::fresnel::refracted_cos_at_least(c, eta, 1e-12);
            let mag = 2.0 * eta * (c_in / c).sqrt();
            for j in 0..NW {
                let w = node_w(j);
                // The gloss lobe: width w about the mirror direction.
                let g = integrate_about_mirror(wo, (6.0 * w).min(PI), |wi, cos_spec| {
                    let inv = crate::model::Invariants::new(wi, wo);
                    let (geo, _) = crate::model::Geometry::from_invariants(&inv, eta);
                    geo.r_gloss * ((cos_spec - 1.0) / (w * w)).exp() / (2.0 * PI * w * w) * wi[2]
                });
                gloss[i * NW + j] = g / (r * c);
                // A flake population of √δ = w: about 2η'√δ wide seen from the air.
                let delta = w * w;
                let norm = 1.0 / (2.0 * PI * delta * crate::model::flake_norm(delta));
                let f = integrate_about_mirror(wo, (6.0 * mag * w).min(PI), |wi, _| {
                    let inv = crate::model::Invariants::new(wi, wo);
                    let (geo, _) = crate::model::Geometry::from_invariants(&inv, eta);
                    geo.f * ((geo.cos_beta - 1.0) / delta).exp() * norm * wi[2]
                });
                flakes[i * NW + j] = f / t;
            }
        }
        Albedo { eta, gloss, flakes }
    }

    fn at(table: &[f64], c: f64, w: f64) -> f64 {
        let x = ((c - 0.02) / 0.98 * (NC - 1) as f64).clamp(0.0, (NC - 1) as f64);
        let y = ((w.max(W_MIN) / W_MIN).ln() / (W_MAX / W_MIN).ln() * (NW - 1) as f64).clamp(0.0, (NW - 1) as f64);
        let (i, j) = ((x as usize).min(NC - 2), (y as usize).min(NW - 2));
        let (fx, fy) = (x - i as f64, y - j as f64);
        let v = |a: usize, b: usize| table[a * NW + b];
        (v(i, j) * (1.0 - fx) + v(i + 1, j) * fx) * (1.0 - fy) + (v(i, j + 1) * (1.0 - fx) + v(i + 1, j + 1) * fx) * fy
    }

    /// The gloss's shares at width `w` and every view-cosine node (a frame's, read per pixel
    /// with [`cos_node`]).
    pub fn gloss_row(&self, w: f64) -> [f32; NC] {
        std::array::from_fn(|i| Albedo::at(&self.gloss, node_c(i), w) as f32)
    }

    /// A flake population's shares at √δ and every view-cosine node.
    pub fn flake_row(&self, sqrt_delta: f64) -> [f32; NC] {
        std::array::from_fn(|i| Albedo::at(&self.flakes, node_c(i), sqrt_delta) as f32)
    }
}

/// ∫ g(ωi, cos Θ) dωi over Θ ≤ `theta_max` from the mirror direction of `wo` (in the x–z plane),
/// by the midpoint rule in Θ and φ (φ over half the circle, doubled: g is symmetric about the
/// plane of incidence); directions below the horizon count 0.
fn integrate_about_mirror(wo: [f64; 3], theta_max: f64, g: impl Fn([f64; 3], f64) -> f64) -> f64 {
    let m = [-wo[0], -wo[1], wo[2]];
    let e1 = [wo[2], 0.0, wo[0]];
    let (nt, np) = (96, 32);
    let (dt, dp) = (theta_max / nt as f64, PI / np as f64);
    let mut sum = 0.0;
    for a in 0..nt {
        let th = (a as f64 + 0.5) * dt;
        let (st, ct) = th.sin_cos();
        for b in 0..np {
            let ph = (b as f64 + 0.5) * dp;
            let (sp, cp) = ph.sin_cos();
            let wi = [ct * m[0] + st * cp * e1[0], st * sp, ct * m[2] + st * cp * e1[2]];
            if wi[2] <= 0.0 {
                continue;
            }
            sum += g(wi, ct) * st * dt * dp;
        }
    }
    2.0 * sum
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(w: usize, h: usize, f: impl Fn([f64; 3]) -> f64) -> Vec<f32> {
        let mut px = Vec::with_capacity(w * h * 3);
        for y in 0..h {
            for x in 0..w {
                let (d, _) = texel_direction(x, y, w, h);
                let v = f(d) as f32;
                px.extend_from_slice(&[v, 0.5 * v, 0.25]);
            }
        }
        px
    }

    #[test]
    fn a_uniform_image_stays_uniform_at_every_width() {
        let px = image(256, 128, |_| 2.0);
        let env = Environment { pixels: &px, width: 256, height: 128, channels: 3 };
        let p = Prefiltered::new(&env, [1.0, 2.0, 0.5], 0.3, 2);
        for k in 0..WIDTHS.len() {
            for d in [[0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [0.0, -1.0, 0.0], [0.3, 0.4, -0.866]] {
                let v = p.lookup(k, d);
                assert!((v[0] - 2.0).abs() < 1e-9 && (v[1] - 2.0).abs() < 1e-9 && (v[2] - 0.125).abs() < 1e-9, "{k}: {v:?}");
            }
        }
    }

    #[test]
    fn the_prefiltered_radiance_is_the_lobe_average_of_a_smooth_world() {
        // L = 1 + z (elevation's sine): the kernel's mean about m of a linear function is
        // 1 + m_z·⟨cos Θ⟩, ⟨cos Θ⟩ = coth(1/w²) − w² over the sphere (exact for the full kernel).
        let px = image(1024, 512, |d| 1.0 + d[2]);
        let env = Environment { pixels: &px, width: 1024, height: 512, channels: 3 };
        let p = Prefiltered::new(&env, [1.0; 3], 0.0, 2);
        for (k, &w) in WIDTHS.iter().enumerate().skip(1).take(4) {
            let mean_cos = 1.0 / (1.0 / (w * w)).tanh() - w * w;
            for m in [[0.0f64, 0.0, 1.0], [0.8, 0.0, 0.6], [0.0, 0.96, 0.28], [0.6, 0.0, -0.8]] {
                let want = 1.0 + m[2] * mean_cos;
                let got = p.lookup(k, m)[0];
                // The kernel cut at 4w and the texels' grid, of a world between 0 and 2: 0.01
                // (measured up to 0.006, at the pole of the 32 × 16 rung of w = 0.35).
                assert!((got - want).abs() < 0.01, "w {w} m {m:?}: {got} against {want}");
            }
        }
    }

    #[test]
    fn blend_takes_the_rungs_around_w_in_log_w() {
        assert_eq!(blend_in(&WIDTHS, 0.005), (0, 0, 0.0));
        assert_eq!(blend_in(&WIDTHS, 2.0), (5, 5, 0.0));
        let (a, b, t) = blend_in(&WIDTHS, (WIDTHS[2] * WIDTHS[3]).sqrt());
        assert_eq!((a, b), (2, 3));
        assert!((t - 0.5).abs() < 1e-6);
        let (l0, inv) = log_ladder(&WIDTHS).expect("the ladder is log-uniform");
        assert!((((WIDTHS[4].ln() as f32) - l0) * inv - 4.0).abs() < 1e-5);
        assert!(log_ladder(&[0.01, 0.02, 0.05]).is_none());
    }
}
