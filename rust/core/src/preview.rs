//! The exact fast preview of a predefined view ([Ershov2004] Sect. 8): a view's G-buffer
//! ([`gbuffer`]) is shaded by the model of Eq. 1 itself, every paint pixel × every light:
//!
//!   L(pixel) = Σ_l f(wi_l, wo) · E_l,   E_l = the light's irradiance E·cos·V from the pass,
//!
//! so a slider move re-shades whole images in milliseconds, and the designer sees the paint the
//! fit and the composition describe, not the Cycles material's approximation of it.
//!
//! Work per frame is split by what it depends on. Everything that depends on the directions only
//! (cosines, the light's angular size) is computed when the G-buffer is loaded; what depends on η
//! too (Fresnel factors, refracted cosines, cos β) when η changes — a design move never changes
//! η; the frame itself evaluates the two lobes (w, δ) and sums the colours (R_eff, a_eff):
//! two exponentials per pixel and light, eight pixels at a time, on every core.
//!
//! Deviations, each an approximation of a finite light by its centre direction, named:
//! 1. A light of angular radius α (an area light, a sun's disc, a region of the environment) is
//!    shaded at its centre direction with the lobes widened by the light's spread, the Gaussian
//!    rule for a lobe convolved with a uniform disc: w_e² = w² + α²/4 for the gloss, and
//!    δ_e = δ + (α²/4)·(cos σ / (2η cos σ̄))² for the flakes (the refracted half vector moves by
//!    half the refracted light's angle). For a point or a sun of angle 0 (α = 0) the preview is
//!    Eq. 1 exactly; the fidelity test measures the rest.
//! 2. Sparkle: the flake term of a pixel is the mean over the flakes in its footprint. The number
//!    of flakes that mirror light l into the pixel is Poisson with mean λ = N_px · P_e(β) · Ω_h
//!    (N_px visible flakes in the footprint, Ω_h the light's solid angle mapped to refracted half
//!    vectors), so the pixel shows the flake term × K/λ, K ~ Poisson(λ) (deterministic per pixel
//!    and light). Its mean is the flake term; its contrast fades as 1/√λ when the view is far.

pub mod envmap;
pub mod gbuffer;
pub mod tonemap;

use crate::model::{flake_norm, Effective, Geometry, Invariants, MAX_LOBES};
use crate::rgb::Rgb;
use gbuffer::{GBuffer, Light};
use std::f64::consts::PI;
use std::sync::Arc;
use std::sync::{Condvar, Mutex};
use std::thread::JoinHandle;
use wide::{f32x8, CmpGt};

const LANES: usize = 8;

/// Per pixel and light, what depends on the directions only.
#[derive(Debug, Clone, Copy, Default)]
struct Directions {
    cos_sigma: f64,
    cos_theta: f64,
    /// wi · wo.
    dot: f64,
    /// The light's angular radius squared (α²) seen from the pixel.
    alpha2: f64,
    /// Solid angle of the light (sr), at least [`MIN_LIGHT_SOLID_ANGLE`].
    omega: f64,
}

/// A point light has no size, but a flake mirrors a light over a cone of the flake's own
/// roughness: the sparkle's solid angle is at least that of a 1° cone.
const MIN_LIGHT_SOLID_ANGLE: f64 = PI * (PI / 180.0) * (PI / 180.0);

/// Eight pixels × one light, prepared for one η (structure of arrays, f32).
#[derive(Debug, Clone, Copy, Default)]
struct Block {
    e: [[f32; LANES]; 3],
    /// r_η(θd), the gloss Fresnel factor.
    r_gloss: [f32; LANES],
    /// cos Θ − 1 (≤ 0), from f64 so that it keeps its digits near the mirror direction.
    cs1: [f32; LANES],
    /// α²/4, the gloss widening.
    gloss_a2: [f32; LANES],
    /// f = t_η / (4η² cos σ̄ cos ϑ̄).
    f: [f32; LANES],
    /// cos β − 1.
    cb1: [f32; LANES],
    /// The flake widening (deviation 1).
    flake_a2: [f32; LANES],
}

