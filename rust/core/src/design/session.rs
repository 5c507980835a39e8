//! A design session: attribute moves clamped at the limits, each keeping every other attribute,
//! and the feasible range of each attribute now.

use super::attributes::{attributes, flake_area_of, shade_factor, Attribute, Attribute::*, Attributes};
use super::limits::{check, check_spreads, violations, Binding, A, CH, D, ETA, H, LIMITS, R, S, W};
use super::{UM2_PER_MM2, UM3_PER_MM3};
use crate::composition::{layer, substrate_albedo, Composition, FlakeKind};
use crate::error::{Error, Result};
use crate::flakes::FlakeShape;
use crate::fresnel::average_fresnel_internal;
use crate::rgb::{hsl_to_rgb, Rgb};
use serde::Serialize;

/// What stays fixed while attributes change: η, the flakes' kind and the shape of their
/// distribution (up to the sharpness), and the layer thickness to prefer.
#[derive(Debug, Clone, Copy)]
struct Frame {
    eta: f64,
    kind: FlakeKind,
    flakes: FlakeShape,
    /// F(η) of Eq. 3, computed once.
    f: f64,
    shade_factor: f64,
    thickness: f64,
}

impl Frame {
    fn of(c: &Composition) -> Frame {
        Frame {
            eta: c.eta,
            kind: c.flake_kind,
            flakes: c.flakes,
            f: average_fresnel_internal(c.eta),
            shade_factor: shade_factor(c.eta),
            thickness: c.thickness,
        }
    }
}

/// Attributes → composition (the inverse of [`attributes`]) for the binder η and preferred
/// thickness of `frame`; fails with the first limit the composition would cross.
fn composition_of(x: &Attributes, frame: &Frame) -> std::result::Result<Composition, Binding> {
    let eta = frame.eta;
    let w = x.get(GlossSpread).to_radians();
    let delta = x.get(GlitterSpread).to_radians().powi(2);
    check("eta", None, ETA, eta)?;
    check("w", None, W, w)?;
    let sharpness = x.get(GlitterSharpness);
    let flakes = if frame.flakes.is_single() {
        if (sharpness - 1.0).abs() > 1e-12 {
            // One population: all flakes are the sharpest ones.
            return Err(Binding { parameter: "flakes (one population)".into(), side: "lower", limit: 1.0, needed: sharpness });
        }
        frame.flakes
    } else {
        frame.flakes.with_sharpest_share(sharpness)
    };
    check_spreads(delta, &flakes)?;
    let a_eff = hsl_to_rgb([x.get(ShadeHue), x.get(ShadeSaturation), x.get(ShadeLightness)]) * (1.0 / frame.shade_factor);
    let g = hsl_to_rgb([x.get(GlitterHue), x.get(GlitterSaturation), x.get(GlitterIntensity)]);
    for c in 0..3 {
        if g[c] >= 1.0 {
            return Err(Binding {
                parameter: format!("flake_reflectance.{}", CH[c]),
                side: "upper",
                limit: LIMITS[R].hi,
                needed: f64::INFINITY,
            });
        }
    }
    let area = flake_area_of(x.get(SparkleSize));
    check("flake_area", None, S, area)?;
    // Visible flakes N = (1 − e^{−c})/⟨S⟩ → coverage c = D⟨S⟩h = −ln(1 − N⟨S⟩).
    let n_s = x.get(SparkleDensity) / UM2_PER_MM2 * area;
    if n_s >= 1.0 {
        return Err(Binding { parameter: "flake_density".into(), side: "upper", limit: LIMITS[D].hi, needed: f64::INFINITY });
    }
    let coverage = -(-n_s).ln_1p();
    // D·h in mm⁻³·µm; keep h unless the density limit needs a thicker layer.
    let dh = coverage * UM3_PER_MM3 / area;
    let thickness = frame.thickness.max(dh / LIMITS[D].hi).clamp(LIMITS[H].lo, LIMITS[H].hi);
    let density = dh / thickness;
    check("flake_density", None, D, density)?;
    let mut r = Rgb::ZERO;
    let mut a = Rgb::ZERO;
    let eta2 = eta * eta;
    for c in 0..3 {
        let gc = g[c].max(0.0);
        r[c] = match frame.kind {
            // τh = D⟨S⟩hr = −½ ln(1 − g) (Eq. 5, with g = 2 R_eff).
            FlakeKind::Translucent => {
                if gc == 0.0 {
                    0.0
                } else {
                    -0.5 * (-gc).ln_1p() / coverage
                }
            }
            // g = R_eff = r (1 − e^{−D⟨S⟩h}) = r N⟨S⟩: the covered fraction is the visible flakes'.
            FlakeKind::Opaque => {
                if gc == 0.0 {
                    0.0
                } else {
                    gc / n_s
                }
            }
        };
        check("flake_reflectance", Some(c), R, r[c])?;
        a[c] = substrate_albedo(a_eff[c], &layer(frame.kind, r[c], coverage), eta2, frame.f); // Eq. 5
        check("substrate_albedo", Some(c), A, a[c])?;
    }
    let clamp01 = |v: Rgb| v.map(|x| x.clamp(0.0, 1.0));
    Ok(Composition {
        eta,
        w,
        delta,
        flakes,
        flake_kind: frame.kind,
        substrate_albedo: clamp01(a),
        flake_reflectance: clamp01(r),
        flake_density: density,
        flake_area: area,
        thickness,
    })
}

