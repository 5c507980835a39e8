//! The fit of one column of the table: the closures' roughnesses and colours at one view angle
//! (the module notes of `material.rs`, README "The paint material").
//!
//! Light directions all around the view's hemisphere are weighed as the rendered pixel weighs
//! them: an error in the BRDF at light incidence σ changes the pixel by cos σ of it, and ΔE00
//! reads the pixel's lightness as Y^⅓, so a relative error counts as (f cos σ)^⅔. Several
//! candidate fits (the gloss lobe round or mirror-centred, the fit's emphasis on the plane of
//! incidence or on the rest of the hemisphere, the flake lobes round or stretched) are compared
//! by ΔE00 itself at scoring directions in the plane of incidence and out of it, and the nearest
//! is the column.
//!
//! A gloss lobe sharper than the plane's probes resolve (w < 2°: silver, red, dark grey) is
//! probed at its own scale about the mirror direction as well, and its energy is fitted: what
//! the closures reflect of a uniform white world (their directional albedos, Cycles' Beckmann
//! tabulated in `closure::beckmann_albedo`) against the model's is one more row of the least
//! squares, and its ΔE00 one more term of a candidate's score. Point-light probes see a sharp
//! lobe's peak, not its energy; an environment-lit render sees the energy (README "The paint
//! material"). A flake population as sharp gets a lobe of its own, probed and fitted alike
//! ([`sharp_flakes`]; README "The paint material": the sharp flake lobe).

use super::closure::{beckmann_albedo, BeckmannBatch};
use super::table::{cycles_alpha, gloss_ratio, GlossShape, BROAD};
use crate::geometry::specular_centred;
use crate::model::Effective;
use crate::rgb::Rgb;
use std::cell::RefCell;
use std::collections::HashMap;
use std::f64::consts::PI;
use std::hash::{BuildHasherDefault, Hasher};
use std::rc::Rc;

/// One light direction of a view's fit: where it lies (in the plane of incidence, about the
/// mirror direction, elsewhere on the hemisphere), which sets its share of the fit.
struct Probe {
    wi: [f64; 3],
    region: Region,
}

#[derive(Clone, Copy)]
enum Region {
    InPlane,
    Mirror,
    Hemisphere,
}

/// The spacing of the probes in the plane of incidence, in degrees (±80°).
const PLANE_STEP: f64 = 2.0;

/// Whether a paint's gloss lobe is sharper than the plane's probes resolve (w below their
/// spacing): then the fit also probes the lobe at its own scale and fits its energy (the module
/// notes). Broader lobes the probes resolve, and their energy is fitted as it is (a uniform
/// world reflected within 1–7 % of the model at every view, measured: README "The paint
/// material").
fn sharp_gloss(p: &Effective) -> bool {
    p.w.to_degrees() < PLANE_STEP
}

/// For a paint of several flake populations whose sharpest is narrow in air (η√δ_1 below twice
/// the plane probes' spacing, 4°), the sharp flake lobe's base roughness η√(2δ_1): a fourth
/// closure, round, fitted at multiples [`SHARP_SCALES`] of it with its energy, as a sharp gloss
/// lobe's (the red refit's 0.7° beside 2.5° and 8.6°; the silver and dark grey refits' 0.2°
/// beside 2.6° and 5.2°). Up to 2° in air the probes do not resolve such a peak; from 2° to 4°
/// they do, but the narrow and broad lobes still cannot hold it beside the broader populations:
/// a paint of populations s, 2.5° and 8.6° measured ΔE00 medians 1.12–1.79 in the plane and
/// 0.98–1.71 out of it for s 1.44°–2.48° without the lobe, 0.59–1.42 and 0.62–1.10 with it; at
/// the bound (s, 5°, 12°: s 2.8° → 2.95°) 0.57 / 0.65 → 0.66 / 0.74, no step. Broader sharpest
/// populations (the blue and pearl refits', 5.9° and 7.4° in air) are left to the two flake
/// lobes: a lobe there lowered the fit's cost but raised the pearl's out-of-plane median
/// 1.12 → 1.58 (measured).
fn sharp_flakes(p: &Effective) -> Option<f64> {
    let pops = p.populations();
    let d1 = pops.first()?.0;
    let narrow = (p.eta * d1.sqrt()).to_degrees() < 2.0 * PLANE_STEP;
    (pops.len() > 1 && narrow).then(|| (p.eta * (2.0 * d1).sqrt()).max(1e-3))
}

