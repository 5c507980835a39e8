//! The readings fit (readings/fit.rs): a paint from 12 spectral MA-T12 readings with gloss
//! (README "Fit from readings"; target ≤ 5 ms), and from the 8 at 45° only.

use criterion::{criterion_group, criterion_main, Criterion};
use flakelab_core::colorimetry::{Spectrum, BANDS};
use flakelab_core::readings::fit::fit_readings;
use flakelab_core::readings::named_set;
use flakelab_core::spectral::{paint_readings, Reflector, SpectralPaint};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let ramp = |lo: f64, hi: f64| Spectrum(std::array::from_fn(|k| lo + (hi - lo) * k as f64 / (BANDS - 1) as f64));
    let paint = SpectralPaint::from_parts(ramp(0.05, 0.4), &[(8f64.to_radians().powi(2), ramp(0.25, 0.1))], 1.5, 0.03).unwrap();
    let set = paint_readings(&Reflector::Spectral(paint), &named_set("ma-t12").unwrap(), "bench");
    c.bench_function("readings fit: 12 spectral MA-T12 readings + gloss", |b| b.iter(|| fit_readings(black_box(&set)).unwrap()));
    let mut only45 = set.clone();
    only45.readings.retain(|r| r.geometry.illumination_deg == 45.0);
    c.bench_function("readings fit: 8 spectral readings at 45° + gloss", |b| b.iter(|| fit_readings(black_box(&only45)).unwrap()));
}

criterion_group!(benches, bench);
criterion_main!(benches);
