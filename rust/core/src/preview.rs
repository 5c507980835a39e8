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
//! 3. The environment's reflection (`envgloss.rs`): where the pass traced it, the environment's
//!    regions light the shade alone, and the gloss and the flakes take the world's radiance along
//!    the mirror direction, prefiltered at each lobe's width, with the Fresnel and transmission
//!    factors at the mirror direction and the lobe's share of a uniform world's reflection from
//!    a table; a region of 1–2 sr widened by rule 1 spread a glow where Cycles shows the world's
//!    structure. No sparkle on it (the regions' sparkle went with their flakes).

pub mod envgloss;
pub mod envmap;
pub mod gbuffer;
mod kernel;
mod prepare;
mod reference;
pub mod tonemap;
pub mod trace;
mod workers;

pub use crate::random::normal_quantile;
use kernel::*;
use prepare::*;
pub use reference::shade_reference;
use workers::*;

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

/// Per paint pixel: the world's radiance along the mirror direction at each width of the
/// G-buffer (`radiance[k * widths + j]`), and [`View::mirror_factors`] for the prepared η.
struct EnvReflection {
    widths: Vec<f64>,
    radiance: Vec<[f32; 3]>,
    factors: Vec<[f32; 4]>,
    /// The lobes' share of a uniform world's reflection kept, for the prepared η.
    albedo: Option<Arc<envgloss::Albedo>>,
}

/// A frame's part of the environment's reflection that does not depend on the pixel: the
/// gloss's rungs and the lobes' albedo along the view-cosine axis, every population's ln √δ.
struct ReflectionFrame<'a> {
    env: &'a EnvReflection,
    lobes: &'a [kernel::FlakeConsts],
    gloss: (usize, usize, f32),
    gloss_row: [f32; envgloss::COS_NODES],
    flake_rows: [[f32; envgloss::COS_NODES]; MAX_LOBES],
    ln_sd: [f32; MAX_LOBES],
    ladder: Option<(f32, f32)>,
}

impl EnvReflection {
    fn frame<'a>(&'a self, p: &Effective, lobes: &'a [kernel::FlakeConsts]) -> ReflectionFrame<'a> {
        let albedo = self.albedo.as_ref().expect("prepared with the η");
        let mut flake_rows = [[0.0f32; envgloss::COS_NODES]; MAX_LOBES];
        let mut ln_sd = [0.0f32; MAX_LOBES];
        for (j, l) in lobes.iter().enumerate() {
            let sd = (l.delta as f64).sqrt();
            flake_rows[j] = albedo.flake_row(sd);
            ln_sd[j] = sd.max(1e-12).ln() as f32;
        }
        ReflectionFrame {
            env: self,
            lobes,
            gloss: envgloss::blend_in(&self.widths, p.w),
            gloss_row: albedo.gloss_row(p.w),
            flake_rows,
            ln_sd,
            ladder: envgloss::log_ladder(&self.widths),
        }
    }
}