/// Light directions for the view `wo` (in the x–z plane, x ≥ 0): the plane of incidence densely,
/// the mirror neighbourhood at the lobes' scale, and the hemisphere coarsely; `sharp` is the
/// sharp flake lobe's base roughness ([`sharp_flakes`]).
fn probes(wo: [f64; 3], p: &Effective, sharp: Option<f64>) -> Vec<Probe> {
    let mut v = Vec::new();
    // In the plane of incidence, light on the far side (the mirror side) and the near side.
    for k in -40..=40 {
        let s = (PLANE_STEP * k as f64).to_radians();
        v.push(Probe { wi: [-s.sin(), 0.0, s.cos()], region: Region::InPlane });
    }
    // Around the mirror direction of wo, at the scale of the two lobes: specular_centred puts
    // its first direction at polar σ on the +x side (where wo is) and the second around the
    // mirror of the first — by reciprocity, the light around the mirror of the view.
    let view_deg = wo[2].clamp(-1.0, 1.0).acos().to_degrees();
    let scale = (3.0 * p.w.max(p.delta.sqrt() * p.eta)).to_degrees().max(1.0);
    for i in 1..=12 {
        let t = scale * i as f64 / 4.0;
        for j in 0..8 {
            let (_, l) = specular_centred(view_deg, t, 22.5 * j as f64);
            if l[2] > 0.02 {
                v.push(Probe { wi: l, region: Region::Mirror });
            }
        }
    }
    // A sharp gloss lobe at its own scale: the mirror direction and rings at 0.5–2.5 w. The
    // plane's probes fall between its peak and nil, the rings above start at the flakes' scale
    // where it is nil, and beyond 80° from the normal nothing probed it: without these a
    // grazing view's gloss colour was fitted to nothing (silver at 84°: 157× the model's
    // reflection of a uniform world, a glowing rim on every silhouette).
    // A sharp flake population likewise, at its width in air η√δ_1.
    let sharp_scales = [sharp_gloss(p).then_some(p.w.to_degrees()), sharp.map(|a| a.to_degrees() / 2f64.sqrt())];
    let sharp_scales: Vec<f64> = sharp_scales.into_iter().flatten().collect();
    if !sharp_scales.is_empty() {
        v.push(Probe { wi: [-wo[0], -wo[1], wo[2]], region: Region::Mirror });
    }
    for scale_deg in sharp_scales {
        for &t in &[0.5, 1.0, 1.6, 2.5] {
            for j in 0..8 {
                let (_, l) = specular_centred(view_deg, t * scale_deg, 45.0 * j as f64);
                if l[2] > 0.0 {
                    v.push(Probe { wi: l, region: Region::Mirror });
                }
            }
        }
    }
    // The hemisphere.
    for ti in 0..11 {
        let t = (4.0 + 8.0 * ti as f64).to_radians();
        for pj in 0..6 {
            let ph = (15.0 + 30.0 * pj as f64).to_radians();
            v.push(Probe { wi: [t.sin() * ph.cos(), t.sin() * ph.sin(), t.cos()], region: Region::Hemisphere });
        }
    }
    v
}

/// The shares of the probes' regions (in the plane, about the mirror, the hemisphere): the plane
/// of incidence first, where instruments measure, or the rest of the hemisphere as much, where
/// a real object's pixels mostly see their lights.
const EMPHASES: [[f64; 3]; 2] = [[1.0, 0.3, 0.1], [1.0, 1.0, 0.5]];

/// The flake lobes' widths across the view's plane relative to along it that a candidate tries
/// (1: round). To first order about the mirror direction the refracted lobe is as a Beckmann
/// lobe across the plane (both depend on the tangential part of wi + wo alone); farther out, at
/// grazing views, it is wider.
const FLAKE_RATIOS: [f64; 4] = [0.8, 1.3, 1.8, 2.6];

