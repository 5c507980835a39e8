//! The inverse problem: effective paint parameters from a measured BRDF ([Ershov2004] Sect. 6).
//!
//! Two routines:
//! - [`closed_form`]: the paper's method (Problems 1 and 2, Eqs. 7–13) for a given η on data
//!   without gloss, with the basis following the lobe (DESIGN.md Sect. 5, the trap).
//! - [`fit`]: what users get by default. It finds η, the gloss width w and the Gaussian δ as well,
//!   needs no initial guess and is deterministic:
//!   1. variable projection on a fixed grid of (w, √δ) at η = 1.5: for fixed nonlinear parameters
//!      the model is linear in a_eff and R_eff per channel (the paper's observation behind Eq. 8),
//!      solved in closed form under relative (1/y²) weights;
//!   2. Levenberg–Marquardt on all nine parameters from the best grid cell, minimising the default
//!      loss, the squared error of log values, ln(m + ε) − ln(y + ε), which weighs the tail of a
//!      BRDF (1e-3 /sr) like its peak (10 /sr);
//!   3. identifiability: the Gauss–Newton covariance gives each parameter's standard error; a
//!      parameter the data do not determine is an error, not a guess.

use crate::error::{Error, Result};
use crate::measurement::Sample;
use crate::model::{flake_norm, Effective, Geometry, Invariants, Lobes};
use wide::f64x4;
use crate::rgb::Rgb;
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::f64::consts::PI;

pub mod closed_form;
mod lanes;
pub mod mixture;
mod nnls;

use lanes::{Lanes, L4};

/// Which error the default fit minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Loss {
    /// Σ (ln(m + ε) − ln(y + ε))²: respects the BRDF's dynamic range (default).
    Log,
    /// Σ (m − y)²: the paper's Eq. 8; dominated by the specular peak.
    Linear,
}

/// The shape of the flake distribution a fit looks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FlakeModel {
    /// Up to [`mixture::MAX_POPULATIONS`] exponential lobes, as many as the data support (default).
    Populations,
    /// The paper's one Gaussian lobe.
    Single,
}

#[derive(Debug, Clone, Copy)]
pub struct FitOptions {
    pub loss: Loss,
    /// Fix η instead of fitting it (the paper postulates 1.45).
    pub fixed_eta: Option<f64>,
    /// Where η is searched: the binder limits 1.40–1.60 by default.
    pub eta_range: (f64, f64),
    pub flakes: FlakeModel,
}

/// The refractive indices of clear-coat binders (the design's manufacturing limit of η).
pub const BINDER_ETA: (f64, f64) = (1.40, 1.60);

impl FitOptions {
    /// η's bounds: the fixed value, or the search range.
    pub fn eta_bounds(&self) -> (f64, f64) {
        self.fixed_eta.map_or(self.eta_range, |e| (e, e))
    }
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions { loss: Loss::Log, fixed_eta: None, eta_range: BINDER_ETA, flakes: FlakeModel::Populations }
    }
}

/// One fitted flake population.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PopulationFit {
    /// √δ_k in degrees, and its standard error.
    pub spread_deg: f64,
    pub spread_deg_se: f64,
    /// R_k,c, and its standard errors.
    pub r_eff: Rgb,
    pub r_eff_se: Rgb,
}

/// Error of the fit over one group of samples (one incidence angle).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroupError {
    /// Incidence angle (degrees) the group stands for.
    pub incidence_deg: f64,
    pub samples: usize,
    pub rel_rms: f64,
    pub log_rms: f64,
}

/// One-sigma standard errors of the fitted parameters (Gauss–Newton covariance in the loss's
/// residual space, scaled by the residual variance).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StdErrors {
    pub a_eff: Rgb,
    pub r_eff: Rgb,
    pub delta: f64,
    pub eta: f64,
    pub w: f64,
    /// Of the glitter spread √δ, in degrees.
    pub glitter_spread_deg: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    pub samples: usize,
    pub loss: Loss,
    /// sqrt(Σ (m − y)² / Σ y²) over all channels: relative RMS error in linear space.
    pub rel_rms: f64,
    /// sqrt(mean (ln(m + ε) − ln(y + ε))²): RMS error of the logarithm (≈ relative error per sample).
    pub log_rms: f64,
    /// ε of the log metric, 1/sr.
    pub log_floor: f64,
    pub per_geometry: Vec<GroupError>,
    pub std_errors: StdErrors,
    pub iterations: usize,
    /// Parameters the data leave free (they have no effect on the fitted BRDF), with a reason.
    pub unidentified: Vec<String>,
    pub warnings: Vec<String>,
    /// The flake populations found (empty for the single-lobe fit and `flakelab.paint/1` files).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub populations: Vec<PopulationFit>,
}

#[derive(Debug, Clone)]
pub struct FitResult {
    pub effective: Effective,
    pub report: FitReport,
}

// Bounds of the search (wider than any paint; the composition is validated afterwards).
/// η's search range of the fit before it knew of flake populations, where η bought part of the
/// flake lobe's shape: kept to compare with (the published-paints benchmark), never a default.
pub const SHAPE_ETA: (f64, f64) = (1.2, 2.2);
const LN_W_BOUNDS: (f64, f64) = (-6.9, -0.7); // w in [1e-3, 0.5]
const LN_DELTA_BOUNDS: (f64, f64) = (-11.5, -0.5); // √δ in [0.18°, 44°]
const R_MAX: f64 = 0.4999;
const A_MAX: f64 = 5.0;
const ETA_START: f64 = 1.5;
/// Nearest sample to the mirror direction needed to see the gloss peak at all.
const MAX_SPECULAR_GAP_DEG: f64 = 8.0;

/// Parameter vector of the nonlinear stage: a_eff (3), R_eff (3), η, ln w, ln δ.
type P9 = SVector<f64, 9>;
type M9 = SMatrix<f64, 9, 9>;

fn to_effective(p: &P9) -> Effective {
    Effective {
        a_eff: Rgb([p[0], p[1], p[2]]),
        r_eff: Rgb([p[3], p[4], p[5]]),
        eta: p[6],
        w: p[7].exp(),
        delta: p[8].exp(),
        flakes: crate::flakes::FlakeShape::SINGLE,
    }
}

/// Lower and upper bounds of the nine search parameters.
fn bounds(eta: (f64, f64)) -> ([f64; 9], [f64; 9]) {
    let (elo, ehi) = eta;
    (
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, elo, LN_W_BOUNDS.0, LN_DELTA_BOUNDS.0],
        [A_MAX, A_MAX, A_MAX, R_MAX, R_MAX, R_MAX, ehi, LN_W_BOUNDS.1, LN_DELTA_BOUNDS.1],
    )
}