/// The values an attribute can take now, with the others held, and what stops it at each end.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Range {
    pub lo: f64,
    pub hi: f64,
    /// The limit at the lower end (`None`: the attribute's own domain ends there).
    pub lo_binding: Option<Binding>,
    pub hi_binding: Option<Binding>,
}

/// Bisection steps for a range end: (domain width) · 2⁻⁴² is below 1e-10 of any domain here.
const BISECTIONS: usize = 42;

/// Largest step from `from` (feasible) towards `to` that stays feasible, with the binding limit.
fn reach(x: &Attributes, a: Attribute, from: f64, to: f64, frame: &Frame) -> (f64, Option<Binding>, Composition) {
    let mut y = *x;
    y.set(a, to);
    let first = composition_of(&y, frame);
    let mut binding = match first {
        Ok(c) if !matches!(a, ShadeHue | GlitterHue) => return (to, None, c),
        Ok(_) => None,
        Err(b) => Some(b),
    };
    let (mut ok, mut bad) = (from, to);
    y.set(a, from);
    let mut best = composition_of(&y, frame).expect("reach starts from a feasible paint");
    if matches!(a, ShadeHue | GlitterHue) {
        // The feasible hues need not be one interval. Within one 60° sextant of the hexcone
        // every channel is linear in the hue, and each limit bounds one channel from one side
        // (a and r are monotone in it), so there the feasible hues are an interval: walk the
        // path sextant by sextant to the first one whose end is infeasible, and bisect in it.
        let dir = if to > from { 1.0 } else { -1.0 };
        let mut seg_start = from;
        let mut found = false;
        while (to - seg_start) * dir > 0.0 {
            let next_edge = if dir > 0.0 { (seg_start / 60.0).floor() * 60.0 + 60.0 } else { (seg_start / 60.0).ceil() * 60.0 - 60.0 };
            let seg_end = if (next_edge - to) * dir > 0.0 { to } else { next_edge };
            y.set(a, seg_end);
            match composition_of(&y, frame) {
                Ok(c) => {
                    ok = seg_end;
                    best = c;
                    seg_start = seg_end;
                }
                Err(b) => {
                    bad = seg_end;
                    binding = Some(b);
                    found = true;
                    break;
                }
            }
        }
        if !found {
            return (to, None, best);
        }
    }
    let mut binding = binding.expect("an infeasible end");
    for _ in 0..BISECTIONS {
        let mid = 0.5 * (ok + bad);
        y.set(a, mid);
        match composition_of(&y, frame) {
            Ok(c) => {
                ok = mid;
                best = c;
            }
            Err(b) => {
                bad = mid;
                binding = b;
            }
        }
    }
    (ok, Some(binding), best)
}