/// The broad flake lobe's roughnesses relative to the flake lobe's that a paint of several flake
/// populations tries besides [`BROAD`] (one population keeps [`BROAD`]: the two lobes follow one
/// refracted Gaussian; several spread over up to 25× in δ).
const BROAD_SCALES: [f64; 5] = [1.6, 3.2, 4.6, 6.8, 10.0];

/// The sharp flake lobe's roughnesses relative to its population's η√(2δ_1) that the search
/// tries (seen from air the refracted lobe widens towards grazing views, as the narrow one's
/// [`SF`] multipliers allow).
const SHARP_SCALES: [f64; 6] = [0.7, 1.0, 1.4, 2.0, 2.8, 4.0];

/// The flake lobe's in-plane roughness multipliers about η√(2δ).
const SF: [f64; 15] = [0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.15, 1.3, 1.5, 1.8, 2.2, 2.8, 3.6, 4.8];

/// Number of closures: gloss, flake, broad flake, shade, and the sharp flake lobe of a paint
/// whose sharpest population needs one ([`sharp_flakes`]; its colour is nil otherwise).
const NB: usize = 5;

/// The weight of the directional albedo's relative error in the least squares, against the
/// same relative error at every probe (`Normal::new`).
const ENERGY: f64 = 1.0;

/// The weight of the ΔE00 of a candidate's reflection of a uniform world in its score.
const FURNACE: f64 = 1.0;

/// Floor of the fit's error weights, in 1/sr (a reflectance factor of about 0.01).
const FLOOR: f64 = 3e-3;

/// The fitted closures of one view angle.
#[derive(Debug, Clone, Copy)]
pub(super) struct ViewFit {
    pub cols: [Rgb; NB],
    /// (in-plane α_x, across/along ratio) of the gloss lobe and of the flake lobes.
    pub gloss: (f64, f64),
    pub flake: (f64, f64),
    /// The broad flake lobe's roughness relative to the flake lobe's.
    pub broad: f64,
    /// The sharp flake lobe's Cycles α (round; 0 where the paint has none).
    pub sharp: f64,
    cost: f64,
}

impl ViewFit {
    /// What the table's closures compute at this view angle (`MaterialTable::eval` at a column)
    /// for each of `lobes`' lights.
    fn values(&self, lobes: &Lobes) -> Vec<Rgb> {
        let (set, n) = lobes.set(self.gloss, self.flake, self.broad, self.sharp);
        let (g, f, b) = (&set[0].1, &set[1].1, &set[2].1);
        (0..lobes.lights.len())
            .map(|k| {
                let v = self.cols[0] * g[k] + self.cols[1] * f[k] + self.cols[2] * b[k] + self.cols[3] * (1.0 / PI);
                if n == NB - 1 {
                    v + self.cols[4] * set[3].1[k]
                } else {
                    v
                }
            })
            .collect()
    }

    /// What the closures reflect of a uniform white world: Σ colour × the lobe's directional
    /// albedo, plus the shade's colour.
    fn albedo(&self, lobes: &Lobes) -> Rgb {
        let a = lobes.albedos(self.gloss, self.flake, self.broad, self.sharp);
        self.cols[0] * a[0] + self.cols[1] * a[1] + self.cols[2] * a[2] + self.cols[3] + self.cols[4] * a[3]
    }
}

/// The key of a lobe's values at the probes: (α_x, ratio, scale) as bits.
type Key = (u64, u64, u64);

/// The caches of a view's fit, keyed by bit patterns of f64: hashed by a multiply–rotate of the
/// words (the Firefox hash) instead of SipHash, which took 7–8 % of a table fit's samples under
/// perf (the Polaris Silber fit; the criterion group "material table" could not resolve the gain
/// on this noisy machine). The keys are our own numbers, no input an attacker chooses.
type Cache<K, V> = HashMap<K, V, BuildHasherDefault<WordHasher>>;

#[derive(Default)]
struct WordHasher(u64);

