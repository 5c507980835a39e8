//! Appearance design: a property test over random feasible paints
//! and random single-attribute moves, and each attribute moving the BRDF the way its name says.

use flakelab_core::composition::FlakeKind;
use flakelab_core::design::{attributes, project, violations, Attribute, Design, LIMITS};
use flakelab_core::flakes::FlakeShape;
use flakelab_core::geometry::specular_centred;
use flakelab_core::synth::SplitMix64;
use flakelab_core::{Composition, Rgb};

fn limit(name: &str) -> (f64, f64) {
    let l = LIMITS.iter().find(|l| l.parameter == name).unwrap();
    (l.lo, l.hi)
}

fn log_uniform(rng: &mut SplitMix64, lo: f64, hi: f64) -> f64 {
    (rng.range(lo.ln(), hi.ln())).exp()
}

/// A random paint inside every limit (the limits are a box in composition space).
fn random_paint(rng: &mut SplitMix64) -> Composition {
    let u = |rng: &mut SplitMix64, n: &str| {
        let (lo, hi) = limit(n);
        rng.range(lo, hi)
    };
    let (dlo, dhi) = limit("delta");
    let (wlo, whi) = limit("w");
    let a = Rgb([u(rng, "substrate_albedo"), u(rng, "substrate_albedo"), u(rng, "substrate_albedo")]);
    let r = Rgb([u(rng, "flake_reflectance"), u(rng, "flake_reflectance"), u(rng, "flake_reflectance")]);
    let (slo, shi) = limit("flake_area");
    let (area, thickness) = (log_uniform(rng, slo, shi), u(rng, "thickness"));
    // Flake coverage D⟨S⟩h from 0.01 to 4 layers: beyond, the substrate is hidden (a_eff ∝
    // e^{−2τh} < 1e-3) and its colour is not a design attribute any more.
    let coverage = log_uniform(rng, 0.01, 4.0);
    let density = (coverage * 1e9 / (area * thickness)).min(limit("flake_density").1);
    let c =
        Composition::new(u(rng, "eta"), log_uniform(rng, wlo, whi), log_uniform(rng, dlo, dhi), a, r, density, area, thickness).unwrap();
    // A third of the paints with opaque flakes; half with two or three flake populations, each
    // spread inside the limit, each with its own colour.
    let flake_kind = if rng.next_u64().is_multiple_of(3) { FlakeKind::Opaque } else { FlakeKind::Translucent };
    let populations = 1 + (rng.next_u64() % 2) as usize * (1 + (rng.next_u64() % 2) as usize);
    if populations == 1 {
        return Composition { flake_kind, ..c };
    }
    let pops: Vec<(f64, Rgb)> = (0..populations)
        .map(|_| (log_uniform(rng, dlo * 1.5, dhi / 1.5), Rgb([rng.range(0.05, 1.0), rng.range(0.05, 1.0), rng.range(0.05, 1.0)])))
        .collect();
    let (flakes, delta, _) = FlakeShape::from_populations(&pops).unwrap();
    Composition { flake_kind, flakes, delta, ..c }
}

/// A target for `a`: anywhere in what it can take, so that many moves hit a limit.
fn random_target(rng: &mut SplitMix64, a: Attribute, x: &flakelab_core::design::Attributes) -> f64 {
    match a {
        Attribute::ShadeHue | Attribute::GlitterHue => rng.range(0.0, 360.0),
        Attribute::ShadeSaturation | Attribute::GlitterSaturation => rng.range(0.02, 1.0),
        Attribute::ShadeLightness | Attribute::GlitterIntensity => rng.range(0.02, 0.98),
        Attribute::GlossSpread | Attribute::GlitterSpread => log_uniform(rng, 0.05, 40.0),
        Attribute::SparkleDensity => {
            // Below the physical end: no more flakes seen than tile the surface.
            let tile = 1e6 / (0.25 * std::f64::consts::PI * x.get(Attribute::SparkleSize).powi(2));
            (x.get(a) * log_uniform(rng, 0.1, 10.0)).min(0.999 * tile)
        }
        Attribute::SparkleSize => log_uniform(rng, 2.0, 100.0),
        Attribute::GlitterSharpness => rng.range(0.0, 1.0),
    }
}

