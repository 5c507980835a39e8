//! The renderer's material: what Cycles' closures compute (a reference implementation, tested
//! against Cycles renders in `blender_tests/`), and the weights of those closures fitted to the
//! model per view angle, baked into a lookup table the node group reads.
//!
//! No shading node sees the light direction, so the material is a sum of closures whose colours
//! and roughnesses may depend only on the view angle ϑ (cos ϑ = N·V):
//!
//!   f_mat(wi, wo) = G(ϑ) · Beckmann(α_g(ϑ)) + C(ϑ) · Beckmann(α_f(ϑ)) + B(ϑ) · Beckmann(2.2 α_f(ϑ)) + A(ϑ) / π
//!
//! with G, C, B, A RGB and three Beckmann microfacet lobes (Cycles' Glossy BSDF, no Fresnel):
//! the binder's gloss, and the flake lobe as the sum of a narrow and a broad lobe, which follows
//! the refracted Gaussian seen from air better than one lobe does. For each
//! of [`LUT_SIZE`] view angles the roughnesses are searched around the model's own widths (gloss
//! w/√2, flakes η√(2δ), the refracted lobe seen from air) and the colours are the non-negative
//! least-squares fit, relative error, of the model over light directions in and out of the plane
//! of incidence. The remaining error — the model's light-side factors tη(σ) and the refracted
//! lobe's shape, which no view-only weight can follow — is measured by [`fidelity`].

use crate::geometry::specular_centred;
use crate::instrument::{ciede2000, lab_of_reflectance};
use crate::model::Effective;
use crate::rgb::Rgb;
use std::f64::consts::PI;

/// Cycles' Beckmann microfacet BSDF (Glossy BSDF, `distribution = 'BECKMANN'`, Fresnel 1):
/// D G₂ / (4 cos σ cos ϑ), D = exp(−tan²θh/α²)/(π α² cos⁴θh), G₂ = 1/(1 + Λ(wi) + Λ(wo)) with
/// Cycles' rational approximation of the Beckmann Λ; α = roughness².
pub fn beckmann(wi: [f64; 3], wo: [f64; 3], alpha: f64) -> f64 {
    let (ci, co) = (wi[2], wo[2]);
    if ci <= 0.0 || co <= 0.0 {
        return 0.0;
    }
    let h = [wi[0] + wo[0], wi[1] + wo[1], wi[2] + wo[2]];
    let hl = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt();
    let ch = h[2] / hl;
    let a2 = alpha * alpha;
    let c2 = ch * ch;
    let tan2 = (1.0 - c2) / c2;
    let d = (-tan2 / a2).exp() / (PI * a2 * c2 * c2);
    let lambda = |c: f64| {
        let t2 = (1.0 - c * c).max(0.0) / (c * c);
        if t2 <= 0.0 {
            return 0.0;
        }
        let a = 1.0 / (alpha * t2.sqrt());
        if a < 1.6 {
            (1.0 - 1.259 * a + 0.396 * a * a) / (3.535 * a + 2.181 * a * a)
        } else {
            0.0
        }
    };
    let g = 1.0 / (1.0 + lambda(ci) + lambda(co));
    d * g / (4.0 * ci * co)
}

/// The parts of [`beckmann`] that do not depend on α, for evaluating many roughnesses.
#[derive(Debug, Clone, Copy)]
struct BeckmannGeom {
    tan2_h: f64,
    /// 1/(π cos⁴θh · 4 cos σ cos ϑ)
    scale: f64,
    tan_i: f64,
    tan_o: f64,
    valid: bool,
}