impl ReflectionFrame<'_> {
    /// The gloss and flakes' reflection of the world at paint pixel `k` (deviation 3): each
    /// lobe's radiance between two rungs (a population's from ln 2η' + ln √δ), times its Fresnel
    /// or transmission factor and its albedo.
    fn pixel(&self, k: usize) -> [f32; 3] {
        let e = self.env;
        let nw = e.widths.len();
        let at = |(j0, j1, t): (usize, usize, f32)| {
            let (a, z) = (e.radiance[k * nw + j0], e.radiance[k * nw + j1]);
            [0, 1, 2].map(|c| a[c] + t * (z[c] - a[c]))
        };
        let [r, t_eta, ln_mag, cos] = e.factors[k];
        let (ci, cf) = envgloss::cos_node(cos);
        let row = |v: &[f32; envgloss::COS_NODES]| v[ci] + cf * (v[ci + 1] - v[ci]);
        let g = at(self.gloss);
        let r = r * row(&self.gloss_row);
        let mut m = [0, 1, 2].map(|c| r * g[c]);
        for (j, l) in self.lobes.iter().enumerate() {
            let rung = match self.ladder {
                Some((l0, inv)) => {
                    let x = ((ln_mag + self.ln_sd[j] - l0) * inv).clamp(0.0, (nw - 1) as f32);
                    let j0 = (x as usize).min(nw - 1);
                    (j0, (j0 + 1).min(nw - 1), x - j0 as f32)
                }
                None => envgloss::blend_in(&e.widths, (ln_mag + self.ln_sd[j]).exp() as f64),
            };
            let v = at(rung);
            let t = t_eta * row(&self.flake_rows[j]);
            for c in 0..3 {
                m[c] += t * l.r[c] * v[c];
            }
        }
        m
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
    /// The share of each paint pixel the paint covers.
    coverage: Vec<f32>,
    backdrop: Vec<[f32; 3]>,
    eta: f64,
    /// The environment's reflection for the gloss and flakes (deviation 3), where the G-buffer
    /// has it.
    env: Option<EnvReflection>,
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
        let mut coverage = vec![0.0f32; pixels.len()];
        for (k, &px) in pixels.iter().enumerate() {
            if px == u32::MAX {
                continue;
            }
            let i = px as usize;
            surface[k] = (gb.position[i], gb.normal[i]);
            edge_flags[k] = gb.mask[i];
            coverage[k] = gb.coverage[i];
            for l in 0..nl {
                for c in 0..3 {
                    blocks[(k / LANES) * nl + l].e[c][k % LANES] = gb.irradiance[l][i][c];
                }
            }
        }
        let env = gb.env.as_ref().map(|e| {
            let nw = e.widths.len();
            let mut radiance = vec![[0.0f32; 3]; pixels.len() * nw];
            for (k, &px) in pixels.iter().enumerate() {
                if px != u32::MAX {
                    for j in 0..nw {
                        radiance[k * nw + j] = e.radiance[j][px as usize];
                    }
                }
            }
            EnvReflection { widths: e.widths.clone(), radiance, factors: vec![[0.0; 4]; pixels.len()], albedo: None }
        });
        let mut reflected = vec![false; nl];
        for &l in gb.env.iter().flat_map(|e| e.lights.iter()) {
            reflected[l] = true;
        }
        Preview {
            width: w,
            height: h,
            lights: nl,
            view: View { camera: gb.meta.camera.clone(), rig: gb.meta.lights.clone(), pixels, surface, reflected },
            edge_flags,
            coverage,
            backdrop: gb.backdrop.clone(),
            eta: f64::NAN,
            env,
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
            + self.view.pixels.len() * 16
            + self.backdrop.len() * 12
            + self.linear.len() * 4
            + self.rgba8.len()
            + self.env.as_ref().map_or(0, |e| e.radiance.len() * 12 + e.factors.len() * 16)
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
        if let Some(env) = &mut self.env {
            for (k, f) in env.factors.iter_mut().enumerate() {
                *f = if view.pixels[k] == u32::MAX { [0.0; 4] } else { view.mirror_factors(k, eta) };
            }
            if env.albedo.as_ref().is_none_or(|a| a.eta != eta) {
                env.albedo = Some(envgloss::Albedo::shared(eta));
            }
        }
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
        let reflection = self.env.as_ref().map(|e| e.frame(p, &consts.lobes[..consts.populations]));
        for (k, &px) in self.view.pixels.iter().enumerate() {
            if px == u32::MAX {
                continue;
            }
            let (b, lane) = (k / LANES, k % LANES);
            let i = px as usize * 4;
            let mirror = reflection.as_ref().map_or([0.0; 3], |r| r.pixel(k));
            // An edge pixel: the paint's share over the backdrop's (already weighted by its own);
            // a pixel the paint covers shows the paint alone.
            let cov = self.coverage[k];
            for c in 0..3 {
                let paint = self.out[b][c][lane] + mirror[c];
                self.linear[i + c] = if cov >= 1.0 { paint } else { self.linear[i + c] + cov * paint };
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