/// `x` and `y` agree to `rel` relative to the larger, with a floor of 1e-3 (attributes near 0).
fn close(x: f64, y: f64, rel: f64) -> bool {
    (x - y).abs() <= rel * x.abs().max(y.abs()).max(1e-3)
}

#[test]
fn property_single_attribute_moves_keep_the_others_and_the_limits() {
    let mut rng = SplitMix64(0x5eed_d351_9000);
    let (mut moves, mut clamped) = (0, 0);
    for _paint in 0..300 {
        let mut d = Design::new(random_paint(&mut rng)).unwrap();
        for _step in 0..12 {
            let a = Attribute::ALL[(rng.next_u64() % Attribute::ALL.len() as u64) as usize];
            let before = attributes(d.composition());
            let target = random_target(&mut rng, a, &before);
            let m = d.set(a, target).unwrap();
            moves += 1;
            let c = *d.composition();
            assert!(violations(&c).is_empty(), "move {a:?} → {target} left the limits: {:?}", violations(&c));
            let after = attributes(&c);
            // The moved attribute: round trip attribute → composition → attribute through closed
            // forms in f64 (HSL, logarithms, exponentials); measured ≤ 1.0e-12 over the 3 600 moves.
            assert!(close(after.get(a), m.after, 1e-9), "{a:?} round trip: asked {}, paint has {}", m.after, after.get(a));
            match &m.binding {
                // Not clamped: the move is the target itself (measured: equal).
                None => assert!(close(m.after, target, 1e-12), "{a:?} not clamped but moved to {} ≠ {target}", m.after),
                Some(b) => {
                    clamped += 1;
                    // Clamped to the end of the feasible range, on the side of the target. The move
                    // and the range are found by bisections of 42 steps (2⁻⁴² of the domain);
                    // measured ≤ 1.5e-11 apart.
                    let end = if target > m.before { m.range.hi } else { m.range.lo };
                    assert!(close(m.after, end, 1e-6), "{a:?}: clamped at {} but the range ends at {end}", m.after);
                    assert!(!b.parameter.is_empty(), "{a:?}: the binding limit has no name");
                }
            }
            // The move inside its own range, 1e-9 for rounding (measured: never outside).
            assert!(m.range.lo <= m.after + 1e-9 && m.after <= m.range.hi + 1e-9, "{a:?} moved outside its feasible range: {m:?}");
            for o in Attribute::ALL {
                if o != a {
                    // 1e-6: the README's figure ("Appearance design"); measured ≤ 2.4e-13.
                    assert!(
                        close(after.get(o), before.get(o), 1e-6),
                        "moving {a:?} to {target} changed {o:?}: {} → {}",
                        before.get(o),
                        after.get(o)
                    );
                }
            }
        }
    }
    println!("{moves} moves, {clamped} clamped by a limit");
    // Both kinds of move in fair numbers (measured 1 732 of 3 600 clamped).
    assert!(clamped > moves / 10 && clamped < moves * 9 / 10, "clamped moves {clamped} of {moves}: the draws should exercise both kinds");
}

#[test]
fn the_feasible_range_is_exactly_where_the_limits_allow() {
    let mut rng = SplitMix64(77);
    for _ in 0..100 {
        let d = Design::new(random_paint(&mut rng)).unwrap();
        for a in Attribute::ALL {
            let r = d.range(a);
            for (end, binding, out) in [(r.lo, &r.lo_binding, -1.0), (r.hi, &r.hi_binding, 1.0)] {
                // At the end: feasible. A little beyond a bound end: infeasible. (A move to the end
                // lands on it unclamped, measured at all 2 200 ends; 1e-9 would be rounding.)
                let mut at = d;
                let m = at.set(a, end).unwrap();
                assert!(m.binding.is_none() || close(m.after, end, 1e-9), "{a:?} moved to its range's end {end}: {m:?}");
                if binding.is_some() {
                    // 1e-6 of the value beyond the end: far above the bisection's 2⁻⁴² of the domain.
                    let beyond = end + out * 1e-6 * end.abs().max(1e-3);
                    let mut past = d;
                    if let Ok(m) = past.set(a, beyond) {
                        assert!(m.binding.is_some(), "{a:?}: {beyond} past the end {end} should bind");
                    }
                }
            }
        }
    }
}

