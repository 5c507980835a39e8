//! Match a target (readings/matching.rs): from a preset to the readings of another paint of
//! its family, a target inside the limits is met to ΔE00 ≤ 0.5 at every geometry; a target
//! outside them gives a manufacturable paint at least as near as the target's own projection
//! into the limits, and names the binding limit. `cargo test --release --test readings_match
//! -- --nocapture` prints the numbers.

use flakelab_core::colorimetry::{Spectrum, BANDS};
use flakelab_core::composition::FlakeKind;
use flakelab_core::design::{parse_set, project, violations};
use flakelab_core::jobs::design_paint;
use flakelab_core::paint::{FlakeChoice, Paint, Provenance};
use flakelab_core::presets::preset;
use flakelab_core::readings::matching::{match_readings, target_of_paint, MatchResult};
use flakelab_core::readings::ReadingSet;
use flakelab_core::spectral::{compare, limits, Reflector, SpectralPaint};
use flakelab_core::Composition;

fn prov() -> Provenance {
    Provenance {
        input: "test".into(),
        sha256: String::new(),
        geometry: "test".into(),
        samples_used: 0,
        samples_valid: 0,
        dropped_invalid: 0,
        flakelab_version: String::new(),
    }
}

fn run(target: &ReadingSet, start: &Paint, what: &str) -> MatchResult {
    let t0 = std::time::Instant::now();
    let m = match_readings(target, start, "test start", "matched", prov()).unwrap();
    let r = &m.report;
    let worst = r.per_geometry.iter().map(|d| d.delta_e00).fold(0.0, f64::max);
    println!(
        "{what}: Σ ΔE00 {:.3} → {:.4}, max {:.4}, {} iterations, {:.1} ms; limits: {:?}",
        r.start_total_delta_e00,
        r.total_delta_e00,
        worst,
        r.iterations,
        t0.elapsed().as_secs_f64() * 1e3,
        r.limits
    );
    // The report is the file comparison of the written paint (independent of the solver).
    let c = compare(&Reflector::of_paint(&m.paint).unwrap(), target).unwrap();
    assert!((c.max_delta_e00 - worst).abs() < 1e-12);
    assert_eq!(r.per_geometry.len(), target.readings.len());
    if let Some(comp) = m.paint.composition {
        assert!(violations(&comp).is_empty(), "{what}: {:?}", violations(&comp));
    }
    m
}

fn designed(name: &str, sets: &[&str]) -> Paint {
    let sets: Vec<_> = sets.iter().map(|s| parse_set(s).unwrap()).collect();
    let (p, report) = design_paint(&preset(name).unwrap(), &sets).unwrap();
    assert!(report.moves.iter().all(|m| m.binding.is_none()), "the variant must lie inside the limits: {:?}", report.moves);
    p
}

#[test]
fn a_preset_meets_a_designed_variant_of_itself() {
    let start = preset("silver-metallic").unwrap();
    let variant = designed(
        "silver-metallic",
        &["shade_lightness=0.3", "shade_hue=200", "glitter_spread=5", "gloss_spread=1.2", "glitter_intensity=0.5"],
    );
    let target = target_of_paint(&variant, "ma-t12").unwrap();
    assert!(target.gloss.gloss60.is_some());
    let m = run(&target, &start, "silver → designed variant (RGB, gloss, flop)");
    assert_eq!(m.report.kind, "rgb");
    assert!(m.report.start_total_delta_e00 > 10.0, "the variant must differ visibly: {}", m.report.start_total_delta_e00);
    for d in &m.report.per_geometry {
        assert!(d.delta_e00 <= 0.5, "{}: ΔE00 {}", d.geometry, d.delta_e00);
    }
    for g in &m.report.gloss {
        assert!((g.paint - g.target).abs() < 1.0, "{g:?}");
    }
    let fi = m.report.flop_index.as_ref().expect("ma-t12 has 45as15, 45as45, 45as110");
    assert!((fi.paint - fi.target).abs() < 0.5, "{fi:?}");
    assert!(m.report.bindings.is_empty(), "{:?}", m.report.bindings);
    // The glitter spread and gloss were found, not kept (independent: the variant's attributes).
    let want = variant.attributes.unwrap();
    let got = m.paint.attributes.unwrap();
    for at in ["glitter_spread", "gloss_spread"] {
        let a = flakelab_core::design::Attribute::from_name(at).unwrap();
        assert!((got.get(a) - want.get(a)).abs() < 0.05 * want.get(a), "{at}: {} vs {}", got.get(a), want.get(a));
    }
}

