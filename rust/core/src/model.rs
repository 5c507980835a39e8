//! The forward model: the BRDF of a two-layer paint from its effective parameters
//! ([Ershov2004] Sect. 5, Eq. 1; [Ershov2001]).
//!
//! | paper | code | meaning |
//! |---|---|---|
//! | σ, ϑ | `cos_sigma`, `cos_theta` | polar angles of `wi` (light) and `wo` (viewer) |
//! | σ̄, ϑ̄ | `cos_sigma_in`, `cos_theta_in` | the same angles refracted into the binder (Eq. 2) |
//! | Θ | `cos_theta_spec` | angle between `wo` and the mirror direction of `wi` |
//! | β | `cos_beta` | polar angle of the flake normal mirroring the refracted light into the refracted view |
//! | η | `eta` | refractive index of the binder |
//! | w | `w` | gloss (highlight) width |
//! | δ | `delta` | flake disalignment; the user-facing spread is √δ in degrees |
//! | a_eff, R_eff | `a_eff`, `r_eff` | effective substrate albedo and flake reflectance (Eq. 3), RGB |
//! | r_η, t_η | `fresnel`, `t_eta` | Fresnel reflectance; t_η = (1 − r_η(σ))(1 − r_η(ϑ)) |
//!
//! `BRDF = gloss + glitter + shade`, per channel:
//! - gloss   = r_η(θd) · exp((cos Θ − 1)/w²) / (2π w²)
//! - glitter = t_η · R_eff / (4 η² cos σ̄ cos ϑ̄) · P(β),  P(β) = Σ_k s_k P(β; δ_k) (`flakes.rs`),
//!   each lobe P(β; δ) = exp((cos β − 1)/δ) / (2π δ Z(δ))
//! - shade   = t_η · a_eff / π
//!
//! Deviations from the printed Eq. 1, each named where it is made:
//! 1. shade carries 1/π (README "The model, and where it deviates from the paper"): with it the model conserves energy and Eq. 5 gives a
//!    substrate albedo a ≤ 1.
//! 2. the gloss Fresnel factor is evaluated at θd, the angle between `wi` and the half vector of
//!    `wi`, `wo`, instead of at σ. At the mirror direction (Θ = 0) θd = σ, so the peak is the
//!    printed one; off the peak the printed r_η(σ) is not reciprocal (swapping light and viewer
//!    changes it), θd is, and it is the Fresnel factor of the microfacet reflection the lobe models.
//! 3. P(β) is divided by Z(δ) = 1 − e^{−1/δ}, so that Eq. 13 holds exactly rather than to
//!    e^{−1/δ} (< 1e-6 for every realistic δ; it matters only for a fit exploring huge δ).
//! 4. P(β) is a mixture of exponential lobes (one per flake population), not one Gaussian: the
//!    paper treats P(β) as a general function (Sect. 6); its worked example's single δ cannot
//!    hold real metallics (README "The flake distribution").

use crate::error::{check_range, Result};
pub use crate::flakes::{lobe as flake_distribution, lobe_norm as flake_norm, FlakeShape, MAX_LOBES};
#[cfg(test)]
use crate::fresnel::fresnel;
use crate::real::Real;
use crate::rgb::Rgb;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use wide::f64x4;

/// The eight (nine, with w) numbers the BRDF depends on (paper Sect. 5, end).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Effective {
    /// Effective albedo of the substrate, as seen through the flake layer (Eq. 3).
    pub a_eff: Rgb,
    /// Effective bulk reflectance of all flakes (Eq. 3): < 1/2 for translucent flakes, < 1 for
    /// opaque ones (README "Opaque and translucent flakes").
    pub r_eff: Rgb,
    /// Flake disalignment δ, the mean of the populations' δ_k (rad²; the angular spread
    /// is √δ radians).
    pub delta: f64,
    /// The shape of P(β): the populations' relative spreads and shares (`flakes.rs`). Absent in
    /// `flakelab.paint/1` files, which hold one lobe.
    #[serde(default, skip_serializing_if = "FlakeShape::is_single")]
    pub flakes: FlakeShape,
    /// Refractive index of the binder.
    pub eta: f64,
    /// Gloss width w (radians; the lobe's angular spread is about w radians).
    pub w: f64,
}