/// A design session's view of one paint: its composition (inside the limits) and attributes.
#[derive(Debug, Clone, Copy)]
pub struct Design {
    composition: Composition,
    attributes: Attributes,
    frame: Frame,
}

/// The outcome of one attribute move.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Move {
    pub attribute: &'static str,
    pub requested: f64,
    pub before: f64,
    pub after: f64,
    /// The limit that stopped the move short of `requested` (`None`: it got there).
    pub binding: Option<Binding>,
    /// The attribute's feasible range after the move, the others held.
    pub range: Range,
}

impl Design {
    /// Starts a design from a composition inside the limits; fails naming the first crossed
    /// limit otherwise (use [`project`](super::project) first to start from the nearest feasible paint).
    pub fn new(c: Composition) -> Result<Design> {
        if let Some(b) = violations(&c).into_iter().next() {
            return Err(Error::param(
                &b.parameter,
                b.needed,
                format!("outside the manufacturing limits ({} limit {}); project the paint first", b.side, b.limit),
            ));
        }
        Ok(Design { composition: c, attributes: attributes(&c), frame: Frame::of(&c) })
    }

    pub fn composition(&self) -> &Composition {
        &self.composition
    }
    pub fn attributes(&self) -> &Attributes {
        &self.attributes
    }

    /// The feasible range of `a` now, the other attributes held.
    pub fn range(&self, a: Attribute) -> Range {
        let (dlo, dhi) = a.domain(&self.attributes);
        let cur = self.attributes.get(a);
        let (lo, lo_binding, _) = reach(&self.attributes, a, cur, dlo, &self.frame);
        let (hi, hi_binding, _) = reach(&self.attributes, a, cur, dhi, &self.frame);
        Range { lo, hi, lo_binding, hi_binding }
    }

    /// Sets one attribute, keeping the others; clamps to the nearest feasible value.
    /// A value outside the attribute's domain (a saturation of 1.5, a negative spread) or not
    /// finite is an error, and the design is left as it was.
    pub fn set(&mut self, a: Attribute, value: f64) -> Result<Move> {
        let (dlo, dhi) = a.domain(&self.attributes);
        if !value.is_finite() || value < dlo || value > dhi {
            return Err(Error::param(a.name(), value, format!("must lie in [{dlo}, {dhi}] {}", a.unit())));
        }
        let before = self.attributes.get(a);
        let (after, binding, comp) = reach(&self.attributes, a, before, value, &self.frame);
        let mut attrs = self.attributes;
        attrs.set(a, after);
        // Keep the attribute values as the designer holds them (a hue survives a grey), the
        // composition as the limits allow, and the thickness the layer now has.
        self.composition = comp;
        self.attributes = attrs;
        self.frame.thickness = comp.thickness;
        Ok(Move { attribute: a.name(), requested: value, before, after, binding, range: self.range(a) })
    }
}

impl Design {
    /// The feasible range of every attribute now, in the order of [`Attribute::ALL`].
    pub fn ranges(&self) -> Vec<(&'static str, Range)> {
        Attribute::ALL.iter().map(|&a| (a.name(), self.range(a))).collect()
    }

    /// Sets several attributes at once (an HSL triple): in one step where the target is
    /// feasible, else one after the other, each clamped as [`Design::set`] does.
    pub fn set_many(&mut self, targets: &[(Attribute, f64)]) -> Result<Vec<Move>> {
        let mut y = self.attributes;
        for &(a, v) in targets {
            let (lo, hi) = a.domain(&y);
            if !v.is_finite() || v < lo || v > hi {
                return Err(Error::param(a.name(), v, format!("must lie in [{lo}, {hi}] {}", a.unit())));
            }
            y.set(a, v);
        }
        if let Ok(c) = composition_of(&y, &self.frame) {
            let before = self.attributes;
            self.composition = c;
            self.attributes = y;
            self.frame.thickness = c.thickness;
            return Ok(targets
                .iter()
                .map(|&(a, v)| Move {
                    attribute: a.name(),
                    requested: v,
                    before: before.get(a),
                    after: v,
                    binding: None,
                    range: self.range(a),
                })
                .collect());
        }
        let mut trial = *self;
        let moves = targets.iter().map(|&(a, v)| trial.set(a, v)).collect::<Result<Vec<_>>>()?;
        *self = trial;
        Ok(moves)
    }
}

