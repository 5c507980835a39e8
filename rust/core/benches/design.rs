//! Criterion benchmark: one attribute change plus the
//! re-evaluation of every instrument reading (target ≤ 50 µs, so a slider can drive it at any
//! frame rate). The change includes its feasible range (two bisections), as a slider shows it.

use criterion::{criterion_group, criterion_main, Criterion};
use flakelab_core::design::{Attribute, Design};
use flakelab_core::instrument::readings;
use flakelab_core::{Composition, Rgb};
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
    let e = design.composition().effective();
    g.bench_function("readings_alone", |b| b.iter(|| readings(black_box(&e))));
    g.bench_function("gloss_units_alone", |b| b.iter(|| flakelab_core::instrument::gloss_units(black_box(&e))));
    g.bench_function("multi_angle_alone", |b| b.iter(|| flakelab_core::instrument::multi_angle(black_box(&e))));
    g.finish();
}

criterion_group!(benches, bench_design);
criterion_main!(benches);
