//! The environment's reflection in the gloss and the flakes (deviation 3 of `preview.rs`): the
//! world's radiance seen along each paint pixel's mirror direction, prefiltered by a lobe at a
//! ladder of widths, with that direction's visibility from the pass.
//!
//! Under an environment the gloss term of Eq. 1 integrates the world's radiance over the lobe:
//! ∫ r_η(θd) e^{(cos Θ − 1)/w²}/(2π w²) L(ωi) V(ωi) cos σ dωi ≈ r_η(ϑ) cos ϑ · V · L̄, with m the
//! mirror direction of the view and L̄ the world averaged by the lobe times cos σ, cut at the
//! horizon (the Fresnel factor taken at m, exact as w → 0; its share of the uniform world's
//! reflection in the albedo tables). L̄ is the world prefiltered by a kernel e^{(cos Θ − 1)/w'²}
//! looked up along one direction: the product's mean direction and the width w' of equal mean
//! resultant length ([`LobeMoments`]); towards grazing views the product is narrower than the
//! lobe and lies towards the normal (white pearl's gloss at 85°: 22° from m, w' 0.28 for w 0.33). The flake term,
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

/// The first moment of the lobe e^{(cos Θ − 1)/w²} about the mirror direction times the light's
/// cos σ, cut at the horizon, per view cosine and width (the tables' axes): its mean direction,
/// bent from the mirror direction towards the normal by `bend`, and the width w' whose kernel
/// has the same mean resultant length R (coth κ − 1/κ = R for e^{κ(cos Θ − 1)}, κ = 1/w'²). The
/// world prefiltered at w' along the mean direction is the product's average of the world to
/// second order about it. Over a horizon band and a soft box, at views 30°–85°, surfaces tilted
/// 0° and 40° and w 0.06–0.8, the mean |log error| of that lookup against the product's average
/// is 0.063 (max 0.23), and was 0.128 (max 0.39) with the first-order bend atan(w² tan ϑ) at the
/// lobe's own width, which this replaces: at grazing views that kernel reached past the horizon
/// and looked up the world through the surface (`the_lookup_is_the_cosine_weighed_lobes_average…`).
pub struct LobeMoments {
    bend: Vec<f64>,
    width: Vec<f64>,
}

impl LobeMoments {
    /// The tables, computed once per process (41 view cosines × 25 widths, ≈ 20 ms).
    pub fn shared() -> &'static LobeMoments {
        static TABLE: std::sync::OnceLock<LobeMoments> = std::sync::OnceLock::new();
        TABLE.get_or_init(LobeMoments::new)
    }

    fn new() -> LobeMoments {
        let (mut bend, mut width) = (vec![0.0; NC * NW], vec![0.0; NC * NW]);
        for i in 0..NC {
            let c = node_c(i);
            let s = (1.0 - c * c).sqrt();
            for j in 0..NW {
                let (b, we) = lobe_moments([s, 0.0, c], node_w(j));
                bend[i * NW + j] = b;
                width[i * NW + j] = we;
            }
        }
        LobeMoments { bend, width }
    }

    /// (bend towards the normal in radians, w') at view cosine `c` and width `w`.
    pub fn at(&self, c: f64, w: f64) -> (f64, f64) {
        (Albedo::at(&self.bend, c, w), Albedo::at(&self.width, c, w).min(w))
    }
}

/// [`LobeMoments`] of one view `wo` (x–z plane): the product's integral and first moment by
/// [`integrate_about_mirror`] over Θ ≤ min(6w, π), the mean resultant length's κ by bisection in
/// log κ.
fn lobe_moments(wo: [f64; 3], w: f64) -> (f64, f64) {
    let m = [-wo[0], -wo[1], wo[2]];
    let [p0, px, pz] = integrate_about_mirror(wo, (6.0 * w).min(PI), |wi, cos_spec| {
        let p = ((cos_spec - 1.0) / (w * w)).exp() * wi[2];
        [p, p * wi[0], p * wi[2]]
    });
    let len = (px * px + pz * pz).sqrt();
    if !(p0 > 0.0 && len > 0.0) {
        return (0.0, w);
    }
    // The mean direction (in the plane of m and the normal) and its angle from m.
    let bend = ((px * m[0] + pz * m[2]) / len).clamp(-1.0, 1.0).acos();
    let r = (len / p0).min(1.0 - 1e-15);
    let mean_len = |kappa: f64| 1.0 / kappa.tanh() - 1.0 / kappa;
    let (mut lo, mut hi) = (1e-4f64.ln(), 1e12f64.ln());
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if mean_len(mid.exp()) < r {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    // w' = κ^{−1/2}, ln κ = (lo + hi)/2.
    (bend, (-0.25 * (lo + hi)).exp())
}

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

    /// The world averaged by a kernel of width `w`: the rungs about it blended in log w
    /// ([`blend_in`]).
    pub fn lookup_width(&self, w: f64, d: [f64; 3]) -> [f64; 3] {
        let (a, b, t) = blend_in(&WIDTHS, w);
        if t == 0.0 {
            return self.lookup(a, d);
        }
        let (u, v, t) = (self.lookup(a, d), self.lookup(b, d), t as f64);
        std::array::from_fn(|c| u[c] * (1.0 - t) + v[c] * t)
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
                let [g] = integrate_about_mirror(wo, (6.0 * w).min(PI), |wi, cos_spec| {
                    let inv = crate::model::Invariants::new(wi, wo);
                    let (geo, _) = crate::model::Geometry::from_invariants(&inv, eta);
                    [geo.r_gloss * ((cos_spec - 1.0) / (w * w)).exp() / (2.0 * PI * w * w) * wi[2]]
                });
                gloss[i * NW + j] = g / (r * c);
                // A flake population of √δ = w: about 2η'√δ wide seen from the air.
                let delta = w * w;
                let norm = 1.0 / (2.0 * PI * delta * crate::model::flake_norm(delta));
                let [f] = integrate_about_mirror(wo, (6.0 * mag * w).min(PI), |wi, _| {
                    let inv = crate::model::Invariants::new(wi, wo);
                    let (geo, _) = crate::model::Geometry::from_invariants(&inv, eta);
                    [geo.f * ((geo.cos_beta - 1.0) / delta).exp() * norm * wi[2]]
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

/// ∫ g(ωi, cos Θ) dωi, each of g's N components, over Θ ≤ `theta_max` from the mirror direction
/// of `wo` (in the x–z plane), by the midpoint rule in Θ and φ (φ over half the circle, doubled:
/// g is symmetric about the plane of incidence); directions below the horizon count 0.
fn integrate_about_mirror<const N: usize>(wo: [f64; 3], theta_max: f64, g: impl Fn([f64; 3], f64) -> [f64; N]) -> [f64; N] {
    let m = [-wo[0], -wo[1], wo[2]];
    let e1 = [wo[2], 0.0, wo[0]];
    let (nt, np) = (96, 32);
    let (dt, dp) = (theta_max / nt as f64, PI / np as f64);
    let mut sum = [0.0; N];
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
            for (s, v) in sum.iter_mut().zip(g(wi, ct)) {
                *s += v * st * dt * dp;
            }
        }
    }
    sum.map(|s| 2.0 * s)
}

#[cfg(test)]
mod tests;
