//! The per-view table: the closures' colours and roughnesses fitted to the model at each view
//! angle (the module notes of `material.rs`).

use super::closure::beckmann_aniso;
use super::view_fit::{fit_view, ViewFit};
use crate::model::Effective;
use crate::rgb::Rgb;
use std::f64::consts::PI;
use std::sync::atomic::{AtomicUsize, Ordering};

/// View angles of the table: cos ϑ = k/(TABLE_COLUMNS − 1), k = 0 … TABLE_COLUMNS − 1.
pub const TABLE_COLUMNS: usize = 32;
/// Rows of the table image: gloss colour, flake colour, broad flake colour, shade colour,
/// (gloss roughness, flake roughness, broad roughness) — roughness as Cycles takes it, √α —,
/// (gloss, flake, broad) anisotropy, Cycles' Anisotropy with the view as the tangent, the sharp
/// flake lobe's colour and its roughness √α (round; in all three channels).
pub const TABLE_ROWS: usize = 8;

/// What each row of the table image holds, bottom row first.
pub const ROW_NAMES: [&str; TABLE_ROWS] = ["gloss", "flake", "broad", "shade", "roughness", "anisotropy", "sharp", "sharp_roughness"];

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
    /// The broad flake lobe (roughness `alpha_broad`).
    pub broad: Vec<Rgb>,
    pub shade: Vec<Rgb>,
    /// Beckmann α of the gloss and flake lobes.
    /// Cycles' α (roughness²) and Anisotropy of the gloss lobe and of the flake lobes (the
    /// broad one has α `alpha_broad` and the flake lobe's anisotropy); the tangent is the view.
    pub alpha_gloss: Vec<f64>,
    pub alpha_flake: Vec<f64>,
    /// Cycles' α of the broad flake lobe (its anisotropy is the flake lobe's).
    pub alpha_broad: Vec<f64>,
    pub aniso_gloss: Vec<f64>,
    pub aniso_flake: Vec<f64>,
    /// The sharp flake lobe (round, roughness `alpha_sharp`) of a paint whose sharpest flake
    /// population neither other flake lobe reaches; nil colour otherwise.
    pub sharp: Vec<Rgb>,
    pub alpha_sharp: Vec<f64>,
}

/// The broad flake lobe's roughness relative to the flake lobe's for a paint of one flake
/// population: with it, the sum of two Beckmann lobes follows the refracted Gaussian's shape
/// seen from air (and its tails). A paint of several populations tries others (`view_fit`).
pub const BROAD: f64 = 2.2;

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

/// How the gloss lobe is shaped across the plane of the view: round in the half vector (a plain
/// Beckmann lobe) or stretched to be round about the mirror direction, as the model's is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GlossShape {
    Round,
    MirrorCentred,
}

/// Fits the material's table to a paint's model: each view angle's closures, the gloss lobe
/// round or mirror-centred and the rest of the fit as `view_fit` describes, whichever is nearer
/// the model at that view angle in ΔE00; the view angles on a thread per core.
pub fn fit_table(p: &Effective) -> MaterialTable {
    fit_columns(p, &[GlossShape::Round, GlossShape::MirrorCentred])
}

/// The table with the gloss lobe of the given shape at every view angle.
pub fn fit_table_with(p: &Effective, shape: GlossShape) -> MaterialTable {
    fit_columns(p, &[shape])
}