impl BeckmannGeom {
    fn new(wi: [f64; 3], wo: [f64; 3]) -> BeckmannGeom {
        let (ci, co) = (wi[2], wo[2]);
        if ci <= 0.0 || co <= 0.0 {
            return BeckmannGeom { tan2_h: 0.0, scale: 0.0, tan_i: 0.0, tan_o: 0.0, valid: false };
        }
        let h = [wi[0] + wo[0], wi[1] + wo[1], wi[2] + wo[2]];
        let c2 = h[2] * h[2] / (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]);
        let tan = |c: f64| ((1.0 - c * c).max(0.0)).sqrt() / c;
        BeckmannGeom { tan2_h: (1.0 - c2) / c2, scale: 1.0 / (PI * c2 * c2 * 4.0 * ci * co), tan_i: tan(ci), tan_o: tan(co), valid: true }
    }
    /// [`beckmann`] at this geometry.
    #[inline]
    fn eval(&self, alpha: f64) -> f64 {
        if !self.valid {
            return 0.0;
        }
        let a2 = alpha * alpha;
        let lambda = |t: f64| {
            if t <= 0.0 {
                return 0.0;
            }
            let a = 1.0 / (alpha * t);
            if a < 1.6 { (1.0 - 1.259 * a + 0.396 * a * a) / (3.535 * a + 2.181 * a * a) } else { 0.0 }
        };
        (-self.tan2_h / a2).exp() * self.scale / a2 / (1.0 + lambda(self.tan_i) + lambda(self.tan_o))
    }
}

/// View angles of the table: cos ϑ = k/(LUT_SIZE − 1), k = 0 … LUT_SIZE − 1.
pub const LUT_SIZE: usize = 32;
/// Rows of the table image: gloss colour, flake colour, broad flake colour, shade colour,
/// (gloss roughness, flake roughness, broad roughness) — roughness as Cycles takes it, √α.
pub const LUT_ROWS: usize = 5;

/// The material's closure weights at the view angles of the table.
#[derive(Debug, Clone, PartialEq)]
pub struct Lut {
    pub gloss: Vec<Rgb>,
    pub flake: Vec<Rgb>,
    /// The broad flake lobe (roughness α_f·[`BROAD`]).
    pub broad: Vec<Rgb>,
    pub shade: Vec<Rgb>,
    /// Beckmann α of the gloss and flake lobes.
    pub alpha_gloss: Vec<f64>,
    pub alpha_flake: Vec<f64>,
}

/// One light direction of a view's fit, with its weight.
struct Probe {
    wi: [f64; 3],
    weight: f64,
}

/// Light directions for the view `wo` (in the x–z plane, x ≥ 0): the plane of incidence densely,
/// the mirror neighbourhood at the lobes' scale, and the hemisphere coarsely.
fn probes(wo: [f64; 3], p: &Effective) -> Vec<Probe> {
    let mut v = Vec::new();
    // In the plane of incidence, light on the far side (the mirror side) and the near side.
    for k in -40..=40 {
        let s = (2.0 * k as f64).to_radians();
        v.push(Probe { wi: [-s.sin(), 0.0, s.cos()], weight: 1.0 });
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
                v.push(Probe { wi: l, weight: 0.3 });
            }
        }
    }
    // The hemisphere.
    for ti in 0..11 {
        let t = (4.0 + 8.0 * ti as f64).to_radians();
        for pj in 0..6 {
            let ph = (15.0 + 30.0 * pj as f64).to_radians();
            v.push(Probe { wi: [t.sin() * ph.cos(), t.sin() * ph.sin(), t.cos()], weight: 0.1 });
        }
    }
    v
}

/// Number of closures: gloss, flake, broad flake, shade.
const NB: usize = 4;

/// Non-negative least squares for NB unknowns: min Σ w (b·x − y)², x ≥ 0, by trying every
/// active set (the normal matrix is NB × NB).
fn nnls(ata: [[f64; NB]; NB], aty: [f64; NB]) -> [f64; NB] {
    let mut best = [0.0; NB];
    let mut best_q = 0.0; // objective relative to x = 0: −2 aty·x + x·ata·x
    for mask in 1u32..(1 << NB) {
        // The subproblem on the active set, as a fixed-size system: inactive rows and columns
        // become the identity with a zero right-hand side.
        let mut m = nalgebra::SMatrix::<f64, NB, NB>::identity();
        let mut r = nalgebra::SVector::<f64, NB>::zeros();
        for i in (0..NB).filter(|k| mask & (1 << k) != 0) {
            r[i] = aty[i];
            for j in (0..NB).filter(|k| mask & (1 << k) != 0) {
                m[(i, j)] = ata[i][j];
            }
            // A little ridge keeps a degenerate basis (a lobe with no support) solvable.
            m[(i, i)] += 1e-12 * (1.0 + ata[i][i]);
        }
        let Some(sol) = m.lu().solve(&r) else { continue };
        if sol.iter().any(|&x| x < 0.0) {
            continue;
        }
        let x: [f64; NB] = std::array::from_fn(|i| sol[i]);
        let q = quad(&ata, &aty, &x);
        if q < best_q {
            best_q = q;
            best = x;
        }
    }
    best
}