/// The sparkle's part of a [`Block`], apart so that a frame without sparkle does not read it.
#[derive(Debug, Clone, Copy, Default)]
struct SparkleBlock {
    /// N_px / n_vis · Ω_h: λ = n_vis · this · P_e(β) (deviation 2).
    sparkle: [f32; LANES],
    /// Standard normal deviate and its uniform, fixed per pixel and light.
    z: [f32; LANES],
    u: [f32; LANES],
}

/// The options of one frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrameOptions {
    /// Visible flakes per mm² (the `sparkle_density` attribute); `None`: no sparkle.
    pub sparkle_density: Option<f64>,
    /// Threads (0: all cores).
    pub threads: usize,
}

/// What the η-dependent preparation reads: the camera, the rig and the paint pixels' surface.
struct View {
    camera: gbuffer::Camera,
    rig: Vec<Light>,
    /// Paint pixels (row-major index, top row first), padded to whole blocks with `u32::MAX`.
    pixels: Vec<u32>,
    /// Position and shading normal of each paint pixel.
    surface: Vec<([f32; 3], [f32; 3])>,
}

impl View {
    /// The directions at paint pixel `k` for every light (f64, from the f32 surface point), and
    /// the pixel's footprint on the surface (mm²).
    fn directions(&self, k: usize, out: &mut Vec<Directions>) -> f64 {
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

    /// [`Preview::prepare`] for the blocks from `b0` on.
    fn prepare(&self, eta: f64, b0: usize, blocks: &mut [Block], sparkle: &mut [SparkleBlock], shade: &mut [[[f32; LANES]; 3]], nl: usize) {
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
                    let cs_in = (1.0 - (1.0 - cs * cs) / (eta * eta)).max(1e-12).sqrt();
                    let ct_in = (1.0 - (1.0 - ct * ct) / (eta * eta)).max(1e-12).sqrt();
                    let dot_in = (d.dot - cs * ct) / (eta * eta) + cs_in * ct_in;
                    let cos_d_in = (0.5 * (1.0 + dot_in)).max(1e-6).sqrt();
                    let slope = cs / (2.0 * eta * cs_in);
                    // dω_h/dω_i: refraction cos σ/(η² cos σ̄), reflection's 1/(4 cos θd).
                    let jac = cs / (eta * eta * cs_in) / (4.0 * cos_d_in);
                    for c in 0..3 {
                        shade_b[c][lane] += blk.e[c][lane] * (g.t_eta / PI) as f32;
                    }
                    blk.r_gloss[lane] = g.r_gloss as f32;
                    blk.cs1[lane] = (inv.cos_theta_spec - 1.0).min(0.0) as f32;
                    blk.gloss_a2[lane] = (0.25 * d.alpha2) as f32;
                    blk.f[lane] = g.f as f32;
                    blk.cb1[lane] = (g.cos_beta - 1.0).min(0.0) as f32;
                    blk.flake_a2[lane] = (0.25 * d.alpha2 * slope * slope) as f32;
                    sp.sparkle[lane] = (footprint * d.omega * jac) as f32;
                    let u = uniform(((self.pixels[k] as u64) << 8) ^ l as u64);
                    sp.u[lane] = u as f32;
                    sp.z[lane] = normal_quantile(u) as f32;
                }
            }
        }
    }
}

/// `v[r]`, or nothing where `v` is empty (the sparkle's data before a frame asked for it).
fn part<T>(v: &[T], r: std::ops::Range<usize>) -> &[T] {
    if v.is_empty() {
        &[]
    } else {
        &v[r]
    }
}

/// The η-prepared pixels × lights.
#[derive(Clone)]
struct Prepared {
    blocks: Vec<Block>,
    sparkle: Vec<SparkleBlock>,
    /// Per block of pixels: Σ_l E_l t_η/π per channel (the shade term without a_eff).
    shade: Vec<[[f32; LANES]; 3]>,
}

