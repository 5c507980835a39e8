//! The flake orientation distribution P(β) as a measured shape ([Ershov2004] Sect. 5 and
//! Sect. 6, where P(β) is a general function; README "The flake distribution").
//!
//! Real metallics mix flake grades and orientations: a sharp population (≈ 1°–3°) over broad
//! ones (5°–10°). A paint's distribution is a non-negative mixture of K ≤ [`MAX_LOBES`]
//! exponential lobes, one per population,
//!
//!   P_c(β) = Σ_k s_k,c · P(β; δ·ρ_k),   P(β; δ) = exp((cos β − 1)/δ) / (2π δ Z(δ)),
//!
//! with per channel c the shares s_k,c ≥ 0, Σ_k s_k,c = 1 (so every channel's P_c is normalised
//! over the hemisphere, Eq. 13, and non-increasing in β, being a non-negative sum of
//! non-increasing lobes), relative spreads ρ_k > 0 in increasing order, and the paint's scale δ.
//! The shape is scale-free: Σ_k m_k ρ_k = 1 with m_k = (s_k,r + s_k,g + s_k,b)/3 the mean share,
//! so δ = Σ_k m_k δ_k is the mean disalignment of all flakes and √δ the glitter spread a
//! designer moves; moving it scales every population and keeps the shape. Shares that differ
//! between channels give each population its own colour (a pearl's narrow and broad flakes).
//! One lobe (ρ = 1, s = 1) is the paper's single Gaussian and every `flakelab.paint/1` file.

use crate::error::{Error, Result};
use crate::rgb::Rgb;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// The most populations a paint carries.
pub const MAX_LOBES: usize = 4;

/// How close to 1 the shares of a channel and the mean relative spread must sum in a file.
const NORM_TOL: f64 = 1e-9;

/// One flake population: its spread relative to the paint's δ and its share of the flake
/// reflectance per channel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FlakeLobe {
    /// ρ_k = δ_k / δ.
    pub scale: f64,
    /// s_k,c: this population's part of R_eff,c.
    pub share: Rgb,
}

/// The shape of P(β): up to [`MAX_LOBES`] populations, sharpest first (module notes). `Copy`,
/// so the effective parameters stay a plain value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlakeShape {
    lobes: [FlakeLobe; MAX_LOBES],
    len: usize,
}

impl Default for FlakeShape {
    fn default() -> Self {
        FlakeShape::SINGLE
    }
}

impl FlakeShape {
    /// The paper's one Gaussian lobe.
    pub const SINGLE: FlakeShape = FlakeShape { lobes: [FlakeLobe { scale: 1.0, share: Rgb([1.0; 3]) }; MAX_LOBES], len: 1 };

    /// A shape from populations given as (δ_k, reflectance R_k,c): returns the shape and the
    /// paint's δ and total R_eff,c = Σ_k R_k,c. Populations with no reflectance in any channel
    /// are dropped; a channel without any flake reflectance gets the mean shares of the others
    /// (its P_c is then multiplied by zero, and the shape stays normalised). Sorted sharpest
    /// first. Fails on a negative or non-finite value, or on more than [`MAX_LOBES`] populations.
    pub fn from_populations(pops: &[(f64, Rgb)]) -> Result<(FlakeShape, f64, Rgb)> {
        let mut pops: Vec<(f64, Rgb)> = pops.iter().copied().filter(|(_, r)| r.max_component() > 0.0).collect();
        for (k, (d, r)) in pops.iter().enumerate() {
            if !(d.is_finite() && *d > 0.0) {
                return Err(Error::param(&format!("flakes[{k}].delta"), *d, "must be a positive number"));
            }
            for c in 0..3 {
                if !(r[c].is_finite() && r[c] >= 0.0) {
                    return Err(Error::param(&format!("flakes[{k}].r_eff"), r[c], "must be a non-negative number"));
                }
            }
        }
        if pops.len() > MAX_LOBES {
            return Err(Error::param("flakes", pops.len() as f64, format!("at most {MAX_LOBES} flake populations")));
        }
        if pops.is_empty() {
            return Ok((FlakeShape::SINGLE, f64::NAN, Rgb::ZERO));
        }
        pops.sort_by(|a, b| a.0.total_cmp(&b.0));
        let total = pops.iter().fold(Rgb::ZERO, |s, p| s + p.1);
        let mut shares: Vec<Rgb> =
            pops.iter().map(|p| Rgb([0, 1, 2].map(|c| if total[c] > 0.0 { p.1[c] / total[c] } else { f64::NAN }))).collect();
        // A channel without flakes takes the mean share of the channels that have them.
        for s in shares.iter_mut() {
            let known: Vec<f64> = s.0.iter().copied().filter(|v| v.is_finite()).collect();
            let mean = known.iter().sum::<f64>() / known.len() as f64;
            *s = s.map(|v| if v.is_finite() { v } else { mean });
        }
        let mean_share = |s: &Rgb| (s[0] + s[1] + s[2]) / 3.0;
        let delta: f64 = pops.iter().zip(&shares).map(|(p, s)| mean_share(s) * p.0).sum();
        let mut shape = FlakeShape { lobes: FlakeShape::SINGLE.lobes, len: pops.len() };
        for (k, (p, s)) in pops.iter().zip(&shares).enumerate() {
            shape.lobes[k] = FlakeLobe { scale: p.0 / delta, share: *s };
        }
        Ok((shape, delta, total))
    }