/// −2 aty·x + x·ata·x.
fn quad(ata: &[[f64; NB]; NB], aty: &[f64; NB], x: &[f64; NB]) -> f64 {
    let mut q = 0.0;
    for i in 0..NB {
        q -= 2.0 * aty[i] * x[i];
        for j in 0..NB {
            q += x[i] * ata[i][j] * x[j];
        }
    }
    q
}

/// The broad flake lobe's roughness relative to the flake lobe's: with it, the sum of two
/// Beckmann lobes follows the refracted Gaussian's shape seen from air (and its tails).
pub const BROAD: f64 = 2.2;

/// Floor of the fit's error weights, in 1/sr (a reflectance factor of about 0.01).
const FLOOR: f64 = 3e-3;

/// The fitted closures of one view angle.
#[derive(Debug, Clone, Copy)]
struct ViewFit {
    cols: [Rgb; NB],
    alpha_gloss: f64,
    alpha_flake: f64,
    cost: f64,
}

/// Fits the closure weights of one view angle.
fn fit_view(p: &Effective, cos_view: f64) -> ViewFit {
    let cv = cos_view.clamp(0.02, 1.0);
    let wo = [(1.0 - cv * cv).sqrt(), 0.0, cv];
    let probes = probes(wo, p);
    let target: Vec<Rgb> = probes.iter().map(|q| p.eval(q.wi, wo)).collect();
    // ΔE00 follows L* ∝ Y^⅓: an error dY weighs as dY / Y^⅔.
    let weights: Vec<Rgb> = probes.iter().zip(&target).map(|(q, y)| y.map(|v| q.weight * (v + FLOOR).powf(-4.0 / 3.0))).collect();
    let geoms: Vec<BeckmannGeom> = probes.iter().map(|q| BeckmannGeom::new(q.wi, wo)).collect();
    let (ag0, af0) = ((p.w / 2f64.sqrt()).max(1e-3), (p.eta * (2.0 * p.delta).sqrt()).max(1e-3));
    let shade: Vec<f64> = vec![1.0 / PI; probes.len()];
    // The roughnesses: a coordinate search on multiplicative grids around the model's widths
    // (the refracted flake lobe seen from air widens towards grazing views, up to several ×).
    const SG: [f64; 8] = [1.0, 0.6, 0.7, 0.85, 1.2, 1.45, 1.75, 2.1];
    const SF: [f64; 15] = [0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.15, 1.3, 1.5, 1.8, 2.2, 2.8, 3.6, 4.8];
    let basis = |alpha: f64| -> Vec<f64> { geoms.iter().map(|g| g.eval(alpha.min(1.0))).collect() };
    // Flake bases on demand (the search visits about 10 of the 15 multipliers).
    let flakes: Vec<std::cell::OnceCell<(Vec<f64>, Vec<f64>)>> = SF.iter().map(|_| std::cell::OnceCell::new()).collect();
    let flake = |j: usize| flakes[j].get_or_init(|| (basis(af0 * SF[j]), basis(af0 * SF[j] * BROAD)));
    let mut best = ViewFit { cols: [Rgb::ZERO; NB], alpha_gloss: ag0, alpha_flake: af0, cost: f64::INFINITY };
    let consider = |ig: usize, jf: usize, bg: &[f64], best: &mut ViewFit| {
        let (f, b) = flake(jf);
        let (cols, cost) = solve_colours(&weights, &target, [bg, f, b, &shade]);
        if cost < best.cost {
            *best = ViewFit { cols: cols.map(Rgb), alpha_gloss: ag0 * SG[ig], alpha_flake: af0 * SF[jf], cost };
        }
    };
    let bg1 = basis(ag0);
    // Coarse to fine over the flake multipliers (every other one, then the neighbours).
    for jf in (0..SF.len()).step_by(2) {
        consider(0, jf, &bg1, &mut best);
    }
    let coarse = SF.iter().position(|&m| (af0 * m - best.alpha_flake).abs() < 1e-15).unwrap_or(6);
    for jf in [coarse.wrapping_sub(1), coarse + 1] {
        if jf < SF.len() {
            consider(0, jf, &bg1, &mut best);
        }
    }
    let jf = SF.iter().position(|&m| (af0 * m - best.alpha_flake).abs() < 1e-15).unwrap_or(6);
    for (ig, &m) in SG.iter().enumerate() {
        if ig != 0 {
            consider(ig, jf, &basis(ag0 * m), &mut best);
        }
    }
    best
}