fn fit_columns(p: &Effective, shapes: &[GlossShape]) -> MaterialTable {
    // Each view angle is a fit of its own: the columns handed out one at a time to a thread per
    // core, so that grazing and steep views (which cost differently: how many probes lie above
    // the horizon) balance. Every column is fitted the same way on any thread: the same table.
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).clamp(1, TABLE_COLUMNS);
    let next = AtomicUsize::new(0);
    let work = || {
        let mut done = Vec::new();
        loop {
            let k = next.fetch_add(1, Ordering::Relaxed);
            if k >= TABLE_COLUMNS {
                return done;
            }
            done.push((k, fit_view(p, column_cos(k), shapes)));
        }
    };
    let mut fits: Vec<Option<ViewFit>> = vec![None; TABLE_COLUMNS];
    std::thread::scope(|scope| {
        let others: Vec<_> = (1..threads).map(|_| scope.spawn(work)).collect();
        let here = work();
        for (k, fit) in here.into_iter().chain(others.into_iter().flat_map(|t| t.join().expect("a thread of the table's fit"))) {
            fits[k] = Some(fit);
        }
    });
    let fits: Vec<ViewFit> = fits.into_iter().map(|f| f.expect("every view angle fitted")).collect();
    MaterialTable {
        gloss: fits.iter().map(|f| f.cols[0]).collect(),
        flake: fits.iter().map(|f| f.cols[1]).collect(),
        broad: fits.iter().map(|f| f.cols[2]).collect(),
        shade: fits.iter().map(|f| f.cols[3]).collect(),
        alpha_gloss: fits.iter().map(|f| cycles_alpha(f.gloss.0, f.gloss.1).0).collect(),
        alpha_flake: fits.iter().map(|f| cycles_alpha(f.flake.0, f.flake.1).0).collect(),
        alpha_broad: fits.iter().map(|f| (cycles_alpha(f.flake.0, f.flake.1).0 * f.broad).min(1.0)).collect(),
        aniso_gloss: fits.iter().map(|f| cycles_alpha(f.gloss.0, f.gloss.1).1).collect(),
        aniso_flake: fits.iter().map(|f| cycles_alpha(f.flake.0, f.flake.1).1).collect(),
        sharp: fits.iter().map(|f| f.cols[4]).collect(),
        alpha_sharp: sharp_roughness(&fits),
    }
}

/// The sharp flake lobe's α per column: where a column has none, the nearest column's that has
/// one (so that between the two Cycles' interpolation fades the lobe in at its own width), and
/// the flake lobe's where no column has one.
fn sharp_roughness(fits: &[ViewFit]) -> Vec<f64> {
    let with: Vec<usize> = (0..fits.len()).filter(|&k| fits[k].sharp > 0.0).collect();
    (0..fits.len())
        .map(|k| match with.iter().min_by_key(|&&j| j.abs_diff(k)) {
            Some(&j) => fits[j].sharp,
            None => cycles_alpha(fits[k].flake.0, fits[k].flake.1).0,
        })
        .collect()
}

impl MaterialTable {
    /// The table as an RGBA float image, row-major from the bottom row (Blender's pixel order):
    /// rows [`ROW_NAMES`]: the gloss, flake, broad flake and shade colours, then the roughnesses
    /// (√α_g, √α_f, √α_broad), the anisotropies (gloss, flake, broad), the sharp flake lobe's
    /// colour and its roughness √α_s; alpha 1.
    pub fn pixels(&self) -> Vec<f32> {
        let mut v = Vec::with_capacity(TABLE_COLUMNS * TABLE_ROWS * 4);
        for row in 0..TABLE_ROWS {
            for k in 0..TABLE_COLUMNS {
                let c = match row {
                    0 => self.gloss[k],
                    1 => self.flake[k],
                    2 => self.broad[k],
                    3 => self.shade[k],
                    4 => Rgb([self.alpha_gloss[k].sqrt(), self.alpha_flake[k].sqrt(), self.alpha_broad[k].sqrt()]),
                    5 => Rgb([self.aniso_gloss[k], self.aniso_flake[k], self.aniso_flake[k]]),
                    6 => self.sharp[k],
                    _ => Rgb([self.alpha_sharp[k].sqrt(); 3]),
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
        let (ag, af, ab) = (
            mixr(self.alpha_gloss[k], self.alpha_gloss[k + 1]),
            mixr(self.alpha_flake[k], self.alpha_flake[k + 1]),
            mixr(self.alpha_broad[k], self.alpha_broad[k + 1]),
        );
        let lerp = |a: f64, b: f64| a * (1.0 - t) + b * t;
        let (ang, anf) = (lerp(self.aniso_gloss[k], self.aniso_gloss[k + 1]), lerp(self.aniso_flake[k], self.aniso_flake[k + 1]));
        let v = g * beckmann_aniso(wi, wo, ag, ang)
            + f * beckmann_aniso(wi, wo, af, anf)
            + b * beckmann_aniso(wi, wo, ab, anf)
            + s * (1.0 / PI);
        let sh = mix(self.sharp[k], self.sharp[k + 1]);
        if sh == Rgb::ZERO {
            return v;
        }
        v + sh * beckmann_aniso(wi, wo, mixr(self.alpha_sharp[k], self.alpha_sharp[k + 1]), 0.0)
    }
}
