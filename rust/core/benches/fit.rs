//! Criterion benchmarks, release build:
//! the full default fit of the paper's grid (~730 samples), the closed-form step alone, forward
//! evaluation throughput, and a MERL-size input.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use flakelab_core::fit::closed_form;
use flakelab_core::fit::{fit, FitOptions, FlakeModel};
use flakelab_core::synth::paper_grid_measurement;
use flakelab_core::{Effective, Rgb};
use std::hint::black_box;

fn paint() -> Effective {
    Effective::new(Rgb([0.30, 0.08, 0.05]), Rgb([0.20, 0.12, 0.05]), 6f64.to_radians().powi(2), 1.5, 0.05).unwrap()
}

fn bench_fit(c: &mut Criterion) {
    let m = paper_grid_measurement(&paint(), 0.01, 1);
    eprintln!("default fit input: {} samples", m.samples.len());
    c.bench_function("default_fit_paper_grid", |b| b.iter(|| fit(black_box(&m.samples), FitOptions::default()).unwrap()));
    // The paper's one lobe (the default before flake populations), for comparison.
    let single = FitOptions { flakes: FlakeModel::Single, ..FitOptions::default() };
    c.bench_function("single_lobe_fit_paper_grid", |b| b.iter(|| fit(black_box(&m.samples), single).unwrap()));
    let mut clean = paper_grid_measurement(&paint(), 0.0, 1);
    for s in &mut clean.samples {
        let t = paint().terms(s.wi, s.wo);
        s.value = t.glitter + t.shade;
    }
    c.bench_function("closed_form_with_spread_search", |b| b.iter(|| closed_form::solve_adaptive(black_box(&clean.samples), 1.5).unwrap()));
    // The closed-form step alone (Problems 1 and 2 for the lobe-following basis).
    let spread = closed_form::estimate_spread(&clean.samples, 1.5);
    let basis = closed_form::Basis { beta_max: closed_form::BETA_MAX_SPREADS * spread, terms: 8, non_negative: true };
    // Problems 1 and 2 on the samples' prepared geometry (t, f, β at η, computed once per
    // measurement and η: the spread search and every basis reuse it), the preparation alone,
    // and both from the raw samples.
    let prep = closed_form::prepare(&clean.samples, 1.5);
    c.bench_function("closed_form_step", |b| b.iter(|| closed_form::solve_prepared(black_box(&prep), basis).unwrap()));
    c.bench_function("closed_form_prepare", |b| b.iter(|| closed_form::prepare(black_box(&clean.samples), 1.5)));
    c.bench_function("closed_form_step_from_samples", |b| b.iter(|| closed_form::solve(black_box(&clean.samples), 1.5, basis).unwrap()));
}

fn bench_eval(c: &mut Criterion) {
    let p = paint();
    let m = paper_grid_measurement(&p, 0.0, 1);
    let n = 100_000;
    let wi: Vec<[f64; 3]> = (0..n).map(|i| m.samples[i % m.samples.len()].wi).collect();
    let wo: Vec<[f64; 3]> = (0..n).map(|i| m.samples[i % m.samples.len()].wo).collect();
    let mut out = vec![Rgb::ZERO; n];
    let mut g = c.benchmark_group("forward");
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("eval_batch_100k", |b| b.iter(|| p.eval_batch(black_box(&wi), black_box(&wo), &mut out)));
    g.finish();
}

fn bench_merl(c: &mut Criterion) {
    let dir = std::env::temp_dir().join("flakelab_bench_merl");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("synthetic.binary");
    let path = path.to_str().unwrap().to_string();
    let p = paint();
    flakelab_core::measurement::merl::write(&path, |wi, wo| p.eval(wi, wo)).unwrap();
    let mut g = c.benchmark_group("merl");
    g.sample_size(10);
    g.bench_function("read_and_fit_merl_1.46M", |b| {
        b.iter_batched(
            || (),
            |_| {
                let m = flakelab_core::measurement::read_measurement(&path, Default::default()).unwrap();
                fit(&m.samples, FitOptions::default()).unwrap()
            },
            BatchSize::PerIteration,
        )
    });
    g.finish();
}

criterion_group!(benches, bench_fit, bench_eval, bench_merl);
criterion_main!(benches);