/// The non-negative colours of the closures for fixed roughnesses, and the weighted cost.
fn solve_colours(weights: &[Rgb], target: &[Rgb], basis: [&[f64]; NB]) -> ([[f64; 3]; NB], f64) {
    let mut cols = [[0.0; 3]; NB];
    let mut cost = 0.0;
    for c in 0..3 {
        let mut ata = [[0.0; NB]; NB];
        let mut aty = [0.0; NB];
        let mut yy = 0.0;
        for k in 0..target.len() {
            let (y, w) = (target[k][c], weights[k][c]);
            let b = [basis[0][k], basis[1][k], basis[2][k], basis[3][k]];
            for i in 0..NB {
                aty[i] += w * b[i] * y;
                for j in 0..NB {
                    ata[i][j] += w * b[i] * b[j];
                }
            }
            yy += w * y * y;
        }
        let x = nnls(ata, aty);
        cost += yy + quad(&ata, &aty, &x);
        for i in 0..NB {
            cols[i][c] = x[i];
        }
    }
    (cols, cost)
}

/// Bakes the material's table for a paint (the view angles on two threads).
pub fn bake(p: &Effective) -> Lut {
    let fits: Vec<ViewFit> = std::thread::scope(|scope| {
        let half = LUT_SIZE / 2;
        let other = scope.spawn(move || (half..LUT_SIZE).map(|k| fit_view(p, k as f64 / (LUT_SIZE - 1) as f64)).collect::<Vec<_>>());
        let mut v: Vec<ViewFit> = (0..half).map(|k| fit_view(p, k as f64 / (LUT_SIZE - 1) as f64)).collect();
        v.extend(other.join().unwrap_or_default());
        v
    });
    Lut {
        gloss: fits.iter().map(|f| f.cols[0]).collect(),
        flake: fits.iter().map(|f| f.cols[1]).collect(),
        broad: fits.iter().map(|f| f.cols[2]).collect(),
        shade: fits.iter().map(|f| f.cols[3]).collect(),
        alpha_gloss: fits.iter().map(|f| f.alpha_gloss).collect(),
        alpha_flake: fits.iter().map(|f| f.alpha_flake).collect(),
    }
}

impl Lut {
    /// The table as an RGBA float image, row-major from the bottom row (Blender's pixel order):
    /// rows gloss, flake, shade, (√α_g, √α_f, 0); alpha 1.
    pub fn pixels(&self) -> Vec<f32> {
        let mut v = Vec::with_capacity(LUT_SIZE * LUT_ROWS * 4);
        for row in 0..LUT_ROWS {
            for k in 0..LUT_SIZE {
                let c = match row {
                    0 => self.gloss[k],
                    1 => self.flake[k],
                    2 => self.broad[k],
                    3 => self.shade[k],
                    _ => Rgb([self.alpha_gloss[k].sqrt(), self.alpha_flake[k].sqrt(), (self.alpha_flake[k] * BROAD).min(1.0).sqrt()]),
                };
                v.extend([c[0] as f32, c[1] as f32, c[2] as f32, 1.0]);
            }
        }
        v
    }

