//! The readings fit (readings/fit.rs) on 200 random spectral paints inside the manufacturing
//! limits: one flake population, η = 1.5 (as the fit holds it), random w with gloss readings
//! given, random δ and smooth random spectra; MA-T12 readings (12 geometries) with 0.2 % noise.
//! Bars: ΔE00 ≤ 0.3 at every fitted geometry; fitted from the 45° geometries only, the 15°
//! ones predicted within ΔE00 ≤ 1.0. `cargo test --release --test readings_fit -- --nocapture`
//! prints the median and 95th percentile.

use flakelab_core::colorimetry::{Spectrum, BANDS};
use flakelab_core::instrument::ciede2000;
use flakelab_core::random::SplitMix64;
use flakelab_core::readings::fit::fit_readings;
use flakelab_core::readings::{named_set, Gloss, ReadingSet, Value};
use flakelab_core::spectral::{compare, limits, paint_readings, Reflector, SpectralPaint};
use std::f64::consts::PI;

/// A smooth spectrum in [lo, hi]: a mean plus two sinusoids over 400–700 nm.
fn smooth(rng: &mut SplitMix64, lo: f64, hi: f64) -> Spectrum {
    let (m, a1, a2, p1, p2) = (rng.range(0.2, 0.8), rng.range(-0.4, 0.4), rng.range(-0.2, 0.2), rng.range(0.0, 6.3), rng.range(0.0, 6.3));
    Spectrum(std::array::from_fn(|k| {
        let x = k as f64 / (BANDS - 1) as f64;
        lo + (hi - lo) * (m + a1 * (PI * x + p1).sin() + a2 * (2.0 * PI * x + p2).sin()).clamp(0.0, 1.0)
    }))
}

/// A random paint inside the limits, with its w and √δ.
fn random_paint(rng: &mut SplitMix64) -> SpectralPaint {
    loop {
        let w = rng.range(0.008, 0.1);
        let spread = rng.range(3.0, 20.0);
        let sub = smooth(rng, 0.01, 0.6);
        let fl = smooth(rng, 0.01, 0.3);
        let Ok(p) = SpectralPaint::from_parts(sub, &[(spread.to_radians().powi(2), fl)], 1.5, w) else { continue };
        if matches!(limits::project(&p), Ok((_, _, ref b)) if b.is_empty()) {
            return p;
        }
    }
}