/// Validity ranges of the effective parameters (physical, not manufacturing limits).
pub const ETA_RANGE: (f64, f64) = (1.0, 3.0);
pub const W_RANGE: (f64, f64) = (1e-4, 1.0);
pub const DELTA_RANGE: (f64, f64) = (1e-6, 2.0);

impl Effective {
    /// Validates every parameter: η in (1, 3], w in [1e-4, 1], δ in [1e-6, 2], a_eff ≥ 0 (and
    /// finite; its upper bound depends on R_eff and η, see `Composition`), 0 ≤ R_eff < 1.
    /// One flake lobe; [`Effective::with_populations`] gives several.
    pub fn new(a_eff: Rgb, r_eff: Rgb, delta: f64, eta: f64, w: f64) -> Result<Self> {
        check_range("eta", eta, ETA_RANGE.0, ETA_RANGE.1, true, false)?;
        check_range("w", w, W_RANGE.0, W_RANGE.1, false, false)?;
        check_range("delta", delta, DELTA_RANGE.0, DELTA_RANGE.1, false, false)?;
        for (c, name) in ["a_eff.r", "a_eff.g", "a_eff.b"].iter().enumerate() {
            check_range(name, a_eff[c], 0.0, 10.0, false, false)?;
        }
        for (c, name) in ["r_eff.r", "r_eff.g", "r_eff.b"].iter().enumerate() {
            check_range(name, r_eff[c], 0.0, 1.0, false, true)?;
        }
        Ok(Effective { a_eff, r_eff, delta, eta, w, flakes: FlakeShape::SINGLE })
    }

    /// Validates the parameters and a flake distribution of several populations, given as
    /// (δ_k, R_k,c): δ and R_eff follow (the mean spread and the total).
    pub fn with_populations(a_eff: Rgb, populations: &[(f64, Rgb)], eta: f64, w: f64) -> Result<Self> {
        let (flakes, delta, r_eff) = FlakeShape::from_populations(populations)?;
        let delta = if delta.is_finite() { delta } else { populations.first().map_or(1e-2, |p| p.0) };
        for (k, p) in populations.iter().enumerate() {
            check_range(&format!("flakes[{k}].delta"), p.0, DELTA_RANGE.0, DELTA_RANGE.1, false, false)?;
        }
        Ok(Effective { flakes, ..Effective::new(a_eff, r_eff, delta, eta, w)? })
    }

    /// The flake populations (δ_k, R_k,c), sharpest first.
    pub fn populations(&self) -> Vec<(f64, Rgb)> {
        self.flakes.populations(self.delta, self.r_eff)
    }

    /// The flake spread √δ in degrees, as the user sees it.
    pub fn glitter_spread_deg(&self) -> f64 {
        self.delta.sqrt().to_degrees()
    }
}

/// Everything about one (wi, wo) pair that depends on η but not on the other parameters.
/// The fit evaluates the model many times on fixed directions, so this is computed once per η.
/// Generic over [`Real`] so that the fit can evaluate four pairs at once.
#[derive(Debug, Clone, Copy, Default)]
pub struct Geometry<T = f64> {
    /// cos Θ, Θ the angle between `wo` and the mirror direction of `wi` (independent of η).
    pub cos_theta_spec: T,
    /// Fresnel factor of the gloss lobe, r_η(θd) (deviation 2).
    pub r_gloss: T,
    /// t_η = (1 − r_η(σ))(1 − r_η(ϑ)).
    pub t_eta: T,
    /// f = t_η / (4 η² cos σ̄ cos ϑ̄) (the paper's f of Eq. 6).
    pub f: T,
    /// cos β, β the polar angle of the flake normal between the refracted directions.
    pub cos_beta: T,
}

