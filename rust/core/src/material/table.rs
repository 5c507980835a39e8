//! The per-view table: the closures' colours and roughnesses fitted to the model at each view
//! angle (the module notes of `material.rs`).

use super::closure::{beckmann_aniso, BeckmannGeom};
use crate::geometry::specular_centred;
use crate::model::Effective;
use crate::rgb::Rgb;
use std::f64::consts::PI;

/// View angles of the table: cos ϑ = k/(TABLE_COLUMNS − 1), k = 0 … TABLE_COLUMNS − 1.
pub const TABLE_COLUMNS: usize = 32;
/// Rows of the table image: gloss colour, flake colour, broad flake colour, shade colour,
/// (gloss roughness, flake roughness, broad roughness) — roughness as Cycles takes it, √α —
/// and (gloss, flake, broad) anisotropy, Cycles' Anisotropy with the view as the tangent.
pub const TABLE_ROWS: usize = 6;

/// What each row of the table image holds, bottom row first.
pub const ROW_NAMES: [&str; TABLE_ROWS] = ["gloss", "flake", "broad", "shade", "roughness", "anisotropy"];

/// The view angle of column `k`: cos ϑ = k/(TABLE_COLUMNS − 1).
pub fn column_cos(k: usize) -> f64 {
    k as f64 / (TABLE_COLUMNS - 1) as f64
}

/// The texture coordinate u at which the node tree reads view angle cos ϑ: texel centres,
/// cos ϑ = 0 at u = 0.5/W and cos ϑ = 1 at u = 1 − 0.5/W, linear in between (u = a·cos ϑ + b with
/// the pair [`texel_u_coefficients`] returns).
pub fn texel_u(cos_view: f64) -> f64 {
    let (a, b) = texel_u_coefficients();
    a * cos_view + b
}

/// (a, b) of u = a·cos ϑ + b: a = (W − 1)/W, b = 0.5/W.
pub fn texel_u_coefficients() -> (f64, f64) {
    let w = TABLE_COLUMNS as f64;
    ((w - 1.0) / w, 0.5 / w)
}

/// The texture coordinate v of row `row`'s centre.
pub fn row_v(row: usize) -> f64 {
    (row as f64 + 0.5) / TABLE_ROWS as f64
}