type Rows = Vec<[[f32; LANES]; 3]>;

/// One frame's share for a worker: blocks `start..start + take`.
struct Job {
    data: Arc<Prepared>,
    consts: FrameConsts,
    start: usize,
    take: usize,
    nl: usize,
    out: Rows,
}

/// A one-message mailbox between two threads: a mutex and a condition variable. Waiting on it
/// allocates nothing (futexes); std's channels allocate a thread's wait context the first time
/// that thread blocks, which could fall in any frame.
struct Mailbox<T> {
    /// The message, and whether the mailbox is closed.
    slot: Mutex<(Option<T>, bool)>,
    changed: Condvar,
}

impl<T> Mailbox<T> {
    fn new() -> Mailbox<T> {
        Mailbox { slot: Mutex::new((None, false)), changed: Condvar::new() }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, (Option<T>, bool)> {
        // Nothing panics while holding the lock, so a poisoned one still holds whole data.
        self.slot.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Puts a message once the slot is free; gives it back if the mailbox is closed.
    fn put(&self, v: T) -> Result<(), T> {
        let mut g = self.lock();
        while g.0.is_some() && !g.1 {
            g = self.changed.wait(g).unwrap_or_else(|e| e.into_inner());
        }
        if g.1 {
            return Err(v);
        }
        g.0 = Some(v);
        drop(g);
        self.changed.notify_all();
        Ok(())
    }

    /// Takes the message once there is one; None once the mailbox is closed and empty.
    fn take(&self) -> Option<T> {
        let mut g = self.lock();
        loop {
            if let Some(v) = g.0.take() {
                drop(g);
                self.changed.notify_all();
                return Some(v);
            }
            if g.1 {
                return None;
            }
            g = self.changed.wait(g).unwrap_or_else(|e| e.into_inner());
        }
    }

    fn close(&self) {
        self.lock().1 = true;
        self.changed.notify_all();
    }
}

/// Closes a mailbox when dropped: a worker's mailboxes close with its thread, even by a panic,
/// so a frame neither waits for its reply nor for room to send it more work; it shades that
/// share itself.
struct CloseOnDrop<T>(Arc<Mailbox<T>>);

impl<T> Drop for CloseOnDrop<T> {
    fn drop(&mut self) {
        self.0.close();
    }
}

/// A kept thread: frames reach it and come back through one-message mailboxes (no allocation
/// per frame; its result buffer goes back and forth).
struct Worker {
    jobs: Arc<Mailbox<Job>>,
    results: Arc<Mailbox<Rows>>,
    buffer: Option<Rows>,
    pending: Option<(usize, usize)>,
    handle: Option<JoinHandle<()>>,
}

impl Worker {
    fn start() -> Option<Worker> {
        let (jobs, results) = (Arc::new(Mailbox::<Job>::new()), Arc::new(Mailbox::<Rows>::new()));
        let (job_rx, result_tx) = (CloseOnDrop(Arc::clone(&jobs)), CloseOnDrop(Arc::clone(&results)));
        let handle = std::thread::Builder::new()
            .name("flakelab-preview".into())
            .spawn(move || {
                while let Some(mut job) = job_rx.0.take() {
                    let r = job.start * job.nl..(job.start + job.take) * job.nl;
                    let d = &job.data;
                    shade_blocks(
                        &job.consts,
                        &d.blocks[r.clone()],
                        part(&d.sparkle, r),
                        &d.shade[job.start..job.start + job.take],
                        &mut job.out[..job.take],
                        job.nl,
                    );
                    let Job { data, out, .. } = job;
                    drop(data); // before replying: the next preparation may then change the data in place
                    if result_tx.0.put(out).is_err() {
                        break;
                    }
                }
            })
            .ok()?;
        Some(Worker { jobs, results, buffer: None, pending: None, handle: Some(handle) })
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        self.jobs.close(); // the thread's loop ends
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// A loaded view, ready to shade any paint.
pub struct Preview {
    pub width: usize,
    pub height: usize,
    lights: usize,
    view: View,
    /// The mask value of each paint pixel.
    edge_flags: Vec<f32>,
    backdrop: Vec<[f32; 3]>,
    eta: f64,
    /// The prepared pixels, shared (read-only) with the frame's worker threads.
    data: Arc<Prepared>,
    /// Threads that shade a share of every frame, started on the first frame and kept.
    workers: Vec<Worker>,
    /// Per block: the frame's result.
    out: Vec<[[f32; LANES]; 3]>,
    /// The frame, linear RGBA, top row first.
    pub linear: Vec<f32>,
    pub rgba8: Vec<u8>,
}

fn sub(a: [f32; 3], b: [f64; 3]) -> [f64; 3] {
    [b[0] - a[0] as f64, b[1] - a[1] as f64, b[2] - a[2] as f64]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn norm(a: [f64; 3]) -> ([f64; 3], f64) {
    let l = dot(a, a).sqrt();
    ([a[0] / l, a[1] / l, a[2] / l], l)
}

/// A small integer hash (splitmix64) → uniform in (0, 1).
fn uniform(seed: u64) -> f64 {
    let mut z = seed.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
}

/// Φ⁻¹(u), the standard normal quantile (Acklam's rational approximation, relative error < 1.2e-9).
pub fn normal_quantile(u: f64) -> f64 {
    const A: [f64; 6] =
        [-3.969683028665376e1, 2.209460984245205e2, -2.759285104469687e2, 1.383_577_518_672_69e2, -3.066479806614716e1, 2.506628277459239];
    const B: [f64; 5] = [-5.447609879822406e1, 1.615858368580409e2, -1.556989798598866e2, 6.680131188771972e1, -1.328068155288572e1];
    const C: [f64; 6] =
        [-7.784894002430293e-3, -3.223964580411365e-1, -2.400758277161838, -2.549732539343734, 4.374664141464968, 2.938163982698783];
    const D: [f64; 4] = [7.784695709041462e-3, 3.224671290700398e-1, 2.445134137142996, 3.754408661907416];
    let tail = |q: f64| {
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5]) / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    };
    if u < 0.02425 {
        tail((-2.0 * u.ln()).sqrt())
    } else if u > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - u).ln()).sqrt())
    } else {
        let q = u - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

impl Preview {
    /// Loads a G-buffer: its paint pixels' surface points and irradiances, blocked by eight.
    pub fn new(gb: &GBuffer) -> Preview {
        let (w, h) = (gb.meta.width, gb.meta.height);
        let mut pixels: Vec<u32> = (0..w * h).filter(|&i| gb.mask[i] > 0.0).map(|i| i as u32).collect();
        while !pixels.len().is_multiple_of(LANES) {
            pixels.push(u32::MAX);
        }
        let nl = gb.meta.lights.len();
        let blocks_n = pixels.len() / LANES;
        let mut blocks = vec![Block::default(); blocks_n * nl];
        let mut surface = vec![([0.0f32; 3], [0.0f32, 0.0, 1.0]); pixels.len()];
        let mut edge_flags = vec![0.0f32; pixels.len()];
        for (k, &px) in pixels.iter().enumerate() {
            if px == u32::MAX {
                continue;
            }
            let i = px as usize;
            surface[k] = (gb.position[i], gb.normal[i]);
            edge_flags[k] = gb.mask[i];
            for l in 0..nl {
                for c in 0..3 {
                    blocks[(k / LANES) * nl + l].e[c][k % LANES] = gb.irradiance[l][i][c];
                }
            }
        }
        Preview {
            width: w,
            height: h,
            lights: nl,
            view: View { camera: gb.meta.camera.clone(), rig: gb.meta.lights.clone(), pixels, surface },
            edge_flags,
            backdrop: gb.backdrop.clone(),
            eta: f64::NAN,
            data: Arc::new(Prepared { blocks, sparkle: Vec::new(), shade: vec![[[0.0; LANES]; 3]; blocks_n] }),
            workers: Vec::new(),
            out: vec![[[0.0; LANES]; 3]; blocks_n],
            linear: vec![0.0; w * h * 4],
            rgba8: vec![0; w * h * 4],
        }
    }

    /// The G-buffer's mask (1 paint, [`gbuffer::EDGE`] silhouette, 0 backdrop), top row first.
    pub fn mask(&self) -> Vec<f32> {
        let mut m = vec![0.0; self.width * self.height];
        for (k, &px) in self.view.pixels.iter().enumerate() {
            if px != u32::MAX {
                m[px as usize] = self.edge_flags[k];
            }
        }
        m
    }

    /// Paint pixels in the view.
    pub fn paint_pixels(&self) -> usize {
        self.view.pixels.iter().filter(|&&p| p != u32::MAX).count()
    }

    /// Bytes the loaded view holds (the prepared blocks dominate: 4·(9 + 6) bytes per pixel and light).
    pub fn memory_bytes(&self) -> usize {
        self.data.blocks.len() * std::mem::size_of::<Block>()
            + self.data.sparkle.len() * std::mem::size_of::<SparkleBlock>()
            + self.view.surface.len() * 24
            + self.data.shade.len() * (2 + self.workers.len()) * std::mem::size_of::<[[f32; LANES]; 3]>()
            + self.view.pixels.len() * 12
            + self.backdrop.len() * 12
            + self.linear.len() * 4
            + self.rgba8.len()
    }

    /// The η-dependent part (Fresnel factors, refracted cosines, β), once per η, on every core.
    fn prepare(&mut self, eta: f64) {
        if self.eta == eta {
            return;
        }
        let nl = self.lights;
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).max(1);
        let view = &self.view;
        // No worker holds the data between frames, so this changes it in place.
        let data = Arc::make_mut(&mut self.data);
        let per = data.shade.len().div_ceil(threads).max(1);
        std::thread::scope(|s| {
            // The sparkle's data exists only once a frame asked for sparkle.
            let mut sparkle_rest: &mut [SparkleBlock] = &mut data.sparkle;
            for (j, (blocks, shade)) in data.blocks.chunks_mut(per * nl).zip(data.shade.chunks_mut(per)).enumerate() {
                let sparkle = if sparkle_rest.is_empty() {
                    &mut [][..]
                } else {
                    let (mine, tail) = std::mem::take(&mut sparkle_rest).split_at_mut(blocks.len());
                    sparkle_rest = tail;
                    mine
                };
                s.spawn(move || view.prepare(eta, j * per, blocks, sparkle, shade, nl));
            }
        });
        self.eta = eta;
    }

    /// Shades the view with a paint: fills [`Preview::linear`] (RGBA, linear Rec.709, top row
    /// first; alpha 1) and returns it. No allocation after the first frame of an η.
    pub fn shade(&mut self, p: &Effective, opts: FrameOptions) -> &[f32] {
        if opts.sparkle_density.is_some() && self.data.sparkle.is_empty() {
            // The first frame with sparkle: its data, prepared with the rest.
            Arc::make_mut(&mut self.data).sparkle = vec![SparkleBlock::default(); self.data.blocks.len()];
            self.eta = f64::NAN;
        }
        self.prepare(p.eta);
        let consts = FrameConsts::new(p, opts.sparkle_density);
        let nl = self.lights;
        let threads = if opts.threads == 0 { std::thread::available_parallelism().map_or(1, |n| n.get()) } else { opts.threads };
        let blocks_n = self.data.shade.len();
        if threads <= 1 || blocks_n < 64 {
            let d = &self.data;
            shade_blocks(&consts, &d.blocks, &d.sparkle, &d.shade, &mut self.out, nl);
        } else {
            while self.workers.len() < threads - 1 {
                match Worker::start() {
                    Some(w) => self.workers.push(w),
                    None => break, // no thread: the frame runs on fewer
                }
            }
            let shares = self.workers.len() + 1;
            let per = blocks_n.div_ceil(shares).max(1);
            for (j, w) in self.workers.iter_mut().enumerate() {
                w.pending = None;
                let start = j * per;
                if start >= blocks_n {
                    continue;
                }
                let take = per.min(blocks_n - start);
                let mut out = w.buffer.take().unwrap_or_default();
                if out.len() < take {
                    out.resize(take, [[0.0; LANES]; 3]); // the first frame (or a larger share) only
                }
                let job = Job { data: Arc::clone(&self.data), consts, start, take, nl, out };
                match w.jobs.put(job) {
                    Ok(()) => w.pending = Some((start, take)),
                    Err(job) => w.buffer = Some(job.out), // the thread is gone: shaded below
                }
            }
            let start = ((shares - 1) * per).min(blocks_n);
            let d = &self.data;
            let r = start * nl..blocks_n * nl;
            shade_blocks(&consts, &d.blocks[r.clone()], part(&d.sparkle, r), &d.shade[start..], &mut self.out[start..], nl);
            for (j, w) in self.workers.iter_mut().enumerate() {
                let start = j * per;
                if start >= blocks_n {
                    continue;
                }
                let take = per.min(blocks_n - start);
                match w.pending.take().and_then(|_| w.results.take()) {
                    Some(out) => {
                        self.out[start..start + take].copy_from_slice(&out[..take]);
                        w.buffer = Some(out);
                    }
                    _ => {
                        // A worker that failed: its share on this thread.
                        let r = start * nl..(start + take) * nl;
                        shade_blocks(
                            &consts,
                            &d.blocks[r.clone()],
                            part(&d.sparkle, r),
                            &d.shade[start..start + take],
                            &mut self.out[start..start + take],
                            nl,
                        );
                    }
                }
            }
        }
        for (i, px) in self.backdrop.iter().enumerate() {
            self.linear[4 * i..4 * i + 4].copy_from_slice(&[px[0], px[1], px[2], 1.0]);
        }
        for (k, &px) in self.view.pixels.iter().enumerate() {
            if px == u32::MAX {
                continue;
            }
            let (b, lane) = (k / LANES, k % LANES);
            let i = px as usize * 4;
            for c in 0..3 {
                self.linear[i + c] = self.out[b][c][lane];
            }
        }
        &self.linear
    }

    /// [`Preview::shade`] then Blender's "Standard" view transform to 8-bit sRGB (RGBA).
    pub fn shade_rgba8(&mut self, p: &Effective, opts: FrameOptions, exposure: f64) -> &[u8] {
        self.shade(p, opts);
        let scale = 2f64.powf(exposure) as f32;
        let lut = tonemap::standard();
        for (o, v) in self.rgba8.chunks_exact_mut(4).zip(self.linear.chunks_exact(4)) {
            o[0] = lut.encode(v[0] * scale);
            o[1] = lut.encode(v[1] * scale);
            o[2] = lut.encode(v[2] * scale);
            o[3] = 255;
        }
        &self.rgba8
    }
}