    /// Checks a shape read from a file: 1 to [`MAX_LOBES`] lobes, relative spreads positive and
    /// increasing, shares non-negative, every channel's shares summing to 1, and the mean relative
    /// spread 1 (the shape is normalised, module notes). `what` names it in the error.
    pub fn new(lobes: &[FlakeLobe], what: &str) -> Result<FlakeShape> {
        if lobes.is_empty() || lobes.len() > MAX_LOBES {
            return Err(Error::param(what, lobes.len() as f64, format!("a flake distribution has 1 to {MAX_LOBES} lobes")));
        }
        for (k, l) in lobes.iter().enumerate() {
            if !(l.scale.is_finite() && l.scale > 0.0) {
                return Err(Error::param(&format!("{what}[{k}].scale"), l.scale, "a relative spread must be a positive number"));
            }
            if k > 0 && l.scale <= lobes[k - 1].scale {
                return Err(Error::param(&format!("{what}[{k}].scale"), l.scale, "lobes are listed sharpest first (increasing scale)"));
            }
            for c in 0..3 {
                if !(l.share[c].is_finite() && l.share[c] >= 0.0) {
                    return Err(Error::param(
                        &format!("{what}[{k}].share"),
                        l.share[c],
                        "a negative share would make P(β) negative or increasing somewhere; shares are ≥ 0",
                    ));
                }
            }
        }
        for c in 0..3 {
            let sum: f64 = lobes.iter().map(|l| l.share[c]).sum();
            if (sum - 1.0).abs() > NORM_TOL {
                return Err(Error::param(
                    &format!("{what}.share.{}", ["r", "g", "b"][c]),
                    sum,
                    "the shares of a channel must sum to 1 (P(β) normalised over the hemisphere, Eq. 13)",
                ));
            }
        }
        let mean: f64 = lobes.iter().map(|l| (l.share[0] + l.share[1] + l.share[2]) / 3.0 * l.scale).sum();
        if (mean - 1.0).abs() > NORM_TOL {
            return Err(Error::param(
                &format!("{what}.scale"),
                mean,
                "the mean relative spread Σ m_k ρ_k must be 1 (δ is the flakes' mean disalignment)",
            ));
        }
        let mut shape = FlakeShape { lobes: FlakeShape::SINGLE.lobes, len: lobes.len() };
        shape.lobes[..lobes.len()].copy_from_slice(lobes);
        Ok(shape)
    }

