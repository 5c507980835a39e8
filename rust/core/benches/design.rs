//! Criterion benchmark: one attribute change plus the
//! re-evaluation of every instrument reading (target ≤ 50 µs, so a slider can drive it at any
//! frame rate). The change includes its feasible range (two bisections), as a slider shows it.

use criterion::{criterion_group, criterion_main, Criterion};
use flakelab_core::composition::{FlakeKind, FlakeLoading};
use flakelab_core::design::{Attribute, Design};
use flakelab_core::instrument::readings;
use flakelab_core::{Composition, Effective, Rgb};
use std::hint::black_box;

fn bench_design(c: &mut Criterion) {
    let start = Composition::new(1.5, 0.02, 0.01, Rgb([0.5, 0.1, 0.05]), Rgb([0.6, 0.55, 0.5]), 1.0e5, 201.0, 15.0).unwrap();
    let design = Design::new(start).unwrap();
    let mut g = c.benchmark_group("design");
    for a in Attribute::ALL {
        // Two values 5 % either side of the current one (inside the feasible range), alternated.
        let x = design.attributes().get(a);
        let (lo, hi) = (0.95 * x, 1.05 * x.max(1e-3));
        let mut k = 0u32;
        g.bench_function(format!("set_{}_and_readings", a.name()), |b| {
            b.iter(|| {
                let mut d = design;
                k = k.wrapping_add(1);
                let v = if k.is_multiple_of(2) { lo } else { hi };
                let m = d.set(a, black_box(v)).unwrap();
                black_box((m, readings(&d.composition().effective())))
            })
        });
    }
    // The richer paint of a fitted metallic: three flake populations (1.5°, 5°, 14°).
    let deg2 = |d: f64| d.to_radians().powi(2);
    let pops = [(deg2(1.5), Rgb([0.10, 0.11, 0.12])), (deg2(5.0), Rgb([0.20, 0.18, 0.15])), (deg2(14.0), Rgb([0.08, 0.10, 0.14]))];
    let rich = Effective::with_populations(Rgb([0.05, 0.06, 0.09]), &pops, 1.5, 0.03).unwrap();
    let rich = Design::new(Composition::from_effective(&rich, FlakeLoading::DEFAULT_SHAPE, FlakeKind::Translucent).unwrap()).unwrap();
    for a in [Attribute::GlitterSpread, Attribute::GlitterSharpness, Attribute::ShadeHue] {
        let x = rich.attributes().get(a);
        let (lo, hi) = (0.95 * x, (1.05 * x.max(1e-3)).min(if a == Attribute::GlitterSharpness { 1.0 } else { f64::INFINITY }));
        let mut k = 0u32;
        g.bench_function(format!("three_populations_set_{}_and_readings", a.name()), |b| {
            b.iter(|| {
                let mut d = rich;
                k = k.wrapping_add(1);
                let v = if k.is_multiple_of(2) { lo } else { hi };
                let m = d.set(a, black_box(v)).unwrap();
                black_box((m, readings(&d.composition().effective())))
            })
        });
    }
    let e = design.composition().effective();
    g.bench_function("readings_alone", |b| b.iter(|| readings(black_box(&e))));
    g.bench_function("gloss_units_alone", |b| b.iter(|| flakelab_core::instrument::gloss_units(black_box(&e))));
    g.bench_function("multi_angle_alone", |b| b.iter(|| flakelab_core::instrument::multi_angle(black_box(&e))));
    g.finish();
}

criterion_group!(benches, bench_design);
criterion_main!(benches);