impl Geometry {
    /// `wi`, `wo`: unit vectors in the local frame (z = paint normal), both with z > 0.
    #[inline]
    pub fn new(wi: [f64; 3], wo: [f64; 3], eta: f64) -> Geometry {
        // The value part of `with_eta_derivative`, written out so the hot path of evaluation
        // computes no derivative.
        let cos_theta_spec = -wi[0] * wo[0] - wi[1] * wo[1] + wi[2] * wo[2];
        let cos_d = (0.5 * (1.0 + wi[0] * wo[0] + wi[1] * wo[1] + wi[2] * wo[2])).max(0.0).sqrt();
        let inv2 = 1.0 / (eta * eta);
        let (r_gloss, _) = fresnel_entering_value(cos_d, eta, inv2);
        let (r_s, cs_in) = fresnel_entering_value(wi[2], eta, inv2);
        let (r_t, ct_in) = fresnel_entering_value(wo[2], eta, inv2);
        let t_eta = (1.0 - r_s) * (1.0 - r_t);
        let (tx, ty) = (wi[0] + wo[0], wi[1] + wo[1]);
        let hz = cs_in + ct_in;
        let cos_beta = hz / ((tx * tx + ty * ty) * inv2 + hz * hz).sqrt();
        let f = t_eta * 0.25 * inv2 / (cs_in * ct_in);
        Geometry { cos_theta_spec, r_gloss, t_eta, f, cos_beta }
    }

    /// The geometry and its derivative with respect to η (the fit's Jacobian needs both; the
    /// compiler drops the derivative where only the value is used).
    #[inline]
    pub fn with_eta_derivative(wi: [f64; 3], wo: [f64; 3], eta: f64) -> (Geometry, Geometry) {
        let inv = Invariants::new(wi, wo);
        Geometry::from_invariants(&inv, eta)
    }
}

impl<T: Real> Geometry<T> {
    /// The geometry at η and its η-derivative from the η-independent quantities of a pair.
    #[inline(always)]
    pub fn from_invariants(inv: &Invariants<T>, eta: T) -> (Geometry<T>, Geometry<T>) {
        let Invariants { cos_sigma, cos_theta, cos_theta_spec, cos_d, t2 } = *inv;
        let one = T::splat(1.0);
        let two = T::splat(2.0);
        let inv = one / eta;
        let (r_gloss, _, d_r_gloss, _) = fresnel_entering(cos_d, eta, inv);
        // Refracted polar cosines (Eq. 2) come with the Fresnel factors.
        let (r_s, cs_in, d_r_s, d_cs) = fresnel_entering(cos_sigma, eta, inv);
        let (r_t, ct_in, d_r_t, d_ct) = fresnel_entering(cos_theta, eta, inv);
        let t_eta = (one - r_s) * (one - r_t);
        let d_t = -d_r_s * (one - r_t) - (one - r_s) * d_r_t;
        // Refracted directions: tangential part scaled by 1/η; β is the polar angle of their
        // half vector h = ((wi + wo)_xy / η, cos σ̄ + cos ϑ̄).
        let hz = cs_in + ct_in;
        let n2 = t2 * inv * inv + hz * hz;
        let inv_n = one / n2.sqrt();
        let cos_beta = hz * inv_n;
        let d_hz = d_cs + d_ct;
        let d_n2 = -two * t2 * inv * inv * inv + two * hz * d_hz;
        let d_cos_beta = d_hz * inv_n - T::splat(0.5) * hz * d_n2 * inv_n * inv_n * inv_n;
        let (inv_cs, inv_ct) = (one / cs_in, one / ct_in);
        let quarter = T::splat(0.25) * inv * inv * inv_cs * inv_ct;
        let f = quarter * t_eta;
        // d ln f/dη = d ln t/dη − 2/η − d ln cos σ̄/dη − d ln cos ϑ̄/dη, written without 1/t.
        let d_f = quarter * (d_t - t_eta * (two * inv + d_cs * inv_cs + d_ct * inv_ct));
        (
            Geometry { cos_theta_spec, r_gloss, t_eta, f, cos_beta },
            Geometry { cos_theta_spec: T::splat(0.0), r_gloss: d_r_gloss, t_eta: d_t, f: d_f, cos_beta: d_cos_beta },
        )
    }
}