#[test]
fn projection_lands_inside_every_limit() {
    let c = Composition::new(1.24, 0.6, 0.5, Rgb([0.99, 0.5, 0.001]), Rgb([1.0, 0.5, 0.2]), 2e7, 5.0, 3.0).unwrap();
    let (p, v) = project(&c);
    let names: Vec<&str> = v.iter().map(|b| b.parameter.as_str()).collect();
    assert_eq!(
        names,
        [
            "eta",
            "w",
            "delta",
            "substrate_albedo.r",
            "flake_reflectance.r",
            "substrate_albedo.b",
            "flake_density",
            "flake_area",
            "thickness"
        ]
    );
    assert!(violations(&p).is_empty(), "the projected paint violates {:?}", violations(&p));
}

// ---- each attribute moves the BRDF the way its name says --------------------------

fn design() -> Design {
    Design::new(Composition::new(1.5, 0.03, 0.02, Rgb([0.4, 0.15, 0.08]), Rgb([0.6, 0.55, 0.5]), 2.0e5, 201.0, 15.0).unwrap()).unwrap()
}

/// π·BRDF, by term, at 45° illumination and aspecular angle γ in the plane of incidence.
fn at(d: &Design, gamma: f64) -> flakelab_core::model::Terms {
    let (wi, wo) = specular_centred(45.0, gamma.abs(), if gamma > 0.0 { 0.0 } else { 180.0 });
    d.composition().effective().terms(wi, wo)
}

fn lum(c: Rgb) -> f64 {
    0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]
}

#[test]
fn wider_glitter_spread_lowers_and_widens_the_flake_lobe() {
    let d0 = design();
    let mut d1 = d0;
    d1.set(Attribute::GlitterSpread, 12.0).unwrap();
    let peak = |d: &Design| lum(at(d, 0.0).glitter);
    // The peak falls as 1/δ: (8.1°/12°)² = 0.46 (measured 0.456).
    assert!(peak(&d1) < 0.5 * peak(&d0), "flake lobe's peak luminance {} → {}", peak(&d0), peak(&d1));
    // Far in the wings the wider lobe is brighter (measured 4.6× at 75°).
    assert!(lum(at(&d1, 75.0).glitter) > 2.0 * lum(at(&d0, 75.0).glitter), "flake luminance at 75° should rise");
    // Gloss and shade untouched (f64 rounding; measured: equal).
    assert_eq!(at(&d1, 0.0).gloss, at(&d0, 0.0).gloss, "gloss at the mirror direction");
    assert!((lum(at(&d1, 110.0).shade) / lum(at(&d0, 110.0).shade) - 1.0).abs() < 1e-12, "shade luminance at 110°");
}

#[test]
fn shade_colour_changes_only_the_far_from_specular_values() {
    let d0 = design();
    let mut d1 = d0;
    assert!(d1.set(Attribute::ShadeHue, 200.0).unwrap().binding.is_none());
    assert!(d1.set(Attribute::ShadeLightness, 0.22).unwrap().binding.is_none());
    let total = |d: &Design, g: f64| at(d, g).total();
    for g in [-15.0, 0.0, 15.0, 25.0, 45.0, 75.0, 110.0] {
        let (a, b) = (at(&d0, g), at(&d1, g));
        assert_eq!(a.gloss, b.gloss, "gloss at {g}°");
        for k in 0..3 {
            // f64 rounding of the same flakes (measured ≤ 3.3e-16).
            assert!((a.glitter[k] / b.glitter[k] - 1.0).abs() < 1e-12, "glitter[{k}] moved at {g}°: {} → {}", a.glitter[k], b.glitter[k]);
        }
    }
    // Near the highlight the paint barely changes, far from it the colour is the new one.
    let rel = |g: f64, k: usize| (total(&d1, g)[k] / total(&d0, g)[k] - 1.0).abs();
    // At the highlight the shade is a small part of the total (green and blue change by 0.8 %
    // and 1.2 %, measured); at 110° blue changes by 19× (measured).
    assert!(rel(0.0, 1) < 0.02 && rel(0.0, 2) < 0.02, "relative change of green, blue at the highlight: {} {}", rel(0.0, 1), rel(0.0, 2));
    assert!(rel(110.0, 2) > 1.0, "relative change of blue at 110°: {}", rel(110.0, 2));
    // The reading at aspecular 45° is the shade colour asked for (without the lobes' tails).
    let s = at(&d1, 45.0).shade * std::f64::consts::PI;
    let hsl = flakelab_core::rgb::rgb_to_hsl(s);
    // f64 rounding of HSL ↔ RGB (measured: hue equal, lightness 3e-17).
    assert!((hsl[0] - 200.0).abs() < 1e-9 && (hsl[2] - 0.22).abs() < 1e-12, "shade HSL at aspecular 45° {hsl:?} vs (200°, ·, 0.22)");
}