fn noisy(set: &ReadingSet, rng: &mut SplitMix64, noise: f64) -> ReadingSet {
    let mut out = set.clone();
    for r in &mut out.readings {
        if let Value::Spectrum(s) = &mut r.value {
            s.0.iter_mut().for_each(|v| *v *= 1.0 + noise * rng.normal());
        }
    }
    let g = |v: Option<f64>, rng: &mut SplitMix64| v.map(|x| x * (1.0 + noise * rng.normal()));
    out.gloss = Gloss { gloss20: g(set.gloss.gloss20, rng), gloss60: g(set.gloss.gloss60, rng), gloss85: g(set.gloss.gloss85, rng) };
    out
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

#[test]
fn two_hundred_random_paints_from_ma_t12_readings() {
    let geoms = named_set("ma-t12").unwrap();
    let mut rng = SplitMix64(2024);
    let (mut fitted, mut predicted, mut w_err, mut spread_err) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut failures = Vec::new();
    for trial in 0..200 {
        let truth = random_paint(&mut rng);
        let set = noisy(&paint_readings(&Reflector::Spectral(truth.clone()), &geoms, "truth"), &mut rng, 0.002);
        // All twelve geometries.
        let r = fit_readings(&set).unwrap_or_else(|e| panic!("trial {trial}: {e}"));
        let worst = r.report.max_delta_e00;
        fitted.push(worst);
        let Reflector::Spectral(fit) = &r.paint else { panic!("a spectral fit gives a spectral paint") };
        w_err.push((fit.rgb.w / truth.rgb.w - 1.0).abs());
        spread_err.push((fit.rgb.delta.sqrt() / truth.rgb.delta.sqrt() - 1.0).abs());
        // The eight 45° geometries only; the four 15° ones predicted. The comparison is against
        // the noise-free truth computed independently of the fit (colorimetry of the true paint).
        let mut only45 = set.clone();
        only45.readings.retain(|x| x.geometry.illumination_deg == 45.0);
        assert_eq!(only45.readings.len(), 8);
        let r45 = fit_readings(&only45).unwrap_or_else(|e| panic!("trial {trial} (45° only): {e}"));
        let mut clean15 = paint_readings(&Reflector::Spectral(truth.clone()), &geoms, "truth");
        clean15.readings.retain(|x| x.geometry.illumination_deg == 15.0);
        let c = compare(&r45.paint, &clean15).unwrap();
        let worst15 = c.per_geometry.iter().map(|d| d.delta_e00).fold(0.0, f64::max);
        predicted.push(worst15);
        if worst > 0.3 || worst15 > 1.0 {
            failures.push(format!(
                "trial {trial}: fitted max ΔE00 {worst:.3}, predicted 15° max {worst15:.3}; truth w {:.4} √δ {:.2}°, fit w {:.4} √δ {:.2}°, 45°-only √δ {:.2}°",
                truth.rgb.w,
                truth.rgb.glitter_spread_deg(),
                fit.rgb.w,
                fit.rgb.glitter_spread_deg(),
                r45.paint.rgb().glitter_spread_deg()
            ));
        }
    }
    let (f50, f95, fmax) = (quantile(&mut fitted, 0.5), quantile(&mut fitted, 0.95), quantile(&mut fitted, 1.0));
    let (p50, p95, pmax) = (quantile(&mut predicted, 0.5), quantile(&mut predicted, 0.95), quantile(&mut predicted, 1.0));
    println!("max ΔE00 over the 12 fitted geometries: median {f50:.3}, p95 {f95:.3}, max {fmax:.3}");
    println!("max ΔE00 over the 4 predicted 15° geometries (fit from the 8 at 45°): median {p50:.3}, p95 {p95:.3}, max {pmax:.3}");
    println!(
        "relative error of w: median {:.4}, p95 {:.4}; of √δ: median {:.4}, p95 {:.4}",
        quantile(&mut w_err, 0.5),
        quantile(&mut w_err, 0.95),
        quantile(&mut spread_err, 0.5),
        quantile(&mut spread_err, 0.95)
    );
    assert!(failures.is_empty(), "{} of 200 trials miss a bar:\n{}", failures.len(), failures.join("\n"));
}

#[test]
fn the_report_says_what_the_readings_determined_and_what_a_default_did() {
    let mut rng = SplitMix64(3);
    let truth = random_paint(&mut rng);
    let geoms = named_set("ma-t6").unwrap();
    let mut set = noisy(&paint_readings(&Reflector::Spectral(truth.clone()), &geoms, "t"), &mut rng, 0.002);
    let r = fit_readings(&set).unwrap();
    let by = |p: &str| r.report.parameters.iter().find(|d| d.parameter == p).unwrap().clone();
    assert_eq!(by("eta").by, "default");
    assert_eq!(by("w").by, "gloss readings");
    assert!(by("w").std_error.unwrap() > 0.0);
    assert_eq!(by("glitter_spread_deg").by, "readings");
    let se = by("glitter_spread_deg").std_error.unwrap();
    // The spread within a few standard errors of the truth (an independent check of the error).
    assert!((by("glitter_spread_deg").value - truth.rgb.glitter_spread_deg()).abs() < 5.0 * se + 1e-3, "{se}");
    // Without gloss readings w is a default; with only 15 and 110 aspecular δ is too.
    set.gloss = Gloss::default();
    set.readings.retain(|x| [15.0, 25.0, 110.0, 45.0, 75.0, -15.0].contains(&x.geometry.aspecular_deg));
    let r = fit_readings(&set).unwrap();
    let by = |p: &str| r.report.parameters.iter().find(|d| d.parameter == p).unwrap().clone();
    assert_eq!(by("w").by, "default");
    assert_eq!(by("w").value, 0.03);
    assert_eq!(by("glitter_spread_deg").by, "readings");
    set.readings.retain(|x| x.geometry.aspecular_deg != 45.0);
    set.readings.push(flakelab_core::readings::Reading {
        geometry: flakelab_core::readings::Geometry::in_plane(45.0, 90.0).unwrap(),
        value: set.readings[0].value,
    });
    let r = fit_readings(&set).unwrap();
    let d = r.report.parameters.iter().find(|d| d.parameter == "glitter_spread_deg").unwrap();
    assert_eq!((d.by.as_str(), d.value), ("default", 10.0));
    // CIELAB readings and too few geometries are refused.
    set.readings.truncate(4);
    assert!(fit_readings(&set).unwrap_err().to_string().contains("5 to 19 geometries"));
    let lab = ReadingSet {
        name: String::new(),
        readings: geoms
            .iter()
            .map(|g| flakelab_core::readings::Reading {
                geometry: *g,
                value: Value::Lab(flakelab_core::instrument::Lab { l: 50.0, a: 0.0, b: 0.0 }),
            })
            .collect(),
        gloss: Gloss::default(),
    };
    assert!(fit_readings(&lab).unwrap_err().to_string().contains("CIELAB readings cannot be fitted"));
    assert!(
        ciede2000(flakelab_core::instrument::Lab { l: 50.0, a: 0.0, b: 0.0 }, flakelab_core::instrument::Lab { l: 50.0, a: 0.0, b: 0.0 })
            == 0.0
    );
}