    pub fn lobes(&self) -> &[FlakeLobe] {
        &self.lobes[..self.len]
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn is_single(&self) -> bool {
        self.len == 1
    }

    /// The populations at scale δ: (δ_k, R_k,c = s_k,c R_eff,c).
    pub fn populations(&self, delta: f64, r_eff: Rgb) -> Vec<(f64, Rgb)> {
        self.lobes().iter().map(|l| (delta * l.scale, Rgb([0, 1, 2].map(|c| l.share[c] * r_eff[c])))).collect()
    }

    /// The mean share of the sharpest population (the `glitter_sharpness` attribute).
    pub fn sharpest_share(&self) -> f64 {
        let s = self.lobes[0].share;
        (s[0] + s[1] + s[2]) / 3.0
    }

    /// The same populations with the sharpest one's mean share set to `share` ∈ [0, 1]: its
    /// shares scaled alike in every channel, the others' scaled per channel to keep each channel's
    /// sum 1, and the relative spreads renormalised so that δ keeps its meaning. Colour and δ are
    /// untouched, so every other attribute stays.
    pub fn with_sharpest_share(&self, share: f64) -> FlakeShape {
        if self.len < 2 {
            return *self;
        }
        let share = share.clamp(0.0, 1.0);
        let mut out = *self;
        let s0 = self.lobes[0].share;
        let m0 = self.sharpest_share();
        // Less sharp: the sharpest population's shares scaled down alike; sharper: the others'
        // remainder scaled down alike. Either way the mean share is exactly `share`, each in [0, 1].
        let new0 = if share <= m0 {
            s0.map(|v| v * share / m0)
        } else if m0 < 1.0 {
            s0.map(|v| 1.0 - (1.0 - v) * (1.0 - share) / (1.0 - m0))
        } else {
            s0
        };
        for c in 0..3 {
            let rest_old = 1.0 - s0[c];
            let rest_new = 1.0 - new0[c];
            for k in 1..self.len {
                out.lobes[k].share[c] =
                    if rest_old > 0.0 { self.lobes[k].share[c] * rest_new / rest_old } else { rest_new / (self.len - 1) as f64 };
            }
            out.lobes[0].share[c] = new0[c];
        }
        out.renormalised()
    }

    /// The relative spreads divided by their mean (Σ m_k ρ_k = 1 again).
    fn renormalised(mut self) -> FlakeShape {
        let mean: f64 = self.lobes().iter().map(|l| (l.share[0] + l.share[1] + l.share[2]) / 3.0 * l.scale).sum();
        if mean > 0.0 {
            for l in self.lobes[..self.len].iter_mut() {
                l.scale /= mean;
            }
        }
        self
    }
}

/// Normalisation Z(δ) = 1 − e^{−1/δ} of one lobe over the hemisphere of flake normals (README
/// deviation 3).
#[inline]
pub fn lobe_norm(delta: f64) -> f64 {
    -(-1.0 / delta).exp_m1()
}

/// One lobe P(β; δ) = exp((cos β − 1)/δ) / (2π δ Z(δ)), normalised per Eq. 13:
/// 2π ∫₀^{π/2} P(β) sin β dβ = 1.
#[inline]
pub fn lobe(cos_beta: f64, delta: f64) -> f64 {
    ((cos_beta - 1.0) / delta).exp() / (2.0 * PI * delta * lobe_norm(delta))
}

/// The whole distribution per channel, P_c(β) = Σ_k s_k,c P(β; δ ρ_k).
pub fn distribution(shape: &FlakeShape, delta: f64, cos_beta: f64) -> Rgb {
    shape.lobes().iter().fold(Rgb::ZERO, |acc, l| acc + l.share * lobe(cos_beta, delta * l.scale))
}

impl Serialize for FlakeShape {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        self.lobes().serialize(s)
    }
}

impl<'de> Deserialize<'de> for FlakeShape {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let lobes = Vec::<FlakeLobe>::deserialize(d)?;
        FlakeShape::new(&lobes, "effective.flakes").map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fresnel::gauss_legendre;
    use std::f64::consts::FRAC_PI_2;

    fn hemisphere_integral(p: impl Fn(f64) -> f64, narrowest: f64) -> f64 {
        let f = |b: f64| 2.0 * PI * p(b.cos()) * b.sin();
        // Resolve the narrowest lobe finely, the rest coarsely.
        let split = (8.0 * narrowest.sqrt()).min(FRAC_PI_2);
        gauss_legendre(f, 0.0, split, 64) + gauss_legendre(f, split, FRAC_PI_2, 64)
    }

