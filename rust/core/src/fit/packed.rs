//! The samples packed four at a time for the fits' inner loops (`wide::f64x4` lanes, padded
//! with samples of weight zero), with the geometry cached at the η of the last evaluation.

use crate::fit::lanes::Lanes;
use crate::measurement::Sample;
use crate::model::{Geometry, Invariants};
use std::cell::RefCell;
use wide::f64x4;

/// The samples as the inner loop wants them: one array per η-independent quantity and the
/// data's logarithms, padded to a multiple of four with samples of weight zero, so that the
/// loop runs on four samples at a time (`wide::f64x4`) and allocates nothing.
pub(crate) struct FitData {
    /// Samples, before padding.
    pub(crate) n: usize,
    pub(crate) inv: Vec<Invariants<f64x4>>,
    /// y_c, ln(y_c + ε) and the weight (1, or 0 for padding), per block of four.
    pub(crate) y: Vec<[f64x4; 3]>,
    pub(crate) ln_y: Vec<[f64x4; 3]>,
    pub(crate) weight: Vec<f64x4>,
    pub(crate) eps: f64,
    /// The geometry and its η-derivative per block at the η of the last evaluation: a
    /// Levenberg–Marquardt step that holds η (fixed, or at its bound) reuses it.
    pub(crate) geometry: RefCell<GeometryCache>,
}

#[derive(Default)]
pub(crate) struct GeometryCache {
    /// The bits of η that `blocks` were computed at.
    pub(crate) eta: Option<u64>,
    pub(crate) blocks: Vec<[Geometry<f64x4>; 2]>,
}

/// What every stage needs per sample, computed once: the η-independent invariants and ln(y + ε).
pub(crate) struct PerSample {
    pub(crate) inv: Vec<Invariants>,
    pub(crate) ln_y: Vec<[f64; 3]>,
}

impl PerSample {
    pub(crate) fn new(samples: &[Sample], eps: f64) -> PerSample {
        PerSample {
            inv: samples.iter().map(|s| Invariants::new(s.wi, s.wo)).collect(),
            ln_y: samples.iter().map(|s| [0, 1, 2].map(|c| (s.value[c] + eps).ln())).collect(),
        }
    }
}

impl FitData {
    /// The samples `0, stride, 2·stride, …` packed four at a time.
    pub(crate) fn new(samples: &[Sample], per: &PerSample, stride: usize, eps: f64) -> FitData {
        let idx: Vec<usize> = (0..samples.len()).step_by(stride).collect();
        let blocks = idx.len().div_ceil(4);
        let (mut inv, mut y, mut ln_y, mut weight) =
            (Vec::with_capacity(blocks), Vec::with_capacity(blocks), Vec::with_capacity(blocks), Vec::with_capacity(blocks));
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

/// Packed invariants in the lane type `V`.
#[inline(always)]
pub(crate) fn inv_of<V: Lanes>(inv: &Invariants<f64x4>) -> Invariants<V> {
    Invariants {
        cos_sigma: V::of(&inv.cos_sigma),
        cos_theta: V::of(&inv.cos_theta),
        cos_theta_spec: V::of(&inv.cos_theta_spec),
        cos_d: V::of(&inv.cos_d),
        t2: V::of(&inv.t2),
    }
}

#[inline(always)]
pub(crate) fn geo_store<V: Lanes>(g: &Geometry<V>) -> Geometry<f64x4> {
    Geometry {
        cos_theta_spec: g.cos_theta_spec.store(),
        r_gloss: g.r_gloss.store(),
        t_eta: g.t_eta.store(),
        f: g.f.store(),
        cos_beta: g.cos_beta.store(),
    }
}

#[inline(always)]
pub(crate) fn geo_of<V: Lanes>(g: &Geometry<f64x4>) -> Geometry<V> {
    Geometry {
        cos_theta_spec: V::of(&g.cos_theta_spec),
        r_gloss: V::of(&g.r_gloss),
        t_eta: V::of(&g.t_eta),
        f: V::of(&g.f),
        cos_beta: V::of(&g.cos_beta),
    }
}