#[test]
fn wider_gloss_spread_lowers_and_widens_the_highlight() {
    let d0 = design();
    let mut d1 = d0;
    d1.set(Attribute::GlossSpread, 4.0).unwrap();
    // The peak falls as 1/w²: (1.72°/4°)² = 0.185 (measured 0.185); 6° off it rises 26× (measured).
    assert!(at(&d1, 0.0).gloss < 0.2 * at(&d0, 0.0).gloss, "gloss at the mirror direction should fall");
    assert!(at(&d1, 6.0).gloss > 10.0 * at(&d0, 6.0).gloss, "gloss 6° from the mirror direction should rise");
    // f64 rounding (measured 2.2e-16).
    assert!((lum(at(&d1, 0.0).glitter) / lum(at(&d0, 0.0).glitter) - 1.0).abs() < 1e-12, "flake luminance at the highlight");
}

#[test]
fn glitter_intensity_brightens_the_flake_lobe_and_keeps_the_shade() {
    let d0 = design();
    let mut d1 = d0;
    let m = d1.set(Attribute::GlitterIntensity, d0.attributes().get(Attribute::GlitterIntensity) * 1.15).unwrap();
    assert!(m.binding.is_none(), "glitter intensity × 1.15 should not bind: {m:?}");
    // Intensity × 1.15: the lobe's luminance rises by 14.8 % (measured).
    assert!(lum(at(&d1, 0.0).glitter) > 1.1 * lum(at(&d0, 0.0).glitter), "flake luminance at the highlight should rise");
    for g in [45.0, 75.0, 110.0] {
        let (a, b) = (at(&d0, g).shade, at(&d1, g).shade);
        for k in 0..3 {
            // f64 rounding through the composition's exponentials (measured ≤ 3.3e-16).
            assert!((a[k] / b[k] - 1.0).abs() < 1e-9, "shade moved at {g}°: {a:?} → {b:?}");
        }
    }
    // It did so by raising the substrate's albedo under the denser flake layer.
    for k in 0..3 {
        assert!(d1.composition().substrate_albedo[k] > d0.composition().substrate_albedo[k], "substrate albedo[{k}] should rise");
    }
}

#[test]
fn glitter_hue_turns_the_lobe_colour() {
    let d0 = design();
    let mut d1 = d0;
    d1.set(Attribute::GlitterSaturation, 0.6).unwrap();
    d1.set(Attribute::GlitterHue, 240.0).unwrap();
    let g = at(&d1, 0.0).glitter;
    assert!(g[2] > g[0] && g[2] > g[1], "a blue lobe: {g:?}");
    // f64 rounding (measured 2.2e-16).
    assert!((lum(at(&d0, 110.0).shade) / lum(at(&d1, 110.0).shade) - 1.0).abs() < 1e-9, "shade luminance at 110°");
}

