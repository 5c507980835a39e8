//! The match as a bounded least-squares problem (readings/matching.rs, module notes): the
//! parameters, the paint they make, the residuals and a projected Levenberg–Marquardt.
//!
//! Parameters (held: η, the flakes' kind, the populations' relative spreads and their shares of
//! the flake reflectance per band, the flake size and layer thickness):
//! - ln w and ln s, s the factor on every population's δ (the glitter spread scaled alike);
//! - per band (RGB channel or 10 nm band) the substrate albedo a;
//! - per band the flakes: for translucent flakes their optical thickness τh = D⟨S⟩h·r, which is
//!   all the BRDF sees of them (Eq. 3), bounded by r ≤ 0.95 at the largest flake density; for
//!   opaque flakes r, with ln D⟨S⟩h one more parameter (coverage and reflectance differ there).
//!
//! The bounds are the manufacturing limits (design::LIMITS), so every iterate is a paint that
//! can be made. The readings are linear in the colours: XYZ at geometry i is
//! gloss_i·W·1 + shade_i·W·a_eff + Σ_k flake_ik·W·R_k with W the colour route's 3 × bands
//! matrix, so an evaluation costs one pass over the bands and one over the geometries.

use crate::colorimetry::{xyz_to_lab, Spectrum, BANDS};
use crate::composition::{effective_albedo, layer, FlakeKind};
use crate::design::{Binding, LIMITS};
use crate::flakes::{lobe, FlakeShape};
use crate::instrument::{ciede2000_terms, gloss_unit, Lab};
use crate::model::{gloss_lobe, Effective, Geometry};
use crate::rgb::Rgb;
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

const W: usize = 1;
const DELTA: usize = 2;
const A: usize = 3;
const R: usize = 4;
const D: usize = 5;

/// One ΔE00 counts as much as this many gloss units (a common production tolerance for 60°
/// gloss, ±2 GU) and as much as this many flop-index units (automotive flop tolerances, ±1).
pub const GLOSS_GU_PER_DE: f64 = 2.0;
pub const FLOP_PER_DE: f64 = 1.0;

/// What the problem holds fixed, and the targets.
#[derive(Debug, Clone)]
pub struct Problem {
    pub kind: FlakeKind,
    pub eta: f64,
    /// The populations' δ at s = 1 (sharpest first) and their shares of R per band.
    pub deltas: Vec<f64>,
    pub shares: Vec<Vec<f64>>,
    /// Colour route: XYZ of one unit of each band (3 × bands) and of the white.
    pub route: Vec<[f64; 3]>,
    pub white: [f64; 3],
    /// RGB of one unit of each band (for the gloss meter's coloured terms).
    pub rgb_of_band: Vec<Rgb>,
    pub geometries: Vec<Geometry>,
    pub target: Vec<Lab>,
    /// (ISO 2813 geometry index, GU).
    pub gloss: Vec<(usize, f64)>,
    /// Indices of 45as15, 45as45, 45as110 and the target's flop index.
    pub flop: Option<([usize; 3], f64)>,
    /// Largest D⟨S⟩h the flake density limit allows for the held flake size and thickness.
    pub dsh_max: f64,
}

/// A point of the problem: the paint's parameters in physical units.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    pub w: f64,
    pub s: f64,
    pub a: Vec<f64>,
    /// τh per band (translucent) or r per band (opaque).
    pub flakes: Vec<f64>,
    /// D⟨S⟩h (opaque flakes; unused for translucent ones).
    pub dsh: f64,
}

/// The effective colours of a point: a_eff and the total R per band.
pub fn colours(p: &Problem, x: &Point) -> (Vec<f64>, Vec<f64>) {
    let (inv_eta2, f) = (1.0 / (p.eta * p.eta), crate::fresnel::average_fresnel_internal(p.eta));
    let mut a_eff = Vec::with_capacity(x.a.len());
    let mut r_eff = Vec::with_capacity(x.a.len());
    for (a, t) in x.a.iter().zip(&x.flakes) {
        let l = match p.kind {
            FlakeKind::Translucent => layer(FlakeKind::Translucent, *t, 1.0),
            FlakeKind::Opaque => layer(FlakeKind::Opaque, *t, x.dsh),
        };
        a_eff.push(effective_albedo(*a, &l, inv_eta2, f));
        r_eff.push(l.r_eff);
    }
    (a_eff, r_eff)
}