/// Value part of [`fresnel_entering`]: (r, cos ϑ̄), `inv2` = 1/η².
#[inline]
fn fresnel_entering_value(c: f64, eta: f64, inv2: f64) -> (f64, f64) {
    let c = c.clamp(0.0, 1.0);
    let ct = (1.0 - (1.0 - c * c) * inv2).max(1e-300).sqrt();
    let u = eta * ct;
    let rs = (c - u) / (c + u);
    let rp = (eta * c - ct) / (eta * c + ct);
    (0.5 * (rs * rs + rp * rp), ct)
}

/// The parts of a (wi, wo) pair that do not depend on η.
#[derive(Debug, Clone, Copy, Default)]
pub struct Invariants<T = f64> {
    pub cos_sigma: T,
    pub cos_theta: T,
    /// cos Θ: `wo` against the mirror direction of `wi`.
    pub cos_theta_spec: T,
    /// cos θd = wi·h, h the half vector.
    pub cos_d: T,
    /// |(wi + wo)_xy|², the tangential part of the unnormalised half vector.
    pub t2: T,
}

impl Invariants {
    #[inline]
    pub fn new(wi: [f64; 3], wo: [f64; 3]) -> Invariants {
        let (tx, ty) = (wi[0] + wo[0], wi[1] + wo[1]);
        Invariants {
            cos_sigma: wi[2],
            cos_theta: wo[2],
            cos_theta_spec: -wi[0] * wo[0] - wi[1] * wo[1] + wi[2] * wo[2],
            cos_d: (0.5 * (1.0 + wi[0] * wo[0] + wi[1] * wo[1] + wi[2] * wo[2])).max(0.0).sqrt(),
            t2: tx * tx + ty * ty,
        }
    }
}

impl Invariants<f64x4> {
    /// A stand-in for an unused lane: normal incidence, mirror view (finite everywhere).
    pub const PADDING: Invariants = Invariants { cos_sigma: 1.0, cos_theta: 1.0, cos_theta_spec: 1.0, cos_d: 1.0, t2: 0.0 };

    /// Four pairs' invariants as one value of four lanes.
    pub fn pack(v: [Invariants; 4]) -> Invariants<f64x4> {
        let field = |f: fn(&Invariants) -> f64| f64x4::from(v.map(|x| f(&x)));
        Invariants {
            cos_sigma: field(|x| x.cos_sigma),
            cos_theta: field(|x| x.cos_theta),
            cos_theta_spec: field(|x| x.cos_theta_spec),
            cos_d: field(|x| x.cos_d),
            t2: field(|x| x.t2),
        }
    }
}

/// Fresnel reflectance of light entering the binder (η > 1, so no total reflection) at polar
/// cosine `c`, the refracted cosine, and the derivatives of both with respect to η. The same
/// value as [`fresnel`], sharing its square root with the refraction.
#[inline(always)]
pub(crate) fn fresnel_entering<T: Real>(c: T, eta: T, inv_eta: T) -> (T, T, T, T) {
    let one = T::splat(1.0);
    let two = T::splat(2.0);
    let c = c.clamp01();
    let s2 = one - c * c;
    let inv2 = inv_eta * inv_eta;
    let ct = (one - s2 * inv2).max(T::splat(1e-300)).sqrt();
    let inv_ct = one / ct;
    let u = eta * ct;
    let inv_ds = one / (c + u);
    let inv_dp = one / (eta * c + ct);
    let rs = (c - u) * inv_ds;
    let rp = (eta * c - ct) * inv_dp;
    let d_ct = s2 * inv2 * inv_eta * inv_ct;
    let d_u = ct + eta * d_ct;
    let d_rs = -two * c * d_u * inv_ds * inv_ds;
    let d_rp = two * c * (ct - eta * d_ct) * inv_dp * inv_dp;
    (T::splat(0.5) * (rs * rs + rp * rp), ct, rs * d_rs + rp * d_rp, d_ct)
}