impl Hasher for WordHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for chunk in bytes.chunks(8) {
            let mut word = [0u8; 8];
            word[..chunk.len()].copy_from_slice(chunk);
            self.write_u64(u64::from_le_bytes(word));
        }
    }

    fn write_u64(&mut self, word: u64) {
        self.0 = (self.0.rotate_left(5) ^ word).wrapping_mul(0x517c_c1b7_2722_0a95);
    }
}

/// The lobes' values at a view's light directions: Cycles' anisotropic Beckmann at in-plane
/// width α_x, ratio and a scale of α, kept per lobe; the α-independent geometry kept per
/// anisotropy.
struct Lobes<'a> {
    lights: &'a [[f64; 3]],
    wo: [f64; 3],
    geoms: RefCell<Cache<u64, Rc<BeckmannBatch>>>,
    values: RefCell<Cache<Key, Rc<Vec<f64>>>>,
    albedos: RefCell<Cache<Key, f64>>,
}

impl<'a> Lobes<'a> {
    fn new(lights: &'a [[f64; 3]], wo: [f64; 3]) -> Lobes<'a> {
        Lobes { lights, wo, geoms: Default::default(), values: Default::default(), albedos: Default::default() }
    }

    /// The lobe's directional albedo ([`beckmann_albedo`]), kept per lobe.
    fn albedo(&self, alpha_x: f64, ratio: f64, scale: f64) -> f64 {
        let key = (alpha_x.to_bits(), ratio.to_bits(), scale.to_bits());
        *self.albedos.borrow_mut().entry(key).or_insert_with(|| {
            let (alpha, a) = cycles_alpha(alpha_x, ratio);
            beckmann_albedo(self.wo[2], (alpha * scale).min(1.0), a)
        })
    }

    /// The directional albedos of the gloss lobe, of the flake and broad flake lobes and of the
    /// sharp flake lobe (0 where `sharp` is 0: none).
    fn albedos(&self, gloss: (f64, f64), flake: (f64, f64), broad: f64, sharp: f64) -> [f64; NB - 1] {
        [
            self.albedo(gloss.0, gloss.1, 1.0),
            self.albedo(flake.0, flake.1, 1.0),
            self.albedo(flake.0, flake.1, broad),
            if sharp > 0.0 { self.albedo(sharp, 1.0, 1.0) } else { 0.0 },
        ]
    }

    /// The values of a candidate's lobes, in the least squares' order: the gloss lobe, the flake
    /// and broad flake lobes (the broad one `broad` × the flake lobe's roughness, its ratio the
    /// flake lobe's), and the sharp flake lobe where `sharp` > 0 (the count of lobes second).
    fn set(&self, gloss: (f64, f64), flake: (f64, f64), broad: f64, sharp: f64) -> ([(Key, Rc<Vec<f64>>); NB - 1], usize) {
        let (g, f, b) = (self.get(gloss.0, gloss.1, 1.0), self.get(flake.0, flake.1, 1.0), self.get(flake.0, flake.1, broad));
        if sharp > 0.0 {
            ([g, f, b, self.get(sharp, 1.0, 1.0)], NB - 1)
        } else {
            let nil = ((0, 0, 0), Rc::clone(&g.1));
            ([g, f, b, nil], NB - 2)
        }
    }

    /// The least squares' fit of a candidate's lobes under `normal`: their colours and its cost.
    fn solve(&self, normal: &Normal, gloss: (f64, f64), flake: (f64, f64), broad: f64, sharp: f64) -> ([Rgb; NB], f64) {
        let (set, n) = self.set(gloss, flake, broad, sharp);
        let fitted: [(Key, &[f64]); NB - 1] = std::array::from_fn(|i| (set[i].0, &set[i].1[..]));
        normal.solve(&fitted[..n], || self.albedos(gloss, flake, broad, sharp))
    }

    fn get(&self, alpha_x: f64, ratio: f64, scale: f64) -> (Key, Rc<Vec<f64>>) {
        let key = (alpha_x.to_bits(), ratio.to_bits(), scale.to_bits());
        if let Some(v) = self.values.borrow().get(&key) {
            return (key, v.clone());
        }
        let (alpha, a) = cycles_alpha(alpha_x, ratio);
        let geoms =
            self.geoms.borrow_mut().entry(a.to_bits()).or_insert_with(|| Rc::new(BeckmannBatch::new(self.lights, self.wo, a))).clone();
        let v = Rc::new(geoms.eval((alpha * scale).min(1.0), self.lights.len()));
        self.values.borrow_mut().insert(key, v.clone());
        (key, v)
    }
}

/// The gloss ratios the search tries: [`gloss_ratio`] × cos^k ϑ (k = 1: a round Beckmann lobe).
const GLOSS_RATIO_POWERS: [f64; 4] = [1.0, 0.5, -0.5, -1.0];

/// Fits the closures of one view angle with the gloss lobe of the given shapes: for each shape
/// and emphasis, a coordinate search over the lobes' in-plane roughnesses (multiplicative grids
/// around the model's widths: gloss w/√2, flakes η√(2δ); the refracted flake lobe seen from air
/// widens towards grazing views, up to several ×), then over the gloss lobe's width across the
/// view's plane, with the colours by non-negative least squares; then that fit with the flake
/// lobes stretched. The candidate nearest the model in ΔE00 at the scoring directions is kept.
pub(super) fn fit_view(p: &Effective, cos_view: f64, shapes: &[GlossShape]) -> ViewFit {
    let cv = cos_view.clamp(0.02, 1.0);
    let wo = [(1.0 - cv * cv).sqrt(), 0.0, cv];
    let sharp = sharp_flakes(p);
    let probes = probes(wo, p, sharp);
    let target: Vec<Rgb> = probes.iter().map(|q| p.eval(q.wi, wo)).collect();
    // ΔE00 follows L* ∝ Y^⅓ of the pixel, Y ∝ f cos σ: an error dY weighs as dY / Y^⅔, so a
    // squared error of f as cos^⅔ σ / f^{4/3} (the module notes).
    let weights = |emphasis: &[f64; 3]| -> Vec<Rgb> {
        probes
            .iter()
            .zip(&target)
            .map(|(q, y)| {
                let share = emphasis[q.region as usize] * q.wi[2].max(0.0).powf(2.0 / 3.0);
                y.map(|v| share * (v + FLOOR).powf(-4.0 / 3.0))
            })
            .collect()
    };
    let lights: Vec<[f64; 3]> = probes.iter().map(|q| q.wi).collect();
    let lobes = Lobes::new(&lights, wo);
    let (ag0, af0) = ((p.w / 2f64.sqrt()).max(1e-3), (p.eta * (2.0 * p.delta).sqrt()).max(1e-3));
    let populations = p.populations().len();
    const SG: [f64; 8] = [1.0, 0.6, 0.7, 0.85, 1.2, 1.45, 1.75, 2.1];
    let search = |shape: GlossShape, normal: &Normal| {
        let rg0 = if shape == GlossShape::Round { 1.0 } else { gloss_ratio(cv) };
        let mut best =
            ViewFit { cols: [Rgb::ZERO; NB], gloss: (ag0, rg0), flake: (af0, 1.0), broad: BROAD, sharp: 0.0, cost: f64::INFINITY };
        let consider = |gloss: (f64, f64), jf: usize, broad: f64, sharp: f64, best: &mut ViewFit| {
            let af = af0 * SF[jf];
            let (cols, cost) = lobes.solve(normal, gloss, (af, 1.0), broad, sharp);
            if cost < best.cost {
                *best = ViewFit { cols, gloss, flake: (af, 1.0), broad, sharp, cost };
            }
        };
        let index = |best: &ViewFit| SF.iter().position(|&m| (af0 * m - best.flake.0).abs() < 1e-15).unwrap_or(6);
        // The flake lobe's in-plane width, coarse to fine (every other multiplier, then the neighbours).
        for jf in (0..SF.len()).step_by(2) {
            consider((ag0, rg0), jf, BROAD, 0.0, &mut best);
        }
        let coarse = index(&best);
        for jf in [coarse.wrapping_sub(1), coarse + 1] {
            if jf < SF.len() {
                consider((ag0, rg0), jf, BROAD, 0.0, &mut best);
            }
        }
        // Several flake populations: the broad lobe as far from the narrow one as their spreads
        // lie apart, and the narrow lobe's width again beside it.
        if populations > 1 {
            let jf = index(&best);
            for &b in &BROAD_SCALES {
                consider((ag0, rg0), jf, b, 0.0, &mut best);
            }
            let broad = best.broad;
            for jf in [jf.wrapping_sub(2), jf.wrapping_sub(1), jf + 1, jf + 2] {
                if jf < SF.len() {
                    consider((ag0, rg0), jf, broad, 0.0, &mut best);
                }
            }
        }
        // A sharp flake population: the sharp flake lobe at its scale, then the other two
        // flake lobes again beside it, their widths together (the narrow lobe's ±2 steps, the
        // broad one's ratio ×1.5^±1: searched one after the other instead, the dark grey
        // refit's in-plane median ΔE00 was 1.58, not 0.78). Every candidate of such a paint has
        // the lobe, so that the table's columns interpolate between lobes of one kind.
        if let Some(as0) = sharp {
            let (jf, broad) = (index(&best), best.broad);
            best.cost = f64::INFINITY;
            for &m in &SHARP_SCALES {
                consider((ag0, rg0), jf, broad, as0 * m, &mut best);
            }
            let sharp = best.sharp;
            for jf in [jf.wrapping_sub(2), jf.wrapping_sub(1), jf, jf + 1, jf + 2] {
                if jf < SF.len() {
                    for b in [broad, broad / 1.5, broad * 1.5] {
                        consider((ag0, rg0), jf, b, sharp, &mut best);
                    }
                }
            }
        }
        let (jf, broad, sharp) = (index(&best), best.broad, best.sharp);
        // The gloss lobe's in-plane width, then its width across the view's plane.
        for &m in &SG[1..] {
            consider((ag0 * m, rg0), jf, broad, sharp, &mut best);
        }
        let ag = best.gloss.0;
        for &k in if shape == GlossShape::Round { &[][..] } else { &GLOSS_RATIO_POWERS[..] } {
            consider((ag, rg0 * cv.powf(k)), jf, broad, sharp, &mut best);
        }
        best
    };
    // The same fit with the flake lobes stretched across the view's plane, where that is nearer
    // by the fit's own measure.
    let stretched = |fit: &ViewFit, normal: &Normal| {
        let mut best = *fit;
        for &r in &FLAKE_RATIOS {
            let (cols, cost) = lobes.solve(normal, fit.gloss, (fit.flake.0, r), fit.broad, fit.sharp);
            if cost < best.cost {
                best = ViewFit { cols, flake: (fit.flake.0, r), cost, ..*fit };
            }
        }
        best
    };
    // A lobe's energy is fitted, not only its values at the probes, for a gloss lobe sharper than
    // the plane's probes resolve and for a sharp flake lobe.
    let scoring = Scoring::new(p, wo, sharp_gloss(p) || sharp.is_some());
    let normals = EMPHASES.map(|e| Normal::new(weights(&e), &target, scoring.furnace.map(|(a, _)| a)));
    let scoring_lobes = Lobes::new(&scoring.lights, wo);
    let mut best: Option<(f64, ViewFit)> = None;
    for &shape in shapes {
        for normal in &normals {
            let round = search(shape, normal);
            // At the normal view the view's plane, and so a stretch across it, is undefined (the
            // material's tangent, the view projected onto the surface, vanishes there: Cycles
            // rendered such a column black).
            let stretched = if cv < 1.0 { stretched(&round, normal) } else { round };
            for fit in if stretched.flake.1 == 1.0 { vec![round] } else { vec![round, stretched] } {
                let score = scoring.score(&fit, &scoring_lobes);
                if best.as_ref().is_none_or(|b| score < b.0) {
                    best = Some((score, fit));
                }
            }
        }
    }
    best.expect("at least one gloss shape").1
}

mod normal;
mod scoring;
use normal::Normal;
use scoring::Scoring;

#[cfg(test)]
mod tests;
