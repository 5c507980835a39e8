//! The standard-material exports' fit (material/standard.rs; README "Exports", target: a paint's
//! export ≤ 0.5 s): the OpenPBR and the UsdPreviewSurface parameters of a preset from its model,
//! the material table (the fit's start) included.

use criterion::{criterion_group, criterion_main, Criterion};
use flakelab_core::material::{fit_table, openpbr, usd_preview};
use flakelab_core::presets::preset;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("export fit");
    g.sample_size(10);
    for name in ["silver-metallic", "white-pearl", "solid-yellow"] {
        let p = preset(name).unwrap().effective;
        g.bench_function(format!("OpenPBR: {name}"), |b| b.iter(|| openpbr(black_box(&p), &fit_table(&p))));
        g.bench_function(format!("UsdPreviewSurface: {name}"), |b| b.iter(|| usd_preview(black_box(&p), &fit_table(&p))));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