/// What a frame's kernel needs from the paint.
#[derive(Clone, Copy)]
struct FrameConsts {
    w2: f32,
    /// Per flake population: δ_k, 1/(2π Z(δ_k)), R_k,c and its mean share m_k (`flakes.rs`).
    lobes: [FlakeConsts; MAX_LOBES],
    populations: usize,
    a: [f32; 3],
    /// Visible flakes per mm² (0: no sparkle).
    density: f32,
}

#[derive(Clone, Copy, Default)]
struct FlakeConsts {
    delta: f32,
    norm: f32,
    r: [f32; 3],
    share: f32,
}

impl FrameConsts {
    fn new(p: &Effective, density: Option<f64>) -> FrameConsts {
        let mut lobes = [FlakeConsts::default(); MAX_LOBES];
        // (No `populations()`: a frame allocates nothing.)
        for (l, lobe) in lobes.iter_mut().zip(p.flakes.lobes()) {
            let (d, s) = (p.delta * lobe.scale, lobe.share);
            let r = Rgb([0, 1, 2].map(|c| s[c] * p.r_eff[c]));
            *l = FlakeConsts {
                delta: d as f32,
                norm: (1.0 / (2.0 * PI * flake_norm(d))) as f32,
                r: r.0.map(|v| v as f32),
                share: ((s[0] + s[1] + s[2]) / 3.0) as f32,
            };
        }
        FrameConsts {
            w2: (p.w * p.w) as f32,
            lobes,
            populations: p.flakes.len(),
            a: p.a_eff.0.map(|v| v as f32),
            density: density.unwrap_or(0.0).max(0.0) as f32,
        }
    }
}