/// The RGB paint of a point's colours (a spectral point's RGB projection): the gloss meter's
/// paint, and the result of an RGB match.
pub fn rgb_paint(p: &Problem, x: &Point, a_eff: &[f64], r_eff: &[f64]) -> Effective {
    let proj = |v: &dyn Fn(usize) -> f64| p.rgb_of_band.iter().enumerate().fold(Rgb::ZERO, |acc, (k, c)| acc + *c * v(k));
    let pops: Vec<(f64, Rgb)> = p.deltas.iter().enumerate().map(|(j, d)| (d * x.s, proj(&|k| p.shares[j][k] * r_eff[k]))).collect();
    let a = proj(&|k| a_eff[k]);
    let (shape, delta, r) = FlakeShape::from_populations(&pops).unwrap_or((FlakeShape::SINGLE, p.deltas[0] * x.s, Rgb::ZERO));
    Effective { a_eff: a, r_eff: r, delta, flakes: shape, eta: p.eta, w: x.w }
}

fn apply(m: &[[f64; 3]], v: impl Iterator<Item = f64>) -> [f64; 3] {
    let mut out = [0.0; 3];
    for (row, x) in m.iter().zip(v) {
        for c in 0..3 {
            out[c] += row[c] * x;
        }
    }
    out
}

/// CIELAB of the point's paint at every geometry, by the problem's colour route.
pub fn labs(p: &Problem, x: &Point) -> Vec<Lab> {
    let (a_eff, r_eff) = colours(p, x);
    let w_a = apply(&p.route, a_eff.iter().copied());
    let w_r: Vec<[f64; 3]> = p.shares.iter().map(|sh| apply(&p.route, sh.iter().zip(&r_eff).map(|(s, r)| s * r))).collect();
    let deltas: Vec<f64> = p.deltas.iter().map(|d| d * x.s).collect();
    p.geometries
        .iter()
        .map(|g| {
            // The colourless factors of Eq. 1 (spectral::basis): gloss, each population's f·P, shade.
            let gloss = g.r_gloss * gloss_lobe(g.cos_theta_spec, x.w);
            let shade = g.t_eta / PI;
            let mut xyz = [0.0; 3];
            for c in 0..3 {
                xyz[c] = gloss * p.white[c] + shade * w_a[c];
            }
            for (wr, d) in w_r.iter().zip(&deltas) {
                let f = g.f * lobe(g.cos_beta, *d);
                for c in 0..3 {
                    xyz[c] += f * wr[c];
                }
            }
            let xyz = xyz.map(|v| v * PI);
            xyz_to_lab(xyz, p.white)
        })
        .collect()
}

/// The residuals: three CIEDE2000 terms per geometry, then gloss and flop differences scaled
/// to ΔE00 units ([`GLOSS_GU_PER_DE`], [`FLOP_PER_DE`]).
pub fn residuals(p: &Problem, x: &Point) -> Vec<f64> {
    let labs = labs(p, x);
    let mut out = Vec::with_capacity(3 * labs.len() + 4);
    for (t, m) in p.target.iter().zip(&labs) {
        out.extend(ciede2000_terms(*t, *m));
    }
    if !p.gloss.is_empty() {
        let (a_eff, r_eff) = colours(p, x);
        let e = rgb_paint(p, x, &a_eff, &r_eff);
        for &(k, gu) in &p.gloss {
            out.push((gloss_unit(&e, k).gloss_units - gu) / GLOSS_GU_PER_DE);
        }
    }
    if let Some(([i15, i45, i110], fi)) = p.flop {
        out.push((flop(labs[i15].l, labs[i45].l, labs[i110].l) - fi) / FLOP_PER_DE);
    }
    out
}

/// X-Rite's flop index from L* at 15°, 45°, 110° (instrument::flop_index's formula).
pub fn flop(l15: f64, l45: f64, l110: f64) -> f64 {
    let d = l15 - l110;
    2.69 * d.signum() * d.abs().powf(1.11) / l45.max(1e-9).powf(0.86)
}

/// The problem's variables (scaled: logs for w, s and the opaque coverage), their bounds and
/// names for the bindings.
struct Layout {
    bands: usize,
    opaque: bool,
}

impl Layout {
    fn pack(&self, x: &Point) -> Vec<f64> {
        let mut v = vec![x.w.ln(), x.s.ln()];
        v.extend(&x.a);
        v.extend(&x.flakes);
        if self.opaque {
            v.push(x.dsh.ln());
        }
        v
    }
    fn unpack(&self, v: &[f64]) -> Point {
        let b = self.bands;
        Point {
            w: v[0].exp(),
            s: v[1].exp(),
            a: v[2..2 + b].to_vec(),
            flakes: v[2 + b..2 + 2 * b].to_vec(),
            dsh: if self.opaque { v[2 + 2 * b].exp() } else { f64::NAN },
        }
    }
}