    #[test]
    fn every_channel_of_a_mixture_is_normalised_eq13() {
        let deg2 = |d: f64| d.to_radians().powi(2);
        let (shape, delta, total) = FlakeShape::from_populations(&[
            (deg2(7.0), Rgb([0.2, 0.1, 0.05])),
            (deg2(1.5), Rgb([0.1, 0.3, 0.0])),
            (deg2(15.0), Rgb([0.05, 0.05, 0.2])),
        ])
        .unwrap();
        assert_eq!(shape.len(), 3, "populations of the mixture");
        // f64 rounding of 0.1 + 0.3 + 0.05 (measured: equal).
        assert!((total[1] - 0.45).abs() < 1e-15, "green total {}", total[1]);
        // Sorted sharpest first.
        assert!(
            shape.lobes()[0].scale < shape.lobes()[1].scale && shape.lobes()[1].scale < shape.lobes()[2].scale,
            "lobes not sharpest first"
        );
        for c in 0..3 {
            // 64 panels of 16 Gauss–Legendre nodes on each of two smooth pieces: measured 1.1e-15.
            let z = hemisphere_integral(|cb| distribution(&shape, delta, cb)[c], deg2(1.5));
            assert!((z - 1.0).abs() < 1e-12, "∫P(β) dω of the mixture, channel {c}: {z}");
        }
        // And the shape passes the file check (normalised scale and shares).
        FlakeShape::new(shape.lobes(), "test").unwrap();
    }

    #[test]
    fn a_single_lobe_is_normalised_over_the_spreads_of_real_paints() {
        for spread_deg in [0.5_f64, 1.0, 3.0, 8.0, 15.0, 40.0] {
            let delta = spread_deg.to_radians().powi(2);
            // The quadrature above: measured ≤ 3.4e-14 (at 40°), so 1e-12.
            let z = hemisphere_integral(|cb| lobe(cb, delta), delta);
            assert!((z - 1.0).abs() < 1e-12, "∫P(β) dω of one lobe at spread {spread_deg}°: {z}");
        }
    }

    #[test]
    fn mixtures_do_not_increase_in_beta() {
        let deg2 = |d: f64| d.to_radians().powi(2);
        let (shape, delta, _) = FlakeShape::from_populations(&[(deg2(2.0), Rgb::splat(0.3)), (deg2(9.0), Rgb::splat(0.4))]).unwrap();
        let mut last = f64::INFINITY;
        for i in 0..=900 {
            let b = (i as f64 * 0.1).to_radians();
            let p = distribution(&shape, delta, b.cos())[0];
            assert!(p <= last && p >= 0.0, "β {b}: {p} after {last}");
            last = p;
        }
    }

    #[test]
    fn bad_shapes_are_named() {
        let l = |scale: f64, s: f64| FlakeLobe { scale, share: Rgb::splat(s) };
        let neg =
            FlakeShape::new(&[FlakeLobe { scale: 0.5, share: Rgb::splat(1.2) }, FlakeLobe { scale: 3.0, share: Rgb::splat(-0.2) }], "f");
        assert!(neg.unwrap_err().to_string().contains("negative"));
        let unnormalised = FlakeShape::new(&[l(1.0, 0.7)], "f").unwrap_err().to_string();
        assert!(unnormalised.contains("sum to 1"), "{unnormalised}");
        let scale = FlakeShape::new(&[l(2.0, 1.0)], "f").unwrap_err().to_string();
        assert!(scale.contains("mean relative spread"), "{scale}");
        let order = FlakeShape::new(&[l(1.5, 0.5), l(0.5, 0.5)], "f").unwrap_err().to_string();
        assert!(order.contains("sharpest first"), "{order}");
        assert!(FlakeShape::new(&[], "f").is_err());
    }

    #[test]
    fn a_sharpness_move_keeps_colour_spread_and_normalisation() {
        let deg2 = |d: f64| d.to_radians().powi(2);
        let (shape, _, _) = FlakeShape::from_populations(&[(deg2(2.0), Rgb([0.3, 0.2, 0.1])), (deg2(9.0), Rgb([0.1, 0.2, 0.3]))]).unwrap();
        let moved = shape.with_sharpest_share(0.6);
        // 1e-12 here and below: f64 rounding of a rescaling (measured: equal).
        assert!((moved.sharpest_share() - 0.6).abs() < 1e-12, "sharpest share after the move: {}", moved.sharpest_share());
        FlakeShape::new(moved.lobes(), "moved").unwrap();
        // The spreads keep their ratio (only the shares and the common scale change).
        let ratio = |s: &FlakeShape| s.lobes()[1].scale / s.lobes()[0].scale;
        assert!((ratio(&moved) - ratio(&shape)).abs() < 1e-12, "ratio of the spreads {} → {}", ratio(&shape), ratio(&moved));
    }
}