fn clamp_params(p: &mut P9, eta: (f64, f64)) {
    for c in 0..3 {
        p[c] = p[c].clamp(0.0, A_MAX);
        p[3 + c] = p[3 + c].clamp(0.0, R_MAX);
    }
    p[6] = p[6].clamp(eta.0, eta.1);
    p[7] = p[7].clamp(LN_W_BOUNDS.0, LN_W_BOUNDS.1);
    p[8] = p[8].clamp(LN_DELTA_BOUNDS.0, LN_DELTA_BOUNDS.1);
}

/// The floor ε of the log loss: 1e-6 of the largest measured value (a measured paint spans about
/// four orders of magnitude, so ε sits two orders below its darkest tail), at least 1e-9 /sr.
fn log_floor(samples: &[Sample]) -> f64 {
    let max = samples.iter().map(|s| s.value.max_component()).fold(0.0, f64::max);
    (1e-6 * max).max(1e-9)
}

/// The default fit (see the module documentation).
pub fn fit(samples: &[Sample], opts: FitOptions) -> Result<FitResult> {
    if samples.len() < 12 {
        return Err(Error::Unidentifiable {
            parameter: "the paint".into(),
            reason: format!("{} samples; at least 12 are needed for 9 parameters", samples.len()),
        });
    }
    if let Some(eta) = opts.fixed_eta {
        crate::error::check_range("eta", eta, 1.0, 3.0, true, false)?;
    }
    check_specular_coverage(samples)?;
    if opts.flakes == FlakeModel::Populations {
        return mixture::fit(samples, opts);
    }
    let eps = log_floor(samples);
    // Choose the basin on every COARSE_STRIDE-th sample (a fraction of the work, the same
    // minima), then polish on all samples. The competitive grid minima race for a few
    // iterations and only the leader goes on: a start in a wrong basin (the gloss lobe
    // swallowing the flake lobe, η at a bound) is several times worse by then.
    let per = PerSample::new(samples, eps);
    let stride = if samples.len() >= 200 { COARSE_STRIDE } else { 1 };
    let coarse_data = FitData::new(samples, &per, stride, eps);
    let mut iterations = 0;
    let mut leader: Option<Lm> = None;
    let eta_start = opts.fixed_eta.unwrap_or(ETA_START.clamp(opts.eta_range.0, opts.eta_range.1));
    for p0 in grid_starts(&coarse_data, eta_start) {
        let run = levenberg_marquardt(&coarse_data, p0, None, opts, 0.3, RACE_ITERATIONS);
        iterations += run.iterations;
        if leader.as_ref().map_or(true, |b| run.lin.cost < b.lin.cost) {
            leader = Some(run);
        }
    }
    let Some(leader) = leader else {
        return Err(Error::Unidentifiable { parameter: "the paint".into(), reason: "no starting point".into() });
    };
    // The leader goes on from where the race left it (its linearisation there is at hand).
    let coarse_fit = levenberg_marquardt(&coarse_data, leader.params, Some((leader.lin, leader.lambda)), opts, 0.3, MAX_ITERATIONS);
    let full_data = FitData::new(samples, &per, 1, eps);
    let last = levenberg_marquardt(&full_data, coarse_fit.params, None, opts, 0.1, MAX_ITERATIONS);
    iterations += coarse_fit.iterations + last.iterations;
    let (p, jtj, cost) = (last.params, last.lin.jtj, last.lin.cost);
    let eff = to_effective(&p);
    let report = build_report(samples, &full_data, &eff, opts, eps, iterations, &jtj, cost)?;
    let mut eff = eff;
    if report.unidentified.iter().any(|u| u.starts_with("delta")) {
        eff.r_eff = Rgb::ZERO;
    }
    Ok(FitResult { effective: eff, report })
}

fn check_specular_coverage(samples: &[Sample]) -> Result<()> {
    // The arc cosine decreases: the closest sample has the largest cosine, and one arc cosine
    // decides (the error below names the sample).
    let mirror_cos = |s: &Sample| (-s.wi[0] * s.wo[0] - s.wi[1] * s.wo[1] + s.wi[2] * s.wo[2]).clamp(-1.0, 1.0);
    let c_max = samples.iter().map(mirror_cos).fold(f64::NEG_INFINITY, |m, c| if c > m { c } else { m });
    if c_max >= -1.0 && c_max.acos().to_degrees() <= MAX_SPECULAR_GAP_DEG {
        return Ok(());
    }
    let (gap, at) = samples
        .iter()
        .map(|s| {
            let c = -s.wi[0] * s.wo[0] - s.wi[1] * s.wo[1] + s.wi[2] * s.wo[2];
            (c.clamp(-1.0, 1.0).acos().to_degrees(), s.origin)
        })
        .fold((f64::INFINITY, 0), |a, b| if b.0 < a.0 { b } else { a });
    if gap > MAX_SPECULAR_GAP_DEG {
        return Err(Error::Unidentifiable {
            parameter: "the gloss (w and eta)".into(),
            reason: format!(
                "no sample within {MAX_SPECULAR_GAP_DEG}° of the mirror direction (the closest is {gap:.1}° away, sample {at}); \
                 the specular peak is not measured"
            ),
        });
    }
    Ok(())
}

/// How many distinct grid minima the nonlinear stage starts from.
const STARTS: usize = 3;
/// A grid minimum starts a run only if its loss is within this factor of the best one's.
const GRID_RIVAL: f64 = 2.0;
/// The basin is chosen on every COARSE_STRIDE-th sample (of at least 200).
const COARSE_STRIDE: usize = 3;
/// Iterations each start runs before only the best one continues.
const RACE_ITERATIONS: usize = 5;
const MAX_ITERATIONS: usize = 200;

/// Step 1: variable projection over a (w, √δ) grid at fixed η, relative weights. Returns the
/// starting points of the best `STARTS` local minima of the grid (cells not above any neighbour).
fn grid_starts(data: &FitData, eta: f64) -> Vec<P9> {
    const NW: usize = 12;
    const ND: usize = 14;
    let w_grid: Vec<f64> = (0..NW).map(|j| 0.008 * (0.3f64 / 0.008).powf(j as f64 / (NW - 1) as f64)).collect();
    let d_grid: Vec<f64> = (0..ND)
        .map(|k| (1.0f64 * (35.0f64 / 1.0).powf(k as f64 / (ND - 1) as f64)).to_radians().powi(2))
        .collect();
    let table = grid_table(data, eta, &w_grid, &d_grid);
    let mut minima: Vec<(f64, P9)> = Vec::new();
    for j in 0..NW {
        for kk in 0..ND {
            let o = table[j * ND + kk].0;
            let mut is_min = o.is_finite();
            for dj in -1i32..=1 {
                for dk in -1i32..=1 {
                    let (jj, kx) = (j as i32 + dj, kk as i32 + dk);
                    if (dj, dk) != (0, 0) && jj >= 0 && kx >= 0 && (jj as usize) < NW && (kx as usize) < ND {
                        is_min &= o <= table[jj as usize * ND + kx as usize].0;
                    }
                }
            }
            if is_min {
                minima.push(table[j * ND + kk]);
            }
        }
    }
    minima.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Only minima that are competitive on the grid are worth a start.
    let best = minima.first().map_or(f64::INFINITY, |m| m.0);
    minima.into_iter().take(STARTS).filter(|m| m.0 <= GRID_RIVAL * best).map(|m| m.1).collect()
}