/// The bounds of the scaled variables (module notes).
fn bounds(p: &Problem, l: &Layout) -> (Vec<f64>, Vec<f64>) {
    let dmin = p.deltas.iter().copied().fold(f64::INFINITY, f64::min);
    let dmax = p.deltas.iter().copied().fold(0.0, f64::max);
    let mut lo = vec![LIMITS[W].lo.ln(), (LIMITS[DELTA].lo / dmin).ln()];
    let mut hi = vec![LIMITS[W].hi.ln(), (LIMITS[DELTA].hi / dmax).ln()];
    lo.extend(std::iter::repeat_n(LIMITS[A].lo, l.bands));
    hi.extend(std::iter::repeat_n(LIMITS[A].hi, l.bands));
    lo.extend(std::iter::repeat_n(LIMITS[R].lo, l.bands));
    let flake_hi = if l.opaque { LIMITS[R].hi } else { LIMITS[R].hi * p.dsh_max };
    hi.extend(std::iter::repeat_n(flake_hi, l.bands));
    if l.opaque {
        lo.push(1e-4f64.ln());
        hi.push(p.dsh_max.ln());
    }
    (lo, hi)
}

/// The solution: the point, its cost ½Σr², the iterations, and the variables resting on a bound
/// that the objective pushes against, as bindings.
#[derive(Debug, Clone)]
pub struct Solution {
    pub point: Point,
    pub cost: f64,
    pub iterations: usize,
    pub bindings: Vec<Binding>,
}

/// The cost at which a match is met: ½Σr² = 1e-6, so ΔE00 ≤ 0.0015 at every geometry, a tenth
/// of a multi-angle instrument's repeatability or less.
const COST_MET: f64 = 1e-6;
/// Iterations without a relative drop of the cost by [`PROGRESS`] that end the search.
const PATIENCE: usize = 8;
const PROGRESS: f64 = 1e-6;

/// The least drop of Σ ΔE00² (the objective's units) that freeing a variable from its bound
/// would buy for the bound to count as binding (a change of ≈ 0.001 ΔE00).
const BINDING_GAIN: f64 = 1e-6;

fn cost(r: &[f64]) -> f64 {
    0.5 * r.iter().map(|v| v * v).sum::<f64>()
}

fn jacobian(p: &Problem, l: &Layout, v: &[f64], r0: &[f64], lo: &[f64], hi: &[f64]) -> DMatrix<f64> {
    let mut j = DMatrix::zeros(r0.len(), v.len());
    let mut y = v.to_vec();
    for k in 0..v.len() {
        let h0 = 1e-7 * (1.0 + v[k].abs());
        // Step inside the bounds.
        let h = if v[k] + h0 <= hi[k] { h0 } else { -h0 };
        y[k] = v[k] + h;
        let r = residuals(p, &l.unpack(&y));
        for i in 0..r0.len() {
            j[(i, k)] = (r[i] - r0[i]) / h;
        }
        y[k] = v[k];
        debug_assert!(v[k] >= lo[k] - 1e-12);
    }
    j
}