/// The material's closure weights at the view angles of the table.
#[derive(Debug, Clone, PartialEq)]
pub struct MaterialTable {
    pub gloss: Vec<Rgb>,
    pub flake: Vec<Rgb>,
    /// The broad flake lobe (roughness α_f·[`BROAD`]).
    pub broad: Vec<Rgb>,
    pub shade: Vec<Rgb>,
    /// Beckmann α of the gloss and flake lobes.
    /// Cycles' α (roughness²) and Anisotropy of the gloss lobe and of the flake lobes (the
    /// broad one has α × [`BROAD`] and the flake lobe's anisotropy); the tangent is the view.
    pub alpha_gloss: Vec<f64>,
    pub alpha_flake: Vec<f64>,
    pub aniso_gloss: Vec<f64>,
    pub aniso_flake: Vec<f64>,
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
                          // All four active first: where that solution is feasible it is the minimiser (the problem is
                          // convex), and the other sets need not be tried.
    for mask in std::iter::once((1u32 << NB) - 1).chain(1u32..(1 << NB) - 1) {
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
        if mask == (1 << NB) - 1 {
            return x;
        }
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
    /// (in-plane α_x, across/along ratio) of the gloss lobe and of the flake lobes.
    gloss: (f64, f64),
    flake: (f64, f64),
    cost: f64,
}

/// Cycles' (α, Anisotropy) of a Beckmann lobe of width `alpha_x` along the view's plane and
/// `ratio` × that across it: α_x = α(1 − a), α_y = α/(1 − a) for a ≥ 0 and α_x = α/(1 + a),
/// α_y = α(1 + a) for a < 0 (Cycles' Glossy BSDF), so α = α_x √ratio and a = 1 − 1/√ratio
/// (ratio ≥ 1) or √ratio − 1; |a| ≤ 0.9 (Cycles clamps it at 0.99).
/// Cycles saturates α_x and α_y at 1, so a ratio above 1/α_x is reduced to it: the in-plane
/// width is kept, the lobe is as wide across as Cycles allows.
pub fn cycles_alpha(alpha_x: f64, ratio: f64) -> (f64, f64) {
    let cap = (1.0 / alpha_x).max(1.0);
    let r = ratio.min(cap).clamp(0.01, 100.0).sqrt();
    (alpha_x * r, if r >= 1.0 { 1.0 - 1.0 / r } else { r - 1.0 })
}

/// The gloss lobe's width across the view's plane relative to along it, for a round lobe about
/// the mirror direction. The model's gloss lobe e^{(cos Θ − 1)/w²} is round there; a Beckmann
/// lobe is round in the half vector, which turns by Θ/2 when the view leaves the mirror
/// direction in the plane of incidence but by Θ/(2 cos ϑ) across it, so across the plane it
/// must be wider by 1/cos ϑ (README "The paint material").
pub fn gloss_ratio(cos_view: f64) -> f64 {
    1.0 / cos_view.clamp(0.01, 1.0)
}

/// The gloss ratios the table's fit tries: [`gloss_ratio`] × cos^k ϑ (k = 1: a round Beckmann
/// lobe). The flake lobes stay round: the model's P(β) and a Beckmann D both depend on the
/// tangential part of wi + wo alone (tan β̄ = |t|/(η(cos σ̄ + cos ϑ̄)), tan θh = |t|/(cos σ + cos ϑ)),
/// so the two are alike across the plane of incidence.
const GLOSS_RATIO_POWERS: [f64; 4] = [1.0, 0.5, -0.5, -1.0];

/// The probes' values of one lobe: Cycles' anisotropic Beckmann at in-plane width α_x and ratio,
/// the α-independent geometry kept per anisotropy.
struct Lobe<'a> {
    probes: &'a [Probe],
    wo: [f64; 3],
    geoms: std::cell::RefCell<Vec<(u64, std::rc::Rc<Vec<BeckmannGeom>>)>>,
}

impl Lobe<'_> {
    fn basis(&self, alpha_x: f64, ratio: f64, scale: f64) -> Vec<f64> {
        let (alpha, a) = cycles_alpha(alpha_x, ratio);
        let geoms = {
            let mut cache = self.geoms.borrow_mut();
            match cache.iter().find(|c| c.0 == a.to_bits()) {
                Some(c) => c.1.clone(),
                None => {
                    let g =
                        std::rc::Rc::new(self.probes.iter().map(|q| BeckmannGeom::with_anisotropy(q.wi, self.wo, a)).collect::<Vec<_>>());
                    cache.push((a.to_bits(), g.clone()));
                    g
                }
            }
        };
        geoms.iter().map(|g| g.eval((alpha * scale).min(1.0))).collect()
    }
}