/// `fn name(args) -> T` running `generic::<L4>` on AVX2 where the CPU has it, else
/// `generic::<f64x4>` (SSE2): the same operations, on 256-bit registers where they exist, and the
/// same bits (`fit/lanes.rs`). Also defines `avx2_name`, the body compiled for AVX2.
macro_rules! lanes_dispatch {
    ($(#[$doc:meta])* fn $name:ident / $avx:ident ($($arg:ident: $ty:ty),*) -> $ret:ty = $generic:ident) => {
        $(#[$doc])*
        fn $name($($arg: $ty),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            if lanes::avx2() {
                // SAFETY: the CPU has AVX2 (checked at run time), all that the function requires.
                #[allow(unsafe_code)]
                return unsafe { $avx($($arg),*) };
            }
            $generic::<f64x4>($($arg),*)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        fn $avx($($arg: $ty),*) -> $ret {
            $generic::<L4>($($arg),*)
        }
    };
}

lanes_dispatch! {
    /// The grid's table: for every (w, √δ) cell its objective and parameters, row-major in w.
    fn grid_table / grid_table_avx2 (data: &FitData, eta: f64, w_grid: &[f64], d_grid: &[f64]) -> Vec<(f64, P9)> = grid_table_with
}

#[inline(always)]
fn grid_table_with<V: Lanes>(data: &FitData, eta: f64, w_grid: &[f64], d_grid: &[f64]) -> Vec<(f64, P9)> {
    let sum = |v: V| v.sum();
    let eps = V::splat(data.eps);
    let etav = V::splat(eta);
    let blocks = data.inv.len();
    // Per block of four: shade factor s, relative weights u_c = 1/(y_c + ε)² (0 for padding).
    // The geometry at η, with its derivative for the first Levenberg–Marquardt evaluations there.
    let both: Vec<(Geometry<V>, Geometry<V>)> = data.inv.iter().map(|inv| Geometry::from_invariants(&inv_of::<V>(inv), etav)).collect();
    {
        let mut cache = data.geometry.borrow_mut();
        cache.blocks = both.iter().map(|(g, dg)| [geo_store(g), geo_store(dg)]).collect();
        cache.eta = Some(eta.to_bits());
    }
    let geo: Vec<Geometry<V>> = both.into_iter().map(|b| b.0).collect();
    let shade: Vec<V> = geo.iter().map(|g| g.t_eta * V::splat(1.0 / PI)).collect();
    let y: Vec<[V; 3]> = data.y.iter().map(|y| y.map(|v| V::of(&v))).collect();
    let u: Vec<[V; 3]> = (0..blocks).map(|b| y[b].map(|y| V::of(&data.weight[b]) / ((y + eps) * (y + eps)))).collect();
    let (mut s_ss, mut s_sy, mut s_yy) = ([0.0; 3], [0.0; 3], [0.0; 3]);
    for c in 0..3 {
        let (mut a, mut b2, mut c2) = (V::ZERO, V::ZERO, V::ZERO);
        for blk in 0..blocks {
            let (uu, sv, y) = (u[blk][c], shade[blk], y[blk][c]);
            a += uu * sv * sv;
            b2 += uu * sv * y;
            c2 += uu * y * y;
        }
        (s_ss[c], s_sy[c], s_yy[c]) = (sum(a), sum(b2), sum(c2));
    }
    // Gloss values per w, flake values per δ.
    let gloss: Vec<Vec<V>> = w_grid
        .iter()
        .map(|&w| {
            let l = Lobes::new(w, 1.0);
            geo.iter().map(|g| g.r_gloss * l.gloss(g.cos_theta_spec)).collect()
        })
        .collect();
    let glit: Vec<Vec<V>> = d_grid
        .iter()
        .map(|&d| {
            let l = Lobes::new(1.0, d);
            geo.iter().map(|g| g.f * l.flake(g.cos_beta)).collect()
        })
        .collect();
    // Sums per w: Σu s k, Σu y k, Σu k²; per δ: Σu g², Σu g s, Σu g y.
    let per_w: Vec<[[f64; 3]; 3]> = gloss.iter().map(|k| moments(k, &u, &shade, &y)).collect();
    let per_d: Vec<[[f64; 3]; 3]> = glit.iter().map(|g| moments(g, &u, &shade, &y)).collect();
    let (nw, nd) = (w_grid.len(), d_grid.len());
    let mut table = vec![(f64::INFINITY, P9::zeros()); nw * nd];
    let mut crosses = vec![[0.0; 3]; nd];
    for (j, k) in gloss.iter().enumerate() {
        // Σ u g k per channel, for two δ at a time: six independent sums in flight.
        for kk in (0..nd).step_by(2) {
            let (g0, g1) = (&glit[kk][..blocks], &glit[(kk + 1).min(nd - 1)][..blocks]);
            let (k, u) = (&k[..blocks], &u[..blocks]);
            let (mut a0, mut a1, mut a2, mut b0, mut b1, mut b2) = (V::ZERO, V::ZERO, V::ZERO, V::ZERO, V::ZERO, V::ZERO);
            for blk in 0..blocks {
                let (gk0, gk1, uu) = (g0[blk] * k[blk], g1[blk] * k[blk], &u[blk]);
                a0 += uu[0] * gk0;
                a1 += uu[1] * gk0;
                a2 += uu[2] * gk0;
                b0 += uu[0] * gk1;
                b1 += uu[1] * gk1;
                b2 += uu[2] * gk1;
            }
            crosses[kk] = [sum(a0), sum(a1), sum(a2)];
            if kk + 1 < nd {
                crosses[kk + 1] = [sum(b0), sum(b1), sum(b2)];
            }
        }
        for kk in 0..nd {
            let cross = crosses[kk];
            let mut obj = 0.0;
            let mut p = P9::zeros();
            for c in 0..3 {
                let [sgg, sgs, sgy] = per_d[kk][c];
                let [skk, ssk, syk] = per_w[j][c];
                let szz = s_yy[c] - 2.0 * syk + skk;
                let sgz = sgy - cross[c];
                let ssz = s_sy[c] - ssk;
                let (r, a, o) = nonneg_2x2(sgg, sgs, s_ss[c], sgz, ssz, szz);
                obj += o;
                p[c] = a;
                p[3 + c] = r;
            }
            p[6] = eta;
            p[7] = w_grid[j].ln();
            p[8] = d_grid[kk].ln();
            clamp_params(&mut p, (eta, eta));
            table[j * nd + kk] = (obj, p);
        }
    }
    table
}

/// Per channel c: Σu v², Σu v s, Σu v y (u the weights, s the shade factor), the three
/// channels' sums in one pass.
#[inline(always)]
fn moments<V: Lanes>(v: &[V], u: &[[V; 3]], shade: &[V], y: &[[V; 3]]) -> [[f64; 3]; 3] {
    let mut acc = [[V::ZERO; 3]; 3];
    for (((v, u), s), y) in v.iter().zip(u).zip(shade).zip(y) {
        for c in 0..3 {
            let uv = u[c] * *v;
            acc[c][0] += uv * *v;
            acc[c][1] += uv * *s;
            acc[c][2] += uv * y[c];
        }
    }
    acc.map(|a| a.map(|x| x.sum()))
}

/// min over x, y ≥ 0 of Σ(z − x g − y s)² given the sums; returns (x, y, objective).
fn nonneg_2x2(sgg: f64, sgs: f64, sss: f64, sgz: f64, ssz: f64, szz: f64) -> (f64, f64, f64) {
    let det = sgg * sss - sgs * sgs;
    if det > 1e-300 * sgg.max(sss) {
        let x = (sgz * sss - ssz * sgs) / det;
        let y = (ssz * sgg - sgz * sgs) / det;
        if x >= 0.0 && y >= 0.0 {
            return (x, y, szz - x * sgz - y * ssz);
        }
    }
    let only_y = if sss > 0.0 { (ssz / sss).max(0.0) } else { 0.0 };
    let only_x = if sgg > 0.0 { (sgz / sgg).max(0.0) } else { 0.0 };
    let oy = szz - only_y * ssz;
    let ox = szz - only_x * sgz;
    if oy <= ox {
        (0.0, only_y, oy)
    } else {
        (only_x, 0.0, ox)
    }
}

/// Residuals of the loss and their derivatives for the model `p` at one sample; the nine
/// parameter slots per channel are a_c, R_c, η, ln w, ln δ.
struct Linearised {
    cost: f64,
    jtj: M9,
    jtr: P9,
}

/// The samples as the inner loop wants them: one array per η-independent quantity and the
/// data's logarithms, padded to a multiple of four with samples of weight zero, so that the
/// loop runs on four samples at a time (`wide::f64x4`) and allocates nothing.
struct FitData {
    /// Samples, before padding.
    n: usize,
    inv: Vec<Invariants<f64x4>>,
    /// y_c, ln(y_c + ε) and the weight (1, or 0 for padding), per block of four.
    y: Vec<[f64x4; 3]>,
    ln_y: Vec<[f64x4; 3]>,
    weight: Vec<f64x4>,
    eps: f64,
    /// The geometry and its η-derivative per block at the η of the last evaluation: a
    /// Levenberg–Marquardt step that holds η (fixed, or at its bound) reuses it.
    geometry: RefCell<GeometryCache>,
}

#[derive(Default)]
struct GeometryCache {
    /// The bits of η that `blocks` were computed at.
    eta: Option<u64>,
    blocks: Vec<[Geometry<f64x4>; 2]>,
}

/// What every stage needs per sample, computed once: the η-independent invariants and ln(y + ε).
struct PerSample {
    inv: Vec<Invariants>,
    ln_y: Vec<[f64; 3]>,
}

impl PerSample {
    fn new(samples: &[Sample], eps: f64) -> PerSample {
        PerSample {
            inv: samples.iter().map(|s| Invariants::new(s.wi, s.wo)).collect(),
            ln_y: samples.iter().map(|s| [0, 1, 2].map(|c| (s.value[c] + eps).ln())).collect(),
        }
    }
}

impl FitData {
    /// The samples `0, stride, 2·stride, …` packed four at a time.
    fn new(samples: &[Sample], per: &PerSample, stride: usize, eps: f64) -> FitData {
        let idx: Vec<usize> = (0..samples.len()).step_by(stride).collect();
        let blocks = idx.len().div_ceil(4);
        let (mut inv, mut y, mut ln_y, mut weight) = (Vec::with_capacity(blocks), Vec::with_capacity(blocks), Vec::with_capacity(blocks), Vec::with_capacity(blocks));
        let pad_ln = (1.0 + eps).ln();
        for b in 0..blocks {
            let lane = |k: usize| idx.get(4 * b + k).copied();
            // Padding lanes get weight 0 below.
            inv.push(Invariants::pack([0, 1, 2, 3].map(|k| lane(k).map_or(Invariants::PADDING, |i| per.inv[i]))));
            y.push([0, 1, 2].map(|c| f64x4::from([0, 1, 2, 3].map(|k| lane(k).map_or(1.0, |i| samples[i].value[c])))));
            ln_y.push([0, 1, 2].map(|c| f64x4::from([0, 1, 2, 3].map(|k| lane(k).map_or(pad_ln, |i| per.ln_y[i][c])))));
            weight.push(f64x4::from([0, 1, 2, 3].map(|k| if lane(k).is_some() { 1.0 } else { 0.0 })));
        }
        FitData { n: idx.len(), inv, y, ln_y, weight, eps, geometry: RefCell::default() }
    }
}

lanes_dispatch! {
    /// The loss, its gradient Jᵀr and Gauss–Newton matrix JᵀJ at `p`. Each residual depends on five
    /// parameters only (a_c, R_c, η, ln w, ln δ); derivatives are analytic, η's through
    /// [`Geometry::from_invariants`]. Four samples at a time; the sums are kept per lane and added
    /// in a fixed order at the end, so the result is deterministic.
    fn linearise / linearise_avx2 (data: &FitData, p: &P9, loss: Loss, fit_eta: bool) -> Linearised = linearise_with
}

/// Packed invariants in the lane type `V`.
#[inline(always)]
fn inv_of<V: Lanes>(inv: &Invariants<f64x4>) -> Invariants<V> {
    Invariants { cos_sigma: V::of(&inv.cos_sigma), cos_theta: V::of(&inv.cos_theta), cos_theta_spec: V::of(&inv.cos_theta_spec), cos_d: V::of(&inv.cos_d), t2: V::of(&inv.t2) }
}

#[inline(always)]
fn geo_store<V: Lanes>(g: &Geometry<V>) -> Geometry<f64x4> {
    Geometry { cos_theta_spec: g.cos_theta_spec.store(), r_gloss: g.r_gloss.store(), t_eta: g.t_eta.store(), f: g.f.store(), cos_beta: g.cos_beta.store() }
}

#[inline(always)]
fn geo_of<V: Lanes>(g: &Geometry<f64x4>) -> Geometry<V> {
    Geometry { cos_theta_spec: V::of(&g.cos_theta_spec), r_gloss: V::of(&g.r_gloss), t_eta: V::of(&g.t_eta), f: V::of(&g.f), cos_beta: V::of(&g.cos_beta) }
}

#[inline(always)]
fn linearise_with<V: Lanes>(data: &FitData, p: &P9, loss: Loss, fit_eta: bool) -> Linearised {
    let s = V::splat;
    let w = p[7].exp();
    let delta = p[8].exp();
    let (inv_w2, inv_delta) = (s(1.0 / (w * w)), s(1.0 / delta));
    let z_term = s((-1.0 / delta).exp() / (delta * flake_norm(delta)));
    let lobes = Lobes::new(w, delta);
    let eta = s(p[6]);
    let eta_on = s(if fit_eta { 1.0 } else { 0.0 });
    let (a, r) = ([p[0], p[1], p[2]].map(s), [p[3], p[4], p[5]].map(s));
    let eps = s(data.eps);
    let (one, two, inv_pi) = (s(1.0), s(2.0), s(1.0 / PI));
    // Per channel: the lower triangle of the 5×5 block over (a_c, R_c, η, ln w, ln δ), the five
    // gradient entries and the cost.
    let mut acc = [[V::ZERO; 21]; 3];
    let mut cache = data.geometry.borrow_mut();
    let hit = cache.eta == Some(p[6].to_bits());
    if !hit {
        cache.eta = None;
        cache.blocks.clear();
        for inv in &data.inv {
            let (g, dg) = Geometry::from_invariants(&inv_of::<V>(inv), eta);
            cache.blocks.push([geo_store(&g), geo_store(&dg)]);
        }
        cache.eta = Some(p[6].to_bits());
    }
    for (((gd, y), ln_y), wt) in cache.blocks.iter().zip(&data.y).zip(&data.ln_y).zip(&data.weight) {
        let wt = V::of(wt);
        let (g, dg) = (geo_of::<V>(&gd[0]), geo_of::<V>(&gd[1]));
        let lobe = lobes.gloss(g.cos_theta_spec);
        let k = g.r_gloss * lobe;
        let pb = lobes.flake(g.cos_beta);
        let fp = g.f * pb;
        let sh = g.t_eta * inv_pi;
        let dk_dlnw = k * (-two * (g.cos_theta_spec - one) * inv_w2 - two);
        let dfp_dlnd = fp * (-(g.cos_beta - one) * inv_delta - one + z_term);
        let dk_deta = eta_on * dg.r_gloss * lobe;
        let dfp_deta = eta_on * (dg.f * pb + fp * dg.cos_beta * inv_delta);
        let dsh_deta = eta_on * dg.t_eta * inv_pi;
        for c in 0..3 {
            let m = k + r[c] * fp + a[c] * sh;
            let (res, scale) = match loss {
                Loss::Log => (((m + eps).ln() - V::of(&ln_y[c])) * wt, wt / (m + eps)),
                Loss::Linear => ((m - V::of(&y[c])) * wt, wt),
            };
            let j = [
                sh * scale,
                fp * scale,
                (dk_deta + r[c] * dfp_deta + a[c] * dsh_deta) * scale,
                dk_dlnw * scale,
                r[c] * dfp_dlnd * scale,
            ];
            let o = &mut acc[c];
            let mut t = 0;
            for x in 0..5 {
                for yy in 0..=x {
                    o[t] += j[x] * j[yy];
                    t += 1;
                }
                o[15 + x] += j[x] * res;
            }
            o[20] += res * res;
        }
    }
    let mut jtj = M9::zeros();
    let mut jtr = P9::zeros();
    let mut cost = 0.0;
    for (c, o) in acc.iter().enumerate() {
        let idx = [c, 3 + c, 6, 7, 8];
        let mut t = 0;
        for x in 0..5 {
            for yy in 0..=x {
                let v = o[t].sum();
                jtj[(idx[x], idx[yy])] += v;
                if x != yy {
                    jtj[(idx[yy], idx[x])] += v;
                }
                t += 1;
            }
            jtr[idx[x]] += o[15 + x].sum();
        }
        cost += o[20].sum();
    }
    Linearised { cost, jtj, jtr }
}

/// Whether every component of `step` is below `tol` standard errors. The standard error used,
/// sqrt(s² / (JᵀJ)_ii), is a lower bound of the true one, so the test errs on the strict side;
/// parameters without effect ((JᵀJ)_ii = 0) do not count.
fn within_std_errors(step: &P9, lin: &Linearised, residuals: usize, tol: f64) -> bool {
    let s2 = lin.cost / (residuals.saturating_sub(9).max(1) as f64);
    (0..9).all(|i| {
        let h = lin.jtj[(i, i)];
        h <= 0.0 || step[i] * step[i] * h <= tol * tol * s2
    })
}

/// The outcome of one Levenberg–Marquardt run.
struct Lm {
    params: P9,
    iterations: usize,
    /// The linearisation at `params` (JᵀJ for the covariance; a run going on from here reuses it).
    lin: Linearised,
    /// The damping the run ended with (a run going on from here starts with it).
    lambda: f64,
}

/// Step 2: Levenberg–Marquardt with box bounds (projection plus an active set); stops when the
/// step it would take next moves every parameter by less than `tol` of its standard error
/// (further steps are statistically meaningless, so the step is not taken and the point it
/// would lead to is not evaluated), or when an accepted step was that small.
/// `at_start`: the linearisation at `p` on `data` and the damping, where the caller has them.
fn levenberg_marquardt(data: &FitData, mut p: P9, at_start: Option<(Linearised, f64)>, opts: FitOptions, tol: f64, max_iterations: usize) -> Lm {
    let fit_eta = opts.fixed_eta.is_none();
    let (mut lin, mut lambda) = at_start.unwrap_or_else(|| (linearise(data, &p, opts.loss, fit_eta), 1e-3));
    let mut iterations = 0;
    let mut rejected = 0;
    while iterations < max_iterations && rejected < 12 {
        iterations += 1;
        let mut a = lin.jtj;
        for d in 0..9 {
            a[(d, d)] += lambda * lin.jtj[(d, d)].max(1e-12);
        }
        let mut rhs = -lin.jtr;
        // Active set: hold a parameter that sits on a bound while the descent direction points
        // out of the box (projection alone would make the method crawl along the bound).
        let (lo, hi) = bounds(opts.eta_bounds());
        for d in 0..9 {
            let at_lo = p[d] <= lo[d] + 1e-12 && rhs[d] < 0.0;
            let at_hi = p[d] >= hi[d] - 1e-12 && rhs[d] > 0.0;
            if at_lo || at_hi || (d == 6 && !fit_eta) {
                for e in 0..9 {
                    a[(d, e)] = 0.0;
                    a[(e, d)] = 0.0;
                }
                a[(d, d)] = 1.0;
                rhs[d] = 0.0;
            }
        }
        let Some(ch) = a.clone().cholesky() else {
            lambda *= 10.0;
            rejected += 1;
            continue;
        };
        let mut trial = p + ch.solve(&rhs);
        // A step that crosses a bound: the parameters that cross it are held at the bound and
        // the others solved again with that part of the step given (projecting the first step
        // alone moves the others as if the held one had gone on, which a parameter near its
        // bound, η at 1.2 say, pays for with rejected steps).
        let crossing: Vec<usize> = (0..9).filter(|&d| trial[d] < lo[d] || trial[d] > hi[d]).collect();
        if !crossing.is_empty() {
            let mut held = P9::zeros();
            for &d in &crossing {
                held[d] = trial[d].clamp(lo[d], hi[d]) - p[d];
            }
            let mut rhs2 = rhs - a * held;
            for &d in &crossing {
                for e in 0..9 {
                    a[(d, e)] = 0.0;
                    a[(e, d)] = 0.0;
                }
                a[(d, d)] = 1.0;
                rhs2[d] = 0.0;
            }
            if let Some(ch2) = a.cholesky() {
                trial = p + held + ch2.solve(&rhs2);
            }
        }
        clamp_params(&mut trial, opts.eta_bounds());
        // A step too small to matter, proposed after at least one accepted step (the damping
        // is then small, so this is nearly the Gauss–Newton step): converged at `p`.
        if iterations > 1 && rejected == 0 && within_std_errors(&(trial - p), &lin, 3 * data.n, tol) {
            break;
        }
        let next = linearise(data, &trial, opts.loss, fit_eta);
        if next.cost.is_finite() && next.cost < lin.cost {
            let rel = (lin.cost - next.cost) / lin.cost.max(1e-300);
            let step = trial - p;
            p = trial;
            lin = next;
            lambda = (lambda * 0.2).max(1e-12);
            rejected = 0;
            if rel < 1e-14 || step.abs().max() < 1e-12 || within_std_errors(&step, &lin, 3 * data.n, tol) {
                break;
            }
        } else {
            lambda *= 8.0;
            rejected += 1;
        }
    }
    Lm { params: p, iterations, lin, lambda }
}

/// Step 3: errors, standard errors, identifiability.
fn build_report(samples: &[Sample], data: &FitData, eff: &Effective, opts: FitOptions, eps: f64, iterations: usize, jtj: &M9, cost: f64) -> Result<FitReport> {
    let (values, ln_ratio) = fitted_values(eff, samples, data);
    // Each sample's terms of `errors`, computed once for the totals and the groups (summed in
    // the same order as `errors` sums them; the logarithms four at a time, so the numbers are
    // those of `errors` to rounding).
    let terms: Vec<[[f64; 3]; 3]> = samples.iter().zip(&values).zip(&ln_ratio).map(|((s, m), l)| error_terms(s, m, l)).collect();
    let (rel_rms, log_rms) = sum_errors(terms.iter().copied());
    let per_geometry = per_geometry(samples, &terms);
    report_tail(samples, eff, opts, eps, iterations, jtj, cost, rel_rms, log_rms, per_geometry)
}

/// The errors per incidence angle from each sample's error terms: the distinct angles when there
/// are few, else 10° bands.
fn per_geometry(samples: &[Sample], terms: &[[[f64; 3]; 3]]) -> Vec<GroupError> {
    // Group by incidence angle: the distinct angles when there are few, else 10° bands.
    // (Neighbouring samples mostly share their incidence: its arc cosine is taken once per run.)
    let mut last: Option<(f64, f64)> = None;
    let incidence: Vec<f64> = samples
        .iter()
        .map(|s| match last {
            Some((z, d)) if z.to_bits() == s.wi[2].to_bits() => d,
            _ => {
                let d = (s.incidence_deg() * 10.0).round() / 10.0;
                last = Some((s.wi[2], d));
                d
            }
        })
        .collect();
    // (Runs of equal values dropped before sorting: the same distinct values, fewer to sort.)
    let mut angles = incidence.clone();
    angles.dedup();
    angles.sort_by(f64::total_cmp);
    angles.dedup();
    let few = angles.len() <= 24;
    // The group a sample's incidence falls in: itself when there are few, else the centre of its
    // 10° band (incidences round to at most 90.0, which belongs to the last band).
    let key_of = |deg: f64| if few { deg } else { (deg.min(89.99) / 10.0).floor() * 10.0 + 5.0 };
    let mut keys: Vec<f64> = angles.iter().map(|&d| key_of(d)).collect();
    keys.sort_by(f64::total_cmp);
    keys.dedup();
    let group_of = |deg: f64| keys.iter().position(|&k| k == key_of(deg)).unwrap_or(0);
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); keys.len()];
    for (i, &d) in incidence.iter().enumerate() {
        members[group_of(d)].push(i);
    }
    keys.iter()
        .zip(&members)
        .map(|(&k, idx)| {
            let (r, l) = sum_errors(idx.iter().map(|&i| terms[i]));
            GroupError { incidence_deg: k, samples: idx.len(), rel_rms: r, log_rms: l }
        })
        .collect()
}

#[allow(clippy::too_many_arguments)]
fn report_tail(
    samples: &[Sample], eff: &Effective, opts: FitOptions, eps: f64, iterations: usize, jtj: &M9, cost: f64, rel_rms: f64, log_rms: f64,
    per_geometry: Vec<GroupError>,
) -> Result<FitReport> {
    // Covariance: s² (JᵀJ)⁻¹ with s² = Σr²/(N − p).
    let fit_eta = opts.fixed_eta.is_none();
    let mut unidentified = Vec::new();
    let mut warnings = Vec::new();
    let flakes_absent = eff.r_eff.max_component() < 1e-5;
    let mut active: Vec<usize> = (0..9).filter(|&i| (fit_eta || i != 6) && !(flakes_absent && i >= 3 && i != 6 && i != 7)).collect();
    if flakes_absent {
        unidentified.push("delta: the paint shows no flake lobe (R_eff = 0), so the flake spread has no effect on its BRDF".to_string());
        warnings.push("no flake lobe found: fitted as a solid paint (R_eff = 0)".to_string());
    }
    active.sort_unstable();
    let n = active.len();
    let dof = (3 * samples.len()).saturating_sub(n).max(1) as f64;
    let s2 = cost / dof;
    let mut sub = nalgebra::DMatrix::<f64>::zeros(n, n);
    for (a, &i) in active.iter().enumerate() {
        for (b, &j) in active.iter().enumerate() {
            sub[(a, b)] = jtj[(i, j)];
        }
    }
    let mut se = [0.0f64; 9];
    let inv = sub.clone().try_inverse();
    match inv {
        Some(inv) => {
            for (a, &i) in active.iter().enumerate() {
                se[i] = (s2 * inv[(a, a)].max(0.0)).sqrt();
            }
        }
        None => {
            return Err(Error::Unidentifiable {
                parameter: "the paint".into(),
                reason: "the samples do not constrain all parameters (singular normal matrix)".into(),
            })
        }
    }
    // se of ln w and ln δ are relative errors of w and δ.
    let checks = [(7usize, "w", 0.25), (8, "delta", 0.25)];
    for (i, name, limit) in checks {
        if active.contains(&i) && se[i] > limit {
            return Err(Error::Unidentifiable {
                parameter: name.into(),
                reason: format!(
                    "the samples leave it uncertain by ±{:.0} % (one standard error); measure closer to the {} peak",
                    100.0 * se[i],
                    if name == "w" { "specular" } else { "flake" }
                ),
            });
        }
    }
    if fit_eta && se[6] > 0.05 {
        return Err(Error::Unidentifiable {
            parameter: "eta".into(),
            reason: format!("the samples leave it uncertain by ±{:.3}; fix it (e.g. --eta 1.5) or measure the gloss peak at more incidence angles", se[6]),
        });
    }
    if fit_eta && (eff.eta <= opts.eta_range.0 + 1e-9 || eff.eta >= opts.eta_range.1 - 1e-9) {
        warnings.push(format!("eta ended at the search bound {:.2}: the gloss amplitude disagrees with the Fresnel prediction", eff.eta));
    }
    let at_bound = |v: f64, (lo, hi): (f64, f64)| v.ln() <= lo + 1e-9 || v.ln() >= hi - 1e-9;
    if at_bound(eff.w, LN_W_BOUNDS) {
        warnings.push(format!("the gloss width w ended at the search bound {:.4}: the gloss lobe is not the shape of this paint's peak", eff.w));
    }
    if !flakes_absent && at_bound(eff.delta, LN_DELTA_BOUNDS) {
        warnings.push(format!("the flake spread ended at the search bound {:.2}°", eff.glitter_spread_deg()));
    }
    let std_errors = StdErrors {
        a_eff: Rgb([se[0], se[1], se[2]]),
        r_eff: Rgb([se[3], se[4], se[5]]),
        eta: se[6],
        w: se[7] * eff.w,
        delta: se[8] * eff.delta,
        // √δ = exp(ln δ / 2): its relative error is half that of δ.
        glitter_spread_deg: 0.5 * se[8] * eff.glitter_spread_deg(),
    };
    Ok(FitReport {
        samples: samples.len(),
        loss: opts.loss,
        rel_rms,
        log_rms,
        log_floor: eps,
        per_geometry,
        std_errors,
        iterations,
        unidentified,
        warnings,
        populations: Vec::new(),
    })
}

/// The model's values at the samples' directions (batch evaluation).
pub fn model_values(eff: &Effective, samples: &[Sample]) -> Vec<Rgb> {
    let wi: Vec<[f64; 3]> = samples.iter().map(|s| s.wi).collect();
    let wo: Vec<[f64; 3]> = samples.iter().map(|s| s.wo).collect();
    let mut out = vec![Rgb::ZERO; samples.len()];
    eff.eval_batch(&wi, &wo, &mut out);
    out
}

lanes_dispatch! {
    /// [`model_values`] at the fit's samples, from their invariants already packed in `data` (all
    /// samples, stride 1): the same numbers as [`Effective::eval_batch`] (the same operations per
    /// lane; the last `n mod 4` samples by the scalar path, as there); with them ln(m + ε) − ln(y + ε)
    /// per channel (four at a time, ln(y + ε) from `data`).
    fn fitted_values / fitted_values_avx2 (eff: &Effective, samples: &[Sample], data: &FitData) -> (Vec<Rgb>, Vec<[f64; 3]>) = fitted_values_with
}

#[inline(always)]
fn fitted_values_with<V: Lanes>(eff: &Effective, samples: &[Sample], data: &FitData) -> (Vec<Rgb>, Vec<[f64; 3]>) {
    let n = samples.len();
    debug_assert_eq!(data.n, n);
    let whole = n / 4 * 4;
    let lobes = Lobes::new(eff.w, eff.delta);
    let eta = V::splat(eff.eta);
    let inv_pi = V::splat(1.0 / PI);
    let mut out = vec![Rgb::ZERO; n];
    // The last evaluation's geometry where it was at this η (it mostly is: the accepted step).
    let cache = data.geometry.borrow();
    let cached = cache.eta == Some(eff.eta.to_bits());
    for (b, inv) in data.inv[..whole / 4].iter().enumerate() {
        let g = if cached { geo_of::<V>(&cache.blocks[b][0]) } else { Geometry::from_invariants(&inv_of::<V>(inv), eta).0 };
        let k = (g.r_gloss * lobes.gloss(g.cos_theta_spec)).to_array();
        let fp = (g.f * lobes.flake(g.cos_beta)).to_array();
        let sh = (g.t_eta * inv_pi).to_array();
        for l in 0..4 {
            let s = &samples[4 * b + l];
            if s.wi[2] > 0.0 && s.wo[2] > 0.0 {
                out[4 * b + l] = Rgb([0, 1, 2].map(|c| k[l] + eff.r_eff[c] * fp[l] + eff.a_eff[c] * sh[l]));
            }
        }
    }
    let wi: Vec<[f64; 3]> = samples[whole..].iter().map(|s| s.wi).collect();
    let wo: Vec<[f64; 3]> = samples[whole..].iter().map(|s| s.wo).collect();
    eff.eval_batch(&wi, &wo, &mut out[whole..]);
    let eps = V::splat(data.eps);
    let mut ln_ratio = vec![[0.0; 3]; n];
    for (b, ln_y) in data.ln_y[..whole / 4].iter().enumerate() {
        for c in 0..3 {
            let m = V::of(&f64x4::from([0, 1, 2, 3].map(|l| out[4 * b + l][c])));
            let r = ((m + eps).ln() - V::of(&ln_y[c])).to_array();
            for l in 0..4 {
                ln_ratio[4 * b + l][c] = r[l];
            }
        }
    }
    for i in whole..n {
        ln_ratio[i] = log_ratio(&samples[i], &out[i], data.eps);
    }
    (out, ln_ratio)
}

/// Per channel: ln((m + ε)/(y + ε)), one by one.
#[inline]
fn log_ratio(s: &Sample, m: &Rgb, eps: f64) -> [f64; 3] {
    [0, 1, 2].map(|c| ((m[c] + eps) / (s.value[c] + eps)).ln())
}

/// Per channel: (m − y)², y², ln((m + ε)/(y + ε))², the terms [`errors`] adds up (the
/// logarithm's ratio given).
#[inline]
fn error_terms(s: &Sample, m: &Rgb, ln_ratio: &[f64; 3]) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|c| {
        let y = s.value[c];
        [(m[c] - y).powi(2), y * y, ln_ratio[c] * ln_ratio[c]]
    })
}