    /// What the node group computes at one pair of directions: the table read as Cycles'
    /// linear image interpolation does (between the two nearest view angles), then the closures.
    pub fn eval(&self, wi: [f64; 3], wo: [f64; 3]) -> Rgb {
        if wi[2] <= 0.0 || wo[2] <= 0.0 {
            return Rgb::ZERO;
        }
        let x = wo[2].clamp(0.0, 1.0) * (LUT_SIZE - 1) as f64;
        let k = (x.floor() as usize).min(LUT_SIZE - 2);
        let t = x - k as f64;
        let mix = |a: Rgb, b: Rgb| a * (1.0 - t) + b * t;
        // Cycles interpolates the stored roughness √α, as the image holds it.
        let mixr = |a: f64, b: f64| {
            let r = a.sqrt() * (1.0 - t) + b.sqrt() * t;
            r * r
        };
        let (g, f, b, s) = (
            mix(self.gloss[k], self.gloss[k + 1]),
            mix(self.flake[k], self.flake[k + 1]),
            mix(self.broad[k], self.broad[k + 1]),
            mix(self.shade[k], self.shade[k + 1]),
        );
        let broad = |a: f64| (a * BROAD).min(1.0);
        let (ag, af, ab) = (
            mixr(self.alpha_gloss[k], self.alpha_gloss[k + 1]),
            mixr(self.alpha_flake[k], self.alpha_flake[k + 1]),
            mixr(broad(self.alpha_flake[k]), broad(self.alpha_flake[k + 1])),
        );
        g * beckmann(wi, wo, ag) + f * beckmann(wi, wo, af) + b * beckmann(wi, wo, ab) + s * (1.0 / PI)
    }
}

/// Incidences and in-plane aspecular angles of the fidelity measurement (issue 4): the viewer
/// at polar angle σ − γ on the light's far side for γ < σ, valid where |σ − γ| < 90°.
pub const FIDELITY_SIGMA_DEG: [f64; 6] = [0.0, 15.0, 30.0, 45.0, 60.0, 75.0];
pub const FIDELITY_GAMMA_DEG: [f64; 6] = [-15.0, 15.0, 25.0, 45.0, 75.0, 110.0];

/// The fidelity geometries: (σ, γ, wi, wo), light in the x–z plane at x < 0 … as Cycles' test
/// scene sets it: light at polar σ towards −x, viewer at signed polar σ − γ (positive: +x, the
/// mirror side).
pub fn fidelity_geometries() -> Vec<(f64, f64, [f64; 3], [f64; 3])> {
    let mut v = Vec::new();
    for &s in &FIDELITY_SIGMA_DEG {
        for &g in &FIDELITY_GAMMA_DEG {
            let view = s - g;
            if view.abs() >= 90.0 {
                continue;
            }
            let (sr, vr) = (s.to_radians(), view.to_radians());
            v.push((s, g, [-sr.sin(), 0.0, sr.cos()], [vr.sin(), 0.0, vr.cos()]));
        }
    }
    v
}

/// CIEDE2000 between two BRDF values as CIELAB of their reflectance factors π·f.
pub fn delta_e_of_brdf(a: Rgb, b: Rgb) -> f64 {
    ciede2000(lab_of_reflectance(a * PI), lab_of_reflectance(b * PI))
}

/// Median, 95th percentile and maximum of a list.
pub fn stats(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(|a, b| a.total_cmp(b));
    let q = |p: f64| {
        let x = p * (v.len() - 1) as f64;
        let (i, t) = (x.floor() as usize, x - x.floor());
        if i + 1 < v.len() { v[i] * (1.0 - t) + v[i + 1] * t } else { v[i] }
    };
    (q(0.5), q(0.95), *v.last().unwrap_or(&f64::NAN))
}