/// Projected Levenberg–Marquardt from `start` (inside the bounds): the variables at a bound
/// whose gradient points out of the box are held, the rest take the damped Gauss–Newton step,
/// clipped to the box; a step is kept only if it lowers the cost.
pub fn solve(p: &Problem, start: &Point) -> Solution {
    let l = Layout { bands: start.a.len(), opaque: p.kind == FlakeKind::Opaque };
    let (lo, hi) = bounds(p, &l);
    let mut v: Vec<f64> = l.pack(start).iter().zip(lo.iter().zip(&hi)).map(|(x, (a, b))| x.clamp(*a, *b)).collect();
    let n = v.len();
    let mut r = residuals(p, &l.unpack(&v));
    let mut c = cost(&r);
    let mut lambda = 1e-3;
    let mut iterations = 0;
    let mut j = jacobian(p, &l, &v, &r, &lo, &hi);
    let mut progressed = 0;
    while iterations < 200 && c > COST_MET {
        iterations += 1;
        if iterations - progressed > PATIENCE {
            break;
        }
        let g = j.tr_mul(&DVector::from_column_slice(&r));
        let at_bound = |k: usize| (v[k] <= lo[k] && g[k] > 0.0) || (v[k] >= hi[k] && g[k] < 0.0);
        let free: Vec<usize> = (0..n).filter(|&k| !at_bound(k)).collect();
        let jf = DMatrix::from_fn(r.len(), free.len(), |i, k| j[(i, free[k])]);
        let mut h = jf.tr_mul(&jf);
        let gf = DVector::from_fn(free.len(), |k, _| g[free[k]]);
        // Marquardt's scaling, floored at a tenth of the mean curvature: a band the readings
        // barely see (400 nm under D65/10°) is not sent to a limit by a huge cheap step.
        let mean = (0..free.len()).map(|k| h[(k, k)]).sum::<f64>() / free.len().max(1) as f64;
        let scale: Vec<f64> = (0..free.len()).map(|k| h[(k, k)].max(0.1 * mean).max(1e-12)).collect();
        for (k, s) in scale.iter().enumerate() {
            h[(k, k)] += lambda * s;
        }
        let Some(step) = h.cholesky().map(|ch| ch.solve(&(-gf))) else {
            lambda *= 10.0;
            continue;
        };
        let mut trial = v.clone();
        for (k, &i) in free.iter().enumerate() {
            trial[i] = (v[i] + step[k]).clamp(lo[i], hi[i]);
        }
        let rt = residuals(p, &l.unpack(&trial));
        let ct = cost(&rt);
        if ct.is_finite() && ct < c {
            if (c - ct) > PROGRESS * c {
                progressed = iterations;
            }
            v = trial;
            r = rt;
            c = ct;
            lambda = (lambda / 3.0).max(1e-12);
            j = jacobian(p, &l, &v, &r, &lo, &hi);
        } else {
            lambda *= 4.0;
            if lambda > 1e12 {
                break;
            }
        }
    }
    let g = j.tr_mul(&DVector::from_column_slice(&r));
    let jtj = j.tr_mul(&j);
    let point = l.unpack(&v);
    let mut bindings = Vec::new();
    for k in 0..n {
        // Freeing k alone would lower ½Σr² by g²/(2H) on the quadratic model (Σr² by twice that).
        if g[k] * g[k] / jtj[(k, k)].max(1e-300) < BINDING_GAIN {
            continue;
        }
        let side = if v[k] <= lo[k] + 1e-12 * (1.0 + lo[k].abs()) && g[k] > 0.0 {
            "lower"
        } else if v[k] >= hi[k] - 1e-12 * (1.0 + hi[k].abs()) && g[k] < 0.0 {
            "upper"
        } else {
            continue;
        };
        // The value the objective's quadratic model asks for, the others held.
        let wanted = v[k] - g[k] / jtj[(k, k)].max(1e-300);
        bindings.push(binding(p, &l, k, side, wanted));
    }
    Solution { point, cost: c, iterations, bindings }
}

/// A variable at its bound as a composition parameter's binding (band names: `.r`, `.g`, `.b`
/// for RGB, `.550nm` for spectra).
fn binding(p: &Problem, l: &Layout, k: usize, side: &'static str, wanted: f64) -> Binding {
    let band = |k: usize| {
        if l.bands == 3 {
            ["r", "g", "b"][k].to_string()
        } else {
            format!("{}nm", crate::colorimetry::wavelength_nm(k))
        }
    };
    let b = l.bands;
    let upper = side == "upper";
    match k {
        0 => Binding { parameter: "w".into(), side, limit: if upper { LIMITS[W].hi } else { LIMITS[W].lo }, needed: wanted.exp() },
        1 => {
            // The population that reaches the limit first: the broadest going up, the sharpest down.
            let j = if upper { p.deltas.len() - 1 } else { 0 };
            let parameter = if p.deltas.len() == 1 { "delta".to_string() } else { format!("flakes[{j}].delta") };
            let limit = if upper { LIMITS[DELTA].hi } else { LIMITS[DELTA].lo };
            Binding { parameter, side, limit, needed: p.deltas[j] * wanted.exp() }
        }
        k if k < 2 + b => Binding {
            parameter: format!("substrate_albedo.{}", band(k - 2)),
            side,
            limit: if upper { LIMITS[A].hi } else { LIMITS[A].lo },
            needed: wanted,
        },
        k if k < 2 + 2 * b => {
            let limit = if upper { LIMITS[R].hi } else { LIMITS[R].lo };
            // Translucent: τh at r = 0.95 and the largest density; name the reflectance.
            let needed = if l.opaque { wanted } else { wanted / p.dsh_max };
            Binding { parameter: format!("flake_reflectance.{}", band(k - 2 - b)), side, limit, needed }
        }
        _ => {
            let scale = p.dsh_max / LIMITS[D].hi;
            Binding { parameter: "flake_density".into(), side, limit: if upper { LIMITS[D].hi } else { 0.0 }, needed: wanted.exp() / scale }
        }
    }
}

/// The bands of a spectrum as a vector (and back), for the spectral problem.
pub fn bands_of(s: &Spectrum) -> Vec<f64> {
    s.0.to_vec()
}

pub fn spectrum_of(v: &[f64]) -> Spectrum {
    debug_assert_eq!(v.len(), BANDS);
    Spectrum(std::array::from_fn(|k| v[k]))
}