/// λ above which K/λ is drawn from the normal approximation 1 + z/√λ.
const POISSON_NORMAL: f32 = 24.0;

/// The kernel: Eq. 1 × irradiance summed over the lights, eight pixels at a time.
fn shade_blocks(
    c: &FrameConsts,
    blocks: &[Block],
    sparkles: &[SparkleBlock],
    shade: &[[[f32; LANES]; 3]],
    out: &mut [[[f32; LANES]; 3]],
    nl: usize,
) {
    let v = f32x8::from;
    let s = f32x8::splat;
    let w2 = s(c.w2);
    let inv_2pi = s((0.5 / PI) as f32);
    let lobes = &c.lobes[..c.populations];
    let a = c.a.map(s);
    let density = s(c.density);
    let sparkle = c.density > 0.0;
    for (b, o) in out.iter_mut().enumerate() {
        let mut acc = [0, 1, 2].map(|ch| v(shade[b][ch]) * a[ch]);
        for (j, blk) in blocks[b * nl..(b + 1) * nl].iter().enumerate() {
            // Gloss, widened by the light's spread (deviation 1): r_η · exp((cos Θ − 1)/w_e²)/(2π w_e²).
            let we2 = w2 + v(blk.gloss_a2);
            let inv_we2 = f32x8::ONE / we2; // a division: recip() is a 12-bit estimate
            let gloss = v(blk.r_gloss) * (v(blk.cs1) * inv_we2).exp() * inv_2pi * inv_we2;
            // Flakes: f · Σ_k R_k exp((cos β − 1)/δ_k,e)/(2π δ_k,e Z(δ_k)), each population's
            // lobe widened by the light's spread alike.
            let mut flake = [f32x8::ZERO; 3];
            let mut density_of_normals = f32x8::ZERO;
            for l in lobes {
                let de = s(l.delta) + v(blk.flake_a2);
                let inv_de = f32x8::ONE / de;
                let pe = (v(blk.cb1) * inv_de).exp() * s(l.norm) * inv_de;
                for ch in 0..3 {
                    flake[ch] += pe * s(l.r[ch]);
                }
                density_of_normals += pe * s(l.share);
            }
            let mut fv = v(blk.f);
            if sparkle {
                // The glints of all populations together: a sum of Poisson counts is Poisson.
                let sp = &sparkles[b * nl + j];
                fv *= sparkle_factor(density * v(sp.sparkle) * density_of_normals, v(sp.z), v(sp.u));
            }
            let e = blk.e.map(v);
            for ch in 0..3 {
                acc[ch] += e[ch] * (gloss + fv * flake[ch]);
            }
        }
        *o = acc.map(|x| x.to_array());
    }
}