/// Fits the closure weights of one view angle: a coordinate search over the lobes' in-plane
/// roughnesses (multiplicative grids around the model's widths: gloss w/√2, flakes η√(2δ); the
/// refracted flake lobe seen from air widens towards grazing views, up to several ×), then over
/// their widths across the view's plane; the colours by non-negative least squares.
fn fit_view(p: &Effective, cos_view: f64) -> [ViewFit; 2] {
    let cv = cos_view.clamp(0.02, 1.0);
    let wo = [(1.0 - cv * cv).sqrt(), 0.0, cv];
    let probes = probes(wo, p);
    let target: Vec<Rgb> = probes.iter().map(|q| p.eval(q.wi, wo)).collect();
    // ΔE00 follows L* ∝ Y^⅓: an error dY weighs as dY / Y^⅔.
    let weights: Vec<Rgb> = probes.iter().zip(&target).map(|(q, y)| y.map(|v| q.weight * (v + FLOOR).powf(-4.0 / 3.0))).collect();
    let lobe = Lobe { probes: &probes, wo, geoms: Default::default() };
    let (ag0, af0) = ((p.w / 2f64.sqrt()).max(1e-3), (p.eta * (2.0 * p.delta).sqrt()).max(1e-3));
    let shade: Vec<f64> = vec![1.0 / PI; probes.len()];
    const SG: [f64; 8] = [1.0, 0.6, 0.7, 0.85, 1.2, 1.45, 1.75, 2.1];
    const SF: [f64; 15] = [0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.15, 1.3, 1.5, 1.8, 2.2, 2.8, 3.6, 4.8];
    type Bases = (Vec<f64>, Vec<f64>);
    // The flake lobes' bases, shared by both gloss shapes (the search visits about 10 of 15).
    let flakes: Vec<std::cell::OnceCell<Bases>> = SF.iter().map(|_| std::cell::OnceCell::new()).collect();
    let flake = |j: usize| flakes[j].get_or_init(|| (lobe.basis(af0 * SF[j], 1.0, 1.0), lobe.basis(af0 * SF[j], 1.0, BROAD)));
    let search = |shape: GlossShape| {
        let rg0 = if shape == GlossShape::Round { 1.0 } else { gloss_ratio(cv) };
        let mut best = ViewFit { cols: [Rgb::ZERO; NB], gloss: (ag0, rg0), flake: (af0, 1.0), cost: f64::INFINITY };
        let consider = |gloss: (f64, f64), jf: usize, bg: &[f64], best: &mut ViewFit| {
            let bf = flake(jf);
            let (cols, cost) = solve_colours(&weights, &target, [bg, &bf.0, &bf.1, &shade]);
            if cost < best.cost {
                *best = ViewFit { cols: cols.map(Rgb), gloss, flake: (af0 * SF[jf], 1.0), cost };
            }
        };
        // The flake lobe's in-plane width, coarse to fine (every other multiplier, then the neighbours).
        let bg = lobe.basis(ag0, rg0, 1.0);
        for jf in (0..SF.len()).step_by(2) {
            consider((ag0, rg0), jf, &bg, &mut best);
        }
        let coarse = SF.iter().position(|&m| (af0 * m - best.flake.0).abs() < 1e-15).unwrap_or(6);
        for jf in [coarse.wrapping_sub(1), coarse + 1] {
            if jf < SF.len() {
                consider((ag0, rg0), jf, &bg, &mut best);
            }
        }
        let jf = SF.iter().position(|&m| (af0 * m - best.flake.0).abs() < 1e-15).unwrap_or(6);
        // The gloss lobe's in-plane width, then its width across the view's plane.
        for &m in &SG[1..] {
            consider((ag0 * m, rg0), jf, &lobe.basis(ag0 * m, rg0, 1.0), &mut best);
        }
        let ag = best.gloss.0;
        for &k in if shape == GlossShape::Round { &[][..] } else { &GLOSS_RATIO_POWERS[..] } {
            let r = rg0 * cv.powf(k);
            consider((ag, r), jf, &lobe.basis(ag, r, 1.0), &mut best);
        }
        best
    };
    [search(GlossShape::Round), search(GlossShape::MirrorCentred)]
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
                let wb = w * b[i];
                aty[i] += wb * y;
                for j in i..NB {
                    ata[i][j] += wb * b[j];
                }
            }
            yy += w * y * y;
        }
        for i in 0..NB {
            for j in 0..i {
                ata[i][j] = ata[j][i];
            }
        }
        let x = nnls(ata, aty);
        cost += yy + quad(&ata, &aty, &x);
        for i in 0..NB {
            cols[i][c] = x[i];
        }
    }
    (cols, cost)
}

/// How the gloss lobe is shaped across the plane of the view: round in the half vector (a plain
/// Beckmann lobe) or stretched to be round about the mirror direction, as the model's is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GlossShape {
    Round,
    MirrorCentred,
}