/// [`errors`] from the terms of [`error_terms`].
fn sum_errors(terms: impl Iterator<Item = [[f64; 3]; 3]>) -> (f64, f64) {
    let (mut se, mut sy, mut sl, mut n) = (0.0, 0.0, 0.0, 0usize);
    for t in terms {
        for [e, y, l] in t {
            se += e;
            sy += y;
            sl += l;
            n += 1;
        }
    }
    ((se / sy.max(1e-300)).sqrt(), (sl / n.max(1) as f64).sqrt())
}

/// (relative RMS in linear space, RMS of log values) over channels of the given pairs.
pub fn errors<'a>(pairs: impl Iterator<Item = (&'a Sample, &'a Rgb)>, eps: f64) -> (f64, f64) {
    sum_errors(pairs.map(|(s, m)| error_terms(s, m, &log_ratio(s, m, eps))))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::paper_grid_measurement;

    fn samples() -> Vec<Sample> {
        let e = Effective::new(Rgb([0.3, 0.08, 0.05]), Rgb([0.2, 0.12, 0.05]), 6f64.to_radians().powi(2), 1.5, 0.05).unwrap();
        paper_grid_measurement(&e, 0.01, 3).samples
    }

    /// The AVX2 loop gives the bits of the SSE2 one: the fit does not depend on the CPU.
    #[test]
    fn linearise_is_the_same_on_every_cpu() {
        let s = samples();
        let eps = log_floor(&s);
        let per = PerSample::new(&s, eps);
        let p = P9::from_column_slice(&[0.3, 0.1, 0.05, 0.2, 0.1, 0.06, 1.47, 0.04f64.ln(), 0.011f64.ln()]);
        for (loss, fit_eta) in [(Loss::Log, true), (Loss::Log, false), (Loss::Linear, true)] {
            // Fresh data each time: no geometry cached from the other path. The third call
            // reuses the cached geometry.
            let a = linearise_with::<f64x4>(&FitData::new(&s, &per, 1, eps), &p, loss, fit_eta);
            let data = FitData::new(&s, &per, 1, eps);
            let b = linearise(&data, &p, loss, fit_eta);
            assert!(data.geometry.borrow().eta.is_some());
            let c = linearise(&data, &p, loss, fit_eta);
            assert_eq!(b.cost.to_bits(), c.cost.to_bits());
            assert_eq!(a.cost.to_bits(), b.cost.to_bits());
            assert!(a.jtj.iter().zip(b.jtj.iter()).all(|(x, y)| x.to_bits() == y.to_bits()));
            assert!(a.jtr.iter().zip(b.jtr.iter()).all(|(x, y)| x.to_bits() == y.to_bits()));
        }
        let coarse = FitData::new(&s, &PerSample::new(&s, eps), COARSE_STRIDE, eps);
        let (w, d) = ([0.01, 0.05, 0.2], [1e-3, 1e-2, 0.1, 0.3]);
        let (a, b) = (grid_table_with::<f64x4>(&coarse, 1.5, &w, &d), grid_table(&coarse, 1.5, &w, &d));
        assert!(a.iter().zip(&b).all(|(x, y)| x.0.to_bits() == y.0.to_bits() && x.1.iter().zip(y.1.iter()).all(|(u, v)| u.to_bits() == v.to_bits())));
        eprintln!("AVX2 path taken: {}", lanes::avx2());
    }

    /// The report's values are `model_values`' numbers.
    #[test]
    fn fitted_values_are_model_values() {
        let mut s = samples();
        s.truncate(733); // not a multiple of four: the tail goes the scalar way
        let eps = log_floor(&s);
        let data = FitData::new(&s, &PerSample::new(&s, eps), 1, eps);
        let e = Effective::new(Rgb([0.25, 0.1, 0.07]), Rgb([0.18, 0.1, 0.04]), 5f64.to_radians().powi(2), 1.45, 0.06).unwrap();
        let ((a, lr), b) = (fitted_values(&e, &s, &data), model_values(&e, &s));
        assert!(a.iter().zip(&b).all(|(x, y)| (0..3).all(|c| x[c].to_bits() == y[c].to_bits())));
        // The log ratios four at a time (wide's ln, a difference of logarithms up to ~12 in size) against libm's ln of the ratio.
        for ((x, m), l) in s.iter().zip(&b).zip(&lr) {
            for c in 0..3 {
                let want = ((m[c] + eps) / (x.value[c] + eps)).ln();
                assert!((l[c] - want).abs() <= 1e-12, "{} vs {want}", l[c]);
            }
        }
        // From the geometry cached at this η, and on SSE2.
        let p = P9::from_column_slice(&[0.25, 0.1, 0.07, 0.18, 0.1, 0.04, e.eta, e.w.ln(), e.delta.ln()]);
        linearise(&data, &p, Loss::Log, true);
        let e2 = to_effective(&p);
        assert_eq!(data.geometry.borrow().eta, Some(e2.eta.to_bits()));
        let ((c, lc), (d, ld)) = (fitted_values(&e2, &s, &data), fitted_values_with::<f64x4>(&e2, &s, &FitData::new(&s, &PerSample::new(&s, eps), 1, eps)));
        assert!(lc.iter().zip(&ld).all(|(x, y)| (0..3).all(|k| x[k].to_bits() == y[k].to_bits())), "log ratios differ between AVX2 and SSE2");
        let m = model_values(&e2, &s);
        assert!(c.iter().zip(&m).chain(d.iter().zip(&m)).all(|(x, y)| (0..3).all(|k| x[k].to_bits() == y[k].to_bits())));
    }
}