/// ΔE00 of the material (as [`Lut::eval`] computes it) against the model at the fidelity
/// geometries: (σ, γ, ΔE00) each.
pub fn fidelity(p: &Effective, lut: &Lut) -> Vec<(f64, f64, f64)> {
    fidelity_geometries().into_iter().map(|(s, g, wi, wo)| (s, g, delta_e_of_brdf(lut.eval(wi, wo), p.eval(wi, wo)))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn beckmann_is_normalised_and_reciprocal() {
        // ∫ D cos θh dω = 1 for the Beckmann distribution: check through the BSDF at normal
        // incidence, where G₂ ≈ 1 for a narrow lobe: ∫ f cos ϑ dω ≈ 1.
        let alpha: f64 = 0.1;
        let wi = [0.0, 0.0, 1.0];
        let n = 400;
        let mut sum = 0.0;
        for i in 0..n {
            let t = (i as f64 + 0.5) / n as f64 * 0.8;
            for j in 0..64 {
                let ph = (j as f64 + 0.5) / 64.0 * 2.0 * PI;
                let wo = [t.sin() * ph.cos(), t.sin() * ph.sin(), t.cos()];
                sum += beckmann(wi, wo, alpha) * wo[2] * t.sin() * (0.8 / n as f64) * (2.0 * PI / 64.0);
            }
        }
        assert!((sum - 1.0).abs() < 0.01, "{sum}");
        let (a, b) = ([0.3, 0.1, 0.95f64.sqrt()], [-0.5, 0.2, 0.71f64.sqrt()]);
        assert!((beckmann(a, b, 0.2) - beckmann(b, a, 0.2)).abs() < 1e-15);
    }

    #[test]
    fn table_exr_round_trips_pixels_and_provenance() {
        let lut = bake(&crate::synth::sample_paint());
        let dir = std::env::temp_dir().join(format!("flakelab_exr_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.exr").to_string_lossy().to_string();
        write_lut_exr(&lut, &path, &[("paint", "sample → red".into()), ("version", crate::VERSION.into())]).unwrap();
        let (attrs, px) = read_lut_exr(&path).unwrap();
        assert_eq!(px, lut.pixels());
        assert!(attrs.contains(&("flakelab:paint".to_string(), "sample ? red".to_string())), "{attrs:?}");
        assert!(attrs.iter().any(|(k, v)| k == "flakelab:version" && v == crate::VERSION));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn jittered_grid_coverage_has_the_small_ball_limit() {
        // Small balls do not overlap: f → (4/3)πr³ (one point per unit cell).
        for r in [0.1, 0.2] {
            let want = 4.0 / 3.0 * PI * r * r * r;
            assert!((jitter_coverage(r) - want).abs() < 0.1 * want + 0.003, "{r}: {} vs {want}", jitter_coverage(r));
        }
        assert!(jitter_coverage(1.5) > 0.99 && jitter_coverage(0.0) == 0.0);
    }

    #[test]
    fn the_baked_material_follows_the_model() {
        let p = crate::synth::sample_paint();
        let lut = bake(&p);
        let (median, p95, max) = stats(fidelity(&p, &lut).iter().map(|x| x.2).collect());
        // Issue 4: at most half the naive Principled baseline (median 3.3, p95 23).
        assert!(median <= 1.6 && p95 <= 11.0, "median {median:.2}, p95 {p95:.2}, max {max:.2}");
    }
}

/// Parameters of the node tree's discrete flakes (sparkle), from the composition.
///
/// Flakes are balls of radius r around the points of Blender's Voronoi grid (one point uniform in
/// each cell, ρ cells per mm³), cut by the paint's surface: a cut is a disc of mean area ⅔πr²,
/// which is set to the flake area ⟨S⟩; discs per mm² are 2rρ (any stationary point process),
/// which is set to the visible flake density N. The area fraction f they cover is that of the
/// jittered grid, not of a Poisson process (whose 1 − e^{−N⟨S⟩} would be 20 % low at r ≈ 0.45
/// cells): [`jitter_coverage`] measures it once by Monte Carlo.
/// Inside a flake the narrow flake lobe is replaced by one glint of its colour ÷ f, roughness
/// `glint` × the lobe's, normal tilted by Gaussian slopes making up the rest of the lobe's
/// width, so that averaged over many flakes the glints give the lobe back.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Sparkle {
    /// Voronoi cells per metre (Blender units).
    pub cells_per_m: f64,
    /// Flake radius in cell units.
    pub radius_cells: f64,
    /// Area fraction f covered by flakes.
    pub coverage: f64,
    /// A glint's Beckmann α relative to the flake lobe's.
    pub glint: f64,
}

/// A glint's roughness relative to the lobe's: sharp enough to sparkle, broad enough that a few
/// thousand flakes average to the lobe.
pub const GLINT: f64 = 0.75;

pub fn sparkle(c: &crate::composition::Composition) -> Sparkle {
    let d = crate::design::attributes(c);
    let n = d.get(crate::design::Attribute::SparkleDensity).max(1e-9); // per mm²
    let area = c.flake_area * 1e-6; // mm²
    let r = (1.5 * area / PI).sqrt(); // mm: ⅔πr² = ⟨S⟩
    let rho = n / (2.0 * r); // per mm³
    let cells_per_mm = rho.cbrt();
    let radius_cells = r * cells_per_mm;
    Sparkle { cells_per_m: cells_per_mm * 1e3, radius_cells, coverage: jitter_coverage(radius_cells), glint: GLINT }
}

/// Fraction of space within `r` (cell units) of the nearest point of a jittered grid (one point
/// uniform in each unit cell, as Blender's Voronoi texture with randomness 1): a table over
/// r ∈ [0, 1.5] by Monte Carlo (fixed seed, 40 000 points per entry, σ ≈ 0.0025), built once,
/// interpolated linearly.
pub fn jitter_coverage(r: f64) -> f64 {
    static TABLE: std::sync::OnceLock<Vec<f64>> = std::sync::OnceLock::new();
    const N: usize = 61;
    const R_MAX: f64 = 1.5;
    let table = TABLE.get_or_init(|| {
        let point = |c: [i64; 3]| {
            let mut h = crate::synth::SplitMix64((c[0] as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (c[1] as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F) ^ (c[2] as u64).wrapping_mul(0x1656_67B1_9E37_79F9));
            [c[0] as f64 + h.uniform(), c[1] as f64 + h.uniform(), c[2] as f64 + h.uniform()]
        };
        let mut rng = crate::synth::SplitMix64(2004);
        let samples = 40_000;
        let mut nearest: Vec<f64> = (0..samples)
            .map(|_| {
                let x = [rng.range(0.0, 64.0), rng.range(0.0, 64.0), rng.range(0.0, 64.0)];
                let base = x.map(|v| v.floor() as i64);
                let mut best = f64::INFINITY;
                for dx in -1..=1 {
                    for dy in -1..=1 {
                        for dz in -1..=1 {
                            let p = point([base[0] + dx, base[1] + dy, base[2] + dz]);
                            best = best.min((0..3).map(|k| (p[k] - x[k]).powi(2)).sum::<f64>());
                        }
                    }
                }
                best.sqrt()
            })
            .collect();
        nearest.sort_by(|a, b| a.total_cmp(b));
        (0..N).map(|k| nearest.partition_point(|&d| d < R_MAX * k as f64 / (N - 1) as f64) as f64 / samples as f64).collect()
    });
    let x = (r / R_MAX).clamp(0.0, 1.0) * (N - 1) as f64;
    let k = (x.floor() as usize).min(N - 2);
    table[k] + (table[k + 1] - table[k]) * (x - k as f64)
}

/// Writes the material's table as an RGBA float EXR (top row first, as EXR stores it; the same
/// rows as [`Lut::pixels`]) with `provenance` as text attributes of its header (`flakelab:*`),
/// atomically. Non-Latin-1 characters (EXR text is bytes) become '?'.
pub fn write_lut_exr(lut: &Lut, path: &str, provenance: &[(&str, String)]) -> crate::error::Result<()> {
    use exr::prelude::*;
    let px = lut.pixels();
    let (w, h) = (LUT_SIZE, LUT_ROWS);
    let channels = SpecificChannels::rgba(|Vec2(x, y): Vec2<usize>| {
        let k = ((h - 1 - y) * w + x) * 4; // EXR's first row is the top
        (px[k], px[k + 1], px[k + 2], px[k + 3])
    });
    let mut layer = Layer::new((w, h), LayerAttributes::named("flakelab_material_table"), Encoding::FAST_LOSSLESS, channels);
    let latin1 = |s: &str| -> String { s.chars().map(|c| if (c as u32) < 256 { c } else { '?' }).collect() };
    for (k, v) in provenance {
        let (Some(key), Some(value)) = (Text::new_or_none(latin1(&format!("flakelab:{k}"))), Text::new_or_none(latin1(v))) else {
            continue;
        };
        layer.attributes.other.insert(key, AttributeValue::Text(value));
    }
    let tmp = format!("{path}.tmp.exr");
    Image::from_layer(layer)
        .write()
        .to_file(&tmp)
        .map_err(|e| crate::error::Error::Io { path: path.to_string(), reason: format!("writing EXR: {e}") })?;
    std::fs::rename(&tmp, path).map_err(|e| crate::error::Error::io(path, &e))
}

/// Reads back a table EXR's `flakelab:*` header attributes and pixels (bottom row first).
pub fn read_lut_exr(path: &str) -> crate::error::Result<(Vec<(String, String)>, Vec<f32>)> {
    use exr::prelude::*;
    let bad = |e: exr::error::Error| crate::error::Error::parse(path, crate::error::Location::File, format!("not a readable EXR: {e}"));
    let image = read_first_rgba_layer_from_file(
        path,
        |res, _| (res, vec![0f32; res.width() * res.height() * 4]),
        |(res, v): &mut (Vec2<usize>, Vec<f32>), Vec2(x, y), (r, g, b, a): (f32, f32, f32, f32)| {
            let k = ((res.height() - 1 - y) * res.width() + x) * 4;
            v[k..k + 4].copy_from_slice(&[r, g, b, a]);
        },
    )
    .map_err(bad)?;
    let attrs = image
        .layer_data
        .attributes
        .other
        .iter()
        .filter_map(|(k, v)| match v {
            AttributeValue::Text(t) => Some((k.to_string(), t.to_string())),
            _ => None,
        })
        .filter(|(k, _)| k.starts_with("flakelab:"))
        .collect();
    Ok((attrs, image.layer_data.channel_data.pixels.1))
}

/// OpenPBR surface parameters for a paint, from its material table at normal view: the coat is
/// the binder (IOR η, the gloss lobe's roughness); the base mixes a metal (the flake lobes) and a
/// diffuse (the shade) by metalness = the flakes' share of the reflectance's luminance, with
/// `base_color` their sum (a Beckmann lobe of colour C reflects ≈ C, the diffuse one A). The
/// flakes' view dependence and sparkle have no place in the standard.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct OpenPbr {
    pub base_weight: f64,
    pub base_color: [f64; 3],
    pub base_metalness: f64,
    pub specular_weight: f64,
    pub specular_roughness: f64,
    pub coat_weight: f64,
    pub coat_ior: f64,
    pub coat_roughness: f64,
    pub coat_color: [f64; 3],
}

pub fn openpbr(p: &Effective, lut: &Lut) -> OpenPbr {
    let k = LUT_SIZE - 1; // normal view
    let flakes = lut.flake[k] + lut.broad[k];
    let total = flakes + lut.shade[k];
    let lum = |v: Rgb| 0.2126 * v[0] + 0.7152 * v[1] + 0.0722 * v[2];
    OpenPbr {
        base_weight: 1.0,
        base_color: total.map(|v| v.min(1.0)).0,
        base_metalness: lum(flakes) / lum(total).max(1e-9),
        specular_weight: 0.0,
        specular_roughness: lut.alpha_flake[k].sqrt(),
        coat_weight: 1.0,
        coat_ior: p.eta,
        coat_roughness: lut.alpha_gloss[k].sqrt(),
        coat_color: [1.0; 3],
    }
}