/// Fits the material's table to a paint's model: the view angles on two threads, once with the
/// gloss lobe round and once mirror-centred. The mirror-centred table is kept where it is nearer
/// the model at the selection geometries out of the plane of incidence without being further in
/// it (disjoint from the fidelity measurement's; `fidelity::selection_score`): the plane of
/// incidence, where instruments measure, is not given up for the rest of the hemisphere.
pub fn fit_table(p: &Effective) -> MaterialTable {
    let [round, mirror] = fit_tables(p);
    let ((ri, ro), (mi, mo)) = (super::fidelity::selection_score(p, &round), super::fidelity::selection_score(p, &mirror));
    if mo < ro && mi <= ri {
        mirror
    } else {
        round
    }
}

/// The table with the gloss lobe of the given shape.
pub fn fit_table_with(p: &Effective, shape: GlossShape) -> MaterialTable {
    let [round, mirror] = fit_tables(p);
    if shape == GlossShape::Round {
        round
    } else {
        mirror
    }
}

/// Both tables, round and mirror-centred, from one pass over the view angles (on two threads).
fn fit_tables(p: &Effective) -> [MaterialTable; 2] {
    let fits: Vec<[ViewFit; 2]> = std::thread::scope(|scope| {
        let half = TABLE_COLUMNS / 2;
        let other = scope.spawn(move || (half..TABLE_COLUMNS).map(|k| fit_view(p, column_cos(k))).collect::<Vec<_>>());
        let mut v: Vec<[ViewFit; 2]> = (0..half).map(|k| fit_view(p, column_cos(k))).collect();
        v.extend(other.join().unwrap_or_default());
        v
    });
    [0, 1].map(|i| {
        let f: Vec<&ViewFit> = fits.iter().map(|pair| &pair[i]).collect();
        MaterialTable {
            gloss: f.iter().map(|f| f.cols[0]).collect(),
            flake: f.iter().map(|f| f.cols[1]).collect(),
            broad: f.iter().map(|f| f.cols[2]).collect(),
            shade: f.iter().map(|f| f.cols[3]).collect(),
            alpha_gloss: f.iter().map(|f| cycles_alpha(f.gloss.0, f.gloss.1).0).collect(),
            alpha_flake: f.iter().map(|f| cycles_alpha(f.flake.0, f.flake.1).0).collect(),
            aniso_gloss: f.iter().map(|f| cycles_alpha(f.gloss.0, f.gloss.1).1).collect(),
            aniso_flake: f.iter().map(|f| cycles_alpha(f.flake.0, f.flake.1).1).collect(),
        }
    })
}

impl MaterialTable {
    /// The table as an RGBA float image, row-major from the bottom row (Blender's pixel order):
    /// rows [`ROW_NAMES`]: the gloss, flake, broad flake and shade colours, then the roughnesses
    /// (√α_g, √α_f, √α_broad) and the anisotropies (gloss, flake, broad); alpha 1.
    pub fn pixels(&self) -> Vec<f32> {
        let mut v = Vec::with_capacity(TABLE_COLUMNS * TABLE_ROWS * 4);
        for row in 0..TABLE_ROWS {
            for k in 0..TABLE_COLUMNS {
                let c = match row {
                    0 => self.gloss[k],
                    1 => self.flake[k],
                    2 => self.broad[k],
                    3 => self.shade[k],
                    4 => Rgb([self.alpha_gloss[k].sqrt(), self.alpha_flake[k].sqrt(), (self.alpha_flake[k] * BROAD).min(1.0).sqrt()]),
                    _ => Rgb([self.aniso_gloss[k], self.aniso_flake[k], self.aniso_flake[k]]),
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
        let x = wo[2].clamp(0.0, 1.0) * (TABLE_COLUMNS - 1) as f64;
        let k = (x.floor() as usize).min(TABLE_COLUMNS - 2);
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
        let lerp = |a: f64, b: f64| a * (1.0 - t) + b * t;
        let (ang, anf) = (lerp(self.aniso_gloss[k], self.aniso_gloss[k + 1]), lerp(self.aniso_flake[k], self.aniso_flake[k + 1]));
        g * beckmann_aniso(wi, wo, ag, ang) + f * beckmann_aniso(wi, wo, af, anf) + b * beckmann_aniso(wi, wo, ab, anf) + s * (1.0 / PI)
    }
}
