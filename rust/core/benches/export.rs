//! The standard-material exports' fit (material/standard.rs; README "Exports", target: a paint's
//! export ≤ 0.5 s): the OpenPBR and the UsdPreviewSurface parameters of a preset from its model,
//! the material table (the fit's start) included. And the material table alone, what a slider
//! move costs the Blender material (README "The paint material", target ≤ 16 ms with Blender's
//! part): presets, and a fit of a published paint with a sharp flake population.

use criterion::{criterion_group, criterion_main, Criterion};
use flakelab_core::material::{fit_table, openpbr, usd_preview};
use flakelab_core::paint::Paint;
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
    let mut g = c.benchmark_group("material table");
    g.sample_size(20);
    for name in ["silver-metallic", "white-pearl"] {
        let p = preset(name).unwrap().effective;
        g.bench_function(name, |b| b.iter(|| fit_table(black_box(&p))));
    }
    // Polaris Silber as the default fit finds it (populations 0.19°, 2.6°, 5.2°: the sharp flake lobe).
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../blender_tests/data/polaris-silber-fit.json");
    let p = Paint::from_json(&std::fs::read_to_string(path).unwrap(), path).unwrap().effective;
    g.bench_function("polaris-silber fit (sharp flake lobe)", |b| b.iter(|| fit_table(black_box(&p))));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