#[cfg(test)]
mod tests {
    use super::super::limits::project;
    use super::*;
    use std::f64::consts::PI;

    fn metallic() -> Composition {
        Composition::new(1.5, 0.02, 0.01, Rgb([0.5, 0.1, 0.05]), Rgb([0.8, 0.7, 0.6]), 1.0e5, 201.0, 15.0).unwrap()
    }

    #[test]
    fn attributes_round_trip_through_the_composition() {
        let c = metallic();
        let x = attributes(&c);
        let back = composition_of(&x, &Frame::of(&c)).unwrap();
        for k in 0..3 {
            assert!((back.substrate_albedo[k] - c.substrate_albedo[k]).abs() < 1e-12);
            assert!((back.flake_reflectance[k] - c.flake_reflectance[k]).abs() < 1e-12);
        }
        assert!((back.flake_density / c.flake_density - 1.0).abs() < 1e-12);
        assert!((back.flake_area / c.flake_area - 1.0).abs() < 1e-12);
        assert!((back.w - c.w).abs() < 1e-15 && (back.delta - c.delta).abs() < 1e-15);
    }

    #[test]
    fn sparkle_density_closed_form() {
        // 1e5 flakes/mm³ of 201 µm² in 15 µm: coverage 0.3015, N = (1 − e^{−0.3015})/201 µm⁻².
        let x = attributes(&metallic());
        let want = (1.0 - (-0.3015f64).exp()) / 201.0 * 1e6;
        assert!((x.get(SparkleDensity) - want).abs() < 1e-9 * want);
        assert!((x.get(SparkleSize) - 2.0 * (201.0 / PI).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn raising_glitter_intensity_raises_the_substrate_albedo() {
        let mut d = Design::new(metallic()).unwrap();
        let a0 = d.composition().substrate_albedo;
        let m = d.set(GlitterIntensity, d.attributes().get(GlitterIntensity) * 1.1).unwrap();
        assert!(m.binding.is_none(), "{m:?}");
        for k in 0..3 {
            assert!(d.composition().substrate_albedo[k] > a0[k]);
        }
        let before = attributes(&metallic());
        let after = attributes(d.composition());
        for at in Attribute::ALL {
            if at != GlitterIntensity {
                assert!((after.get(at) - before.get(at)).abs() <= 1e-9 * (1.0 + before.get(at).abs()), "{at:?}");
            }
        }
    }

    #[test]
    fn a_move_past_a_limit_is_clamped_and_names_it() {
        let mut d = Design::new(metallic()).unwrap();
        let m = d.set(ShadeLightness, 0.99).unwrap();
        let b = m.binding.expect("a shade that light needs a > 0.95");
        assert!(b.parameter.starts_with("substrate_albedo"), "{b:?}");
        assert!((m.after - m.range.hi).abs() < 1e-9 && m.after < 0.99);
        let c = d.composition();
        assert!(violations(c).is_empty());
        assert!((c.substrate_albedo.max_component() - 0.95).abs() < 1e-9, "{c:?}");
    }

    #[test]
    fn out_of_domain_values_are_errors_and_change_nothing() {
        let mut d = Design::new(metallic()).unwrap();
        let before = *d.attributes();
        assert!(d.set(ShadeSaturation, 1.5).is_err());
        assert!(d.set(GlitterSpread, -1.0).is_err());
        assert!(d.set(GlossSpread, f64::NAN).is_err());
        assert_eq!(*d.attributes(), before);
    }

    #[test]
    fn a_paint_outside_the_limits_is_refused_then_projected() {
        let c = Composition { eta: 1.24, ..metallic() };
        assert!(Design::new(c).is_err());
        let (p, v) = project(&c);
        assert_eq!(v.len(), 1);
        assert_eq!(v[0].parameter, "eta");
        assert_eq!(p.eta, 1.40);
        assert!(Design::new(p).is_ok());
    }
}