#[test]
fn sparkle_density_and_size_leave_the_brdf_alone() {
    let d0 = design();
    let mut d1 = d0;
    d1.set(Attribute::SparkleDensity, d0.attributes().get(Attribute::SparkleDensity) * 0.5).unwrap();
    d1.set(Attribute::SparkleSize, 25.0).unwrap();
    let (e0, e1) = (d0.composition().effective(), d1.composition().effective());
    for g in [-15.0, 0.0, 15.0, 25.0, 45.0, 75.0, 110.0] {
        let (a, b) = (at(&d0, g).total(), at(&d1, g).total());
        for k in 0..3 {
            // f64 rounding through the composition (measured ≤ 2.2e-16).
            assert!((a[k] / b[k] - 1.0).abs() < 1e-9, "BRDF[{k}] moved at {g}°: {} → {}", a[k], b[k]);
        }
    }
    // Fewer, larger flakes: the composition did change, as the sparkle needs.
    assert!(d1.composition().flake_area > d0.composition().flake_area, "flake area should grow");
    assert!((e0.r_eff[0] / e1.r_eff[0] - 1.0).abs() < 1e-9, "R_eff.r {} → {}", e0.r_eff[0], e1.r_eff[0]);
}

/// Every attribute's unit is the README's (section "Appearance attributes", the table), and a
/// value is in that unit: a paint of w = 2°, √δ = 8° and 16 µm discs reads 2, 8 and 16.
#[test]
fn attributes_carry_the_readmes_units() {
    let table = [
        ("shade_hue", "deg", "°"),
        ("shade_saturation", "", ""),
        ("shade_lightness", "", ""),
        ("gloss_spread", "deg", "°"),
        ("glitter_hue", "deg", "°"),
        ("glitter_saturation", "", ""),
        ("glitter_intensity", "", ""),
        ("glitter_spread", "deg", "°"),
        ("sparkle_density", "1/mm²", "/mm²"),
        ("sparkle_size", "µm", "µm"),
        ("glitter_sharpness", "", ""),
    ];
    assert_eq!(Attribute::ALL.map(|a| (a.name(), a.unit(), a.symbol())), table, "attribute names, units and symbols");
    let area = std::f64::consts::PI * 64.0; // a 16 µm disc, µm²
    let c = Composition::new(1.5, 2f64.to_radians(), 8f64.to_radians().powi(2), Rgb::splat(0.3), Rgb::splat(0.5), 1e5, area, 15.0).unwrap();
    let v = attributes(&c);
    // f64 rounding of degrees ↔ radians and of √(area/π) (measured ≤ 2e-15).
    for (a, want) in [(Attribute::GlossSpread, 2.0), (Attribute::GlitterSpread, 8.0), (Attribute::SparkleSize, 16.0)] {
        assert!((v.get(a) - want).abs() < 1e-12, "{} of the paint: {} vs {want} {}", a.name(), v.get(a), a.unit());
    }
    // Poisson coverage: D⟨S⟩h = 1e5 mm⁻³ · 201 µm² · 15 µm = 0.302 layers, so
    // (1 − e^{−0.302})/⟨S⟩ visible flakes per mm² (1e6 µm² a mm²).
    let cover = 1e5 * area * 15.0 * 1e-9;
    let want = (1.0 - (-cover).exp()) / (area * 1e-6);
    // f64 rounding (measured: equal to 1e-12 relative).
    let got = v.get(Attribute::SparkleDensity);
    assert!((got / want - 1.0).abs() < 1e-12, "sparkle_density {got} vs (1 − e^(−D⟨S⟩h))/⟨S⟩ = {want} per mm²");
}