/// The gloss lobe shape exp((cos Θ − 1)/w²) / (2π w²) (Eq. 1, first term, without r_η).
#[inline]
pub fn gloss_lobe(cos_theta_spec: f64, w: f64) -> f64 {
    let w2 = w * w;
    ((cos_theta_spec - 1.0) / w2).exp() / (2.0 * PI * w2)
}

/// The lobe shapes of one (w, δ) with their constants computed once, for evaluating many
/// directions: gloss_lobe and flake_distribution without a division or e^{−1/δ} per sample.
#[derive(Debug, Clone, Copy)]
pub struct Lobes {
    inv_w2: f64,
    gloss_scale: f64,
    inv_delta: f64,
    flake_scale: f64,
    /// Per population of a mixture: 1/δ_k, the lobe's normalisation and its shares.
    mixture: [(f64, f64, Rgb); MAX_LOBES],
    populations: usize,
}

impl Lobes {
    /// One gloss lobe of width w and one flake lobe of disalignment δ.
    pub fn new(w: f64, delta: f64) -> Lobes {
        Lobes::with_shape(w, delta, &FlakeShape::SINGLE)
    }

    /// The lobes of a paint: gloss of width w, flakes of mean disalignment δ and shape `shape`.
    pub fn with_shape(w: f64, delta: f64, shape: &FlakeShape) -> Lobes {
        let mut mixture = [(1.0, 0.0, Rgb::ZERO); MAX_LOBES];
        for (m, l) in mixture.iter_mut().zip(shape.lobes()) {
            let d = delta * l.scale;
            *m = (1.0 / d, 1.0 / (2.0 * PI * d * flake_norm(d)), l.share);
        }
        Lobes {
            inv_w2: 1.0 / (w * w),
            gloss_scale: 1.0 / (2.0 * PI * w * w),
            inv_delta: 1.0 / delta,
            flake_scale: 1.0 / (2.0 * PI * delta * flake_norm(delta)),
            mixture,
            populations: shape.len(),
        }
    }

    /// P_c(β) of the whole mixture, per channel (Eq. 13's normalisation per population).
    #[inline(always)]
    pub fn flake_rgb<T: Real>(&self, cos_beta: T) -> [T; 3] {
        let mut out = [T::splat(0.0); 3];
        for &(inv_d, scale, share) in &self.mixture[..self.populations] {
            let p = ((cos_beta - T::splat(1.0)) * T::splat(inv_d)).exp() * T::splat(scale);
            for c in 0..3 {
                out[c] = out[c] + p * T::splat(share[c]);
            }
        }
        out
    }
    /// Each population's lobe P(β; δ_k) without its shares (zero past the populations): the
    /// colourless basis of the glitter term, Σ_k R_k,c P(β; δ_k) = R_eff,c P_c(β) (Eq. 13 per
    /// population). Spectral paints weigh it with each population's spectrum (`spectral.rs`).
    #[inline]
    pub fn flake_each(&self, cos_beta: f64) -> [f64; MAX_LOBES] {
        let mut out = [0.0; MAX_LOBES];
        for (o, &(inv_d, scale, _)) in out.iter_mut().zip(&self.mixture[..self.populations]) {
            *o = ((cos_beta - 1.0) * inv_d).exp() * scale;
        }
        out
    }
    /// The number of flake populations.
    pub fn populations(&self) -> usize {
        self.populations
    }
    /// [`gloss_lobe`].
    #[inline(always)]
    pub fn gloss<T: Real>(&self, cos_theta_spec: T) -> T {
        ((cos_theta_spec - T::splat(1.0)) * T::splat(self.inv_w2)).exp() * T::splat(self.gloss_scale)
    }
    /// [`flake_distribution`] at the mean δ (one lobe; the fit's grid).
    #[inline(always)]
    pub fn flake<T: Real>(&self, cos_beta: T) -> T {
        ((cos_beta - T::splat(1.0)) * T::splat(self.inv_delta)).exp() * T::splat(self.flake_scale)
    }
}

/// The three terms of Eq. 1 at one pair of directions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Terms {
    pub gloss: f64,
    pub glitter: Rgb,
    pub shade: Rgb,
}