/// K/λ with K ~ Poisson(λ) at the fixed quantile u (its normal deviate z for large λ).
#[inline]
fn sparkle_factor(lambda: f32x8, z: f32x8, u: f32x8) -> f32x8 {
    let big = lambda.cmp_gt(f32x8::from(POISSON_NORMAL));
    let normal = (f32x8::ONE + z / lambda.max(f32x8::from(1e-6)).sqrt()).max(f32x8::ZERO);
    if big.all() {
        return normal;
    }
    // Inverse CDF by counting: K = #{k ≥ 0 : u > F(k)}, F the Poisson CDF, k up to 64.
    let mut pk = (-lambda.min(f32x8::from(POISSON_NORMAL))).exp();
    let mut cdf = pk;
    let mut k = f32x8::ZERO;
    for j in 1..64 {
        let more = u.cmp_gt(cdf);
        if !more.any() {
            break;
        }
        k += more.blend(f32x8::ONE, f32x8::ZERO);
        pk *= lambda * f32x8::from(1.0 / j as f32);
        cdf += pk;
    }
    let small = k / lambda.max(f32x8::from(1e-12));
    big.blend(normal, small)
}

/// Reference shading, scalar f64, for any BRDF `f(wi, wo)` in the pixel's local frame: the
/// preview's definition written plainly (no widening, no sparkle). The tests compare the kernel
/// with it, and it shades the G-buffer with the Cycles material's BSDF to split the errors.
pub fn shade_reference(gb: &GBuffer, f: impl Fn([f64; 3], [f64; 3]) -> Rgb) -> Vec<[f64; 3]> {
    let cam = &gb.meta.camera;
    (0..gb.meta.width * gb.meta.height)
        .map(|i| {
            if gb.mask[i] == 0.0 {
                return gb.backdrop[i].map(|v| v as f64);
            }
            let p = gb.position[i];
            let (n, _) = norm(gb.normal[i].map(|v| v as f64));
            let wo = if cam.ortho { cam.forward.map(|v| -v) } else { norm(sub(p, cam.position)).0 };
            // A local frame with z = n.
            let t = if n[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
            let (tx, _) = norm([t[0] - n[0] * dot(t, n), t[1] - n[1] * dot(t, n), t[2] - n[2] * dot(t, n)]);
            let ty = [n[1] * tx[2] - n[2] * tx[1], n[2] * tx[0] - n[0] * tx[2], n[0] * tx[1] - n[1] * tx[0]];
            let local = |d: [f64; 3]| [dot(d, tx), dot(d, ty), dot(d, n)];
            let mut acc = [0.0; 3];
            for (l, light) in gb.meta.lights.iter().enumerate() {
                let wi = match light {
                    Light::Point { position, .. } | Light::Area { position, .. } => norm(sub(p, *position)).0,
                    Light::Sun { direction, .. } => *direction,
                };
                let v = f(local(wi), local(wo));
                for c in 0..3 {
                    acc[c] += v[c] * gb.irradiance[l][i][c] as f64;
                }
            }
            acc
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mailbox_passes_messages_in_turn_and_closes_with_its_thread() {
        let (jobs, replies) = (Arc::new(Mailbox::<u32>::new()), Arc::new(Mailbox::<u32>::new()));
        let (rx, tx) = (CloseOnDrop(Arc::clone(&jobs)), CloseOnDrop(Arc::clone(&replies)));
        let t = std::thread::spawn(move || {
            while let Some(v) = rx.0.take() {
                if v == 3 {
                    panic!("a worker that fails (expected in this test)");
                }
                tx.0.put(v * 10).unwrap();
            }
        });
        for v in 0..3 {
            jobs.put(v).unwrap();
            assert_eq!(replies.take(), Some(v * 10));
        }
        // The worker dies on 3: its reply never comes, and both mailboxes close, so neither the
        // wait for the reply nor the next send blocks for ever.
        jobs.put(3).unwrap();
        assert_eq!(replies.take(), None);
        assert!(t.join().is_err());
        assert_eq!(jobs.put(4), Err(4));
    }
}