/// The ranges the panel's sliders get from the core: each attribute's hard range (any paint; a
/// typed value beyond it is clamped there) against the README's units and definitions, the
/// default slider span inside it, and a tooltip of its own that names what it moves.
#[test]
fn slider_ranges_and_tooltips_are_the_attributes_own() {
    use Attribute::*;
    // A glint of the smallest flake size (0.1 µm across) is the densest the sparkle can be:
    // 1e6 µm² a mm² over π (0.05 µm)².
    let densest = 1e6 / (std::f64::consts::PI * 0.05f64.powi(2));
    let want = [
        (ShadeHue, (0.0, 360.0), "hue"),
        (ShadeSaturation, (0.0, 1.0), "colourful"),
        (ShadeLightness, (0.0, 1.0), "light"),
        (GlossSpread, (1e-3, 89.0), "highlight"),
        (GlitterHue, (0.0, 360.0), "hue"),
        (GlitterSaturation, (0.0, 1.0), "colourful"),
        (GlitterIntensity, (0.0, 1.0), "bright"),
        (GlitterSpread, (1e-3, 89.0), "orientation"),
        (SparkleDensity, (0.0, densest), "glints per mm²"),
        (SparkleSize, (0.1, 1000.0), "flake size"),
        (GlitterSharpness, (0.0, 1.0), "flattest"),
    ];
    let mut seen = std::collections::HashSet::new();
    for (a, (lo, hi), word) in want {
        let (glo, ghi) = a.any_domain();
        // f64 rounding of the density's quotient (measured: equal to 1e-16 relative).
        assert!(
            (glo - lo).abs() <= 1e-12 * lo.abs() && (ghi - hi).abs() <= 1e-12 * hi.abs(),
            "{}: hard range {glo}–{ghi} vs {lo}–{hi}",
            a.name()
        );
        let (slo, shi) = a.slider_range();
        assert!(glo <= slo && slo < shi && shi <= ghi, "{}: slider span {slo}–{shi} outside its hard range {glo}–{ghi}", a.name());
        let tip = a.description();
        assert!(tip.to_lowercase().contains(word), "{}: tooltip {tip:?} does not say what it moves ({word:?})", a.name());
        assert!(tip != a.label() && tip.split_whitespace().count() >= 8, "{}: tooltip {tip:?} repeats the name", a.name());
        assert!(seen.insert(tip), "{}: tooltip {tip:?} shared with another attribute", a.name());
    }
}

/// Projecting a paint of several flake populations onto the limits clamps each population's
/// own spread into the limit of δ (1°–25°) and leaves the others and every share alone; two
/// populations clamped to the same end merge into one with their shares summed.
#[test]
fn projection_clamps_each_flake_population_on_its_own() {
    let deg2 = |d: f64| d.to_radians().powi(2);
    let (dlo, _) = limit("delta");
    let spreads = |c: &Composition| c.flakes.lobes().iter().map(|l| c.delta * l.scale).collect::<Vec<_>>();
    let shares = |c: &Composition| c.flakes.lobes().iter().map(|l| l.share).collect::<Vec<_>>();
    let paint = |pops: &[(f64, Rgb)]| {
        let mut c = Composition::new(1.5, 0.02, 0.01, Rgb::splat(0.2), Rgb::splat(0.5), 1e5, 200.0, 15.0).unwrap();
        let (flakes, delta, _) = FlakeShape::from_populations(pops).unwrap();
        (c.flakes, c.delta) = (flakes, delta);
        c
    };
    // 0.5° (below the 1° limit) and 8° (inside).
    let c = paint(&[(deg2(0.5), Rgb([0.10, 0.12, 0.14])), (deg2(8.0), Rgb([0.30, 0.25, 0.20]))]);
    let (p, _) = project(&c);
    let (got, want) = (spreads(&p), [dlo, deg2(8.0)]);
    assert_eq!(got.len(), 2, "populations after the projection: {got:?}");
    for (g, w) in got.iter().zip(want) {
        // The renormalised scales times the new mean δ: f64 rounding (measured ≤ 4e-16 relative).
        assert!((g / w - 1.0).abs() < 1e-12, "population spread after the projection {g} vs {w} (spreads {got:?})");
    }
    for (a, b) in shares(&p).iter().zip(shares(&c)) {
        assert!((0..3).all(|k| (a[k] - b[k]).abs() < 1e-12), "shares changed by the projection: {a:?} vs {b:?}");
    }
    assert!(violations(&p).is_empty(), "the projected paint still violates {:?}", violations(&p));
    // 0.3° and 0.6°: both clamped to 1°, one population with all the flakes.
    let c = paint(&[(deg2(0.3), Rgb([0.1, 0.1, 0.1])), (deg2(0.6), Rgb([0.2, 0.3, 0.1]))]);
    let (p, _) = project(&c);
    let got = spreads(&p);
    assert!(got.len() == 1 && (got[0] / dlo - 1.0).abs() < 1e-12, "two populations under the limit → one at {dlo}: {got:?}");
    let s = shares(&p)[0];
    // One population holds every flake: its shares are 1 in each channel (f64 rounding).
    assert!((0..3).all(|k| (s[k] - 1.0).abs() < 1e-12), "merged population's shares {s:?}");
}