impl Terms {
    pub fn total(&self) -> Rgb {
        self.glitter + self.shade + Rgb::splat(self.gloss)
    }
}

impl Effective {
    /// The three terms at a precomputed geometry (which must have been made with `self.eta`).
    #[inline]
    pub fn terms_at(&self, g: &Geometry) -> Terms {
        self.terms_with(g, &self.lobes())
    }

    /// The lobe constants of this paint.
    pub fn lobes(&self) -> Lobes {
        Lobes::with_shape(self.w, self.delta, &self.flakes)
    }

    /// [`Effective::terms_at`] with the lobe constants of `self` precomputed.
    #[inline]
    pub fn terms_with(&self, g: &Geometry, lobes: &Lobes) -> Terms {
        let gloss = g.r_gloss * lobes.gloss(g.cos_theta_spec);
        let p = lobes.flake_rgb(g.cos_beta); // deviation 4: one lobe per flake population
        let s = g.t_eta / PI; // deviation 1: the 1/π of the shade term
        let glitter = Rgb([0, 1, 2].map(|c| self.r_eff[c] * g.f * p[c]));
        Terms { gloss, glitter, shade: self.a_eff * s }
    }

    /// BRDF (1/sr) at `wi` (towards the light) and `wo` (towards the viewer), local frame z = normal.
    /// Total: returns zero when either direction is at or below the horizon.
    pub fn eval(&self, wi: [f64; 3], wo: [f64; 3]) -> Rgb {
        if wi[2] <= 0.0 || wo[2] <= 0.0 {
            return Rgb::ZERO;
        }
        self.terms_at(&Geometry::new(wi, wo, self.eta)).total()
    }

    /// The terms separately (zero below the horizon).
    pub fn terms(&self, wi: [f64; 3], wo: [f64; 3]) -> Terms {
        if wi[2] <= 0.0 || wo[2] <= 0.0 {
            return Terms { gloss: 0.0, glitter: Rgb::ZERO, shade: Rgb::ZERO };
        }
        self.terms_at(&Geometry::new(wi, wo, self.eta))
    }

    /// Batch evaluation: `out[i] = eval(wi[i], wo[i])`.
    /// Four pairs at a time (`wide::f64x4`); pairs below the horizon give zero.
    pub fn eval_batch(&self, wi: &[[f64; 3]], wo: &[[f64; 3]], out: &mut [Rgb]) {
        let lobes = self.lobes();
        let n = wi.len().min(wo.len()).min(out.len());
        let eta = f64x4::splat(self.eta);
        let inv_pi = f64x4::splat(1.0 / PI);
        let whole = n / 4 * 4;
        for b in (0..whole).step_by(4) {
            let valid = [0, 1, 2, 3].map(|k| wi[b + k][2] > 0.0 && wo[b + k][2] > 0.0);
            let iv = [0, 1, 2, 3].map(|k| if valid[k] { Invariants::new(wi[b + k], wo[b + k]) } else { Invariants::PADDING });
            let (g, _) = Geometry::from_invariants(&Invariants::pack(iv), eta);
            let k = (g.r_gloss * lobes.gloss(g.cos_theta_spec)).to_array();
            let fp = lobes.flake_rgb(g.cos_beta).map(|p| (g.f * p).to_array());
            let sh = (g.t_eta * inv_pi).to_array();
            for l in 0..4 {
                out[b + l] =
                    if valid[l] { Rgb([0, 1, 2].map(|c| k[l] + self.r_eff[c] * fp[c][l] + self.a_eff[c] * sh[l])) } else { Rgb::ZERO };
            }
        }
        for ((a, b), o) in wi[whole..n].iter().zip(&wo[whole..n]).zip(out[whole..n].iter_mut()) {
            *o = if a[2] <= 0.0 || b[2] <= 0.0 { Rgb::ZERO } else { self.terms_with(&Geometry::new(*a, *b, self.eta), &lobes).total() };
        }
    }
}

#[cfg(test)]
mod tests;