#[test]
fn two_presets_of_one_family() {
    // Both fitted from [Gunther2005] panels (Polaris Silber, Opel Titan).
    let target = target_of_paint(&preset("dark-grey-metallic").unwrap(), "ma-t12").unwrap();
    let m = run(&target, &preset("silver-metallic").unwrap(), "silver → dark grey (presets)");
    for d in &m.report.per_geometry {
        assert!(d.delta_e00 <= 0.5, "{}: ΔE00 {}", d.geometry, d.delta_e00);
    }
}

fn ramp(lo: f64, hi: f64) -> Spectrum {
    Spectrum(std::array::from_fn(|k| lo + (hi - lo) * k as f64 / (BANDS - 1) as f64))
}

fn spectral_paint(sub: Spectrum, fl: Spectrum, spread_deg: f64, w: f64) -> Paint {
    let sp = SpectralPaint::from_parts(sub, &[(spread_deg.to_radians().powi(2), fl)], 1.5, w).unwrap();
    let (_, _, bind) = limits::project(&sp).unwrap();
    assert!(bind.is_empty(), "{bind:?}");
    Paint::spectral("s", &sp, None, prov(), FlakeChoice::Kind(FlakeKind::Translucent))
}

#[test]
fn a_spectral_start_meets_a_spectral_target_in_spectra() {
    let start = spectral_paint(ramp(0.05, 0.4), ramp(0.25, 0.1), 8.0, 0.03);
    let bump = Spectrum(std::array::from_fn(|k| 0.12 + 0.15 * ((k as f64 - 12.0) / 6.0).powi(2).min(1.0)));
    let target_paint = spectral_paint(bump, ramp(0.05, 0.2), 12.0, 0.05);
    let target = target_of_paint(&target_paint, "ma-t12").unwrap();
    let m = run(&target, &start, "spectral → spectral");
    assert_eq!(m.report.kind, "spectral");
    assert!(m.paint.spectra.is_some());
    assert!(m.report.colorimetry.contains("E308"), "{}", m.report.colorimetry);
    for d in &m.report.per_geometry {
        assert!(d.delta_e00 <= 0.5, "{}: ΔE00 {}", d.geometry, d.delta_e00);
    }
    // An RGB start against the same spectral target: an RGB paint.
    let m = run(&target, &preset("gold-metallic").unwrap(), "gold preset → spectral target");
    assert_eq!(m.report.kind, "rgb");
    assert!(m.paint.spectra.is_none());
}

#[test]
fn a_target_outside_the_limits_gives_the_nearest_paint_and_names_the_limit() {
    // The silver preset with a substrate whiter than any pigmented base (a = 0.99 > 0.95).
    let c = preset("silver-metallic").unwrap().composition.unwrap();
    let outside = Composition { substrate_albedo: flakelab_core::Rgb([0.99, 0.99, 0.99]), ..c };
    assert!(!violations(&outside).is_empty());
    let target_paint = Paint::with_flakes("white", outside.effective(), None, prov(), FlakeChoice::Kind(FlakeKind::Translucent));
    let target = target_of_paint(&target_paint, "ma-t12").unwrap();
    let m = run(&target, &preset("silver-metallic").unwrap(), "silver → a base whiter than 95 %");
    let r = &m.report;
    assert!(r.bindings.iter().any(|b| b.parameter.starts_with("substrate_albedo") && b.side == "upper"), "{:?}", r.bindings);
    assert!(r.limits.iter().any(|w| w.starts_with("the base cannot be lighter")), "{:?}", r.limits);
    // Nearest: no worse than the target's own projection into the limits, a feasible paint.
    let proj = Paint::with_flakes("p", project(&outside).0.effective(), None, prov(), FlakeChoice::Kind(FlakeKind::Translucent));
    let pc = compare(&Reflector::of_paint(&proj).unwrap(), &target).unwrap();
    let proj_sq: f64 = pc.per_geometry.iter().map(|d| d.delta_e00 * d.delta_e00).sum();
    println!("  projection of the target Σ ΔE00² {proj_sq:.4}, match {:.4}", r.squared_delta_e00);
    assert!(r.squared_delta_e00 <= proj_sq + 1e-9, "{} > {proj_sq}", r.squared_delta_e00);
    assert!(r.max_delta_e00 > 0.05, "an unreachable target cannot be met: {}", r.max_delta_e00);
    let history = m.paint.design.join("\n");
    assert!(history.contains("held at a limit: substrate_albedo"), "{history}");
}
