//! The readings fit (readings/fit.rs): a paint from 12 spectral MA-T12 readings with gloss
//! (README "Fit from readings"; target ≤ 5 ms), and from the 8 at 45° only. The match
//! (readings/matching.rs; target ≤ 50 ms): a preset to a designed variant's RGB readings, and
//! a spectral paint to another's spectral readings.

use criterion::{criterion_group, criterion_main, Criterion};
use flakelab_core::colorimetry::{Spectrum, BANDS};
use flakelab_core::composition::FlakeKind;
use flakelab_core::design::parse_set;
use flakelab_core::jobs::design_paint;
use flakelab_core::paint::{FlakeChoice, Paint};
use flakelab_core::presets::preset;
use flakelab_core::readings::fit::fit_readings;
use flakelab_core::readings::matching::{match_readings, target_of_paint};
use flakelab_core::readings::named_set;
use flakelab_core::spectral::{paint_readings, Reflector, SpectralPaint};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let ramp = |lo: f64, hi: f64| Spectrum(std::array::from_fn(|k| lo + (hi - lo) * k as f64 / (BANDS - 1) as f64));
    let paint = SpectralPaint::from_parts(ramp(0.05, 0.4), &[(8f64.to_radians().powi(2), ramp(0.25, 0.1))], 1.5, 0.03).unwrap();
    let set = paint_readings(&Reflector::Spectral(paint.clone()), &named_set("ma-t12").unwrap(), "bench");
    c.bench_function("readings fit: 12 spectral MA-T12 readings + gloss", |b| b.iter(|| fit_readings(black_box(&set)).unwrap()));
    let mut only45 = set.clone();
    only45.readings.retain(|r| r.geometry.illumination_deg == 45.0);
    c.bench_function("readings fit: 8 spectral readings at 45° + gloss", |b| b.iter(|| fit_readings(black_box(&only45)).unwrap()));

    let silver = preset("silver-metallic").unwrap();
    let sets: Vec<_> =
        ["shade_lightness=0.3", "shade_hue=200", "glitter_spread=5", "gloss_spread=1.2"].iter().map(|s| parse_set(s).unwrap()).collect();
    let variant = design_paint(&silver, &sets).unwrap().0;
    let target = target_of_paint(&variant, "ma-t12").unwrap();
    let prov = silver.provenance.clone();
    c.bench_function("match: silver preset → a designed variant, 12 RGB MA-T12 readings + gloss", |b| {
        b.iter(|| match_readings(black_box(&target), &silver, "bench", "m", prov.clone()).unwrap())
    });
    let start = Paint::spectral("s", &paint, None, prov.clone(), FlakeChoice::Kind(FlakeKind::Translucent));
    let bump = Spectrum(std::array::from_fn(|k| 0.12 + 0.15 * ((k as f64 - 12.0) / 6.0).powi(2).min(1.0)));
    let other = SpectralPaint::from_parts(bump, &[(12f64.to_radians().powi(2), ramp(0.05, 0.2))], 1.5, 0.05).unwrap();
    let target = paint_readings(&Reflector::Spectral(other), &named_set("ma-t12").unwrap(), "bench");
    c.bench_function("match: spectral paint → another's 12 spectral MA-T12 readings + gloss", |b| {
        b.iter(|| match_readings(black_box(&target), &start, "bench", "m", prov.clone()).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
