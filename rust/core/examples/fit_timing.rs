//! Times the default fit on measurement files (best of 10 batches of 20): `cargo run --release --example fit_timing -- FILE...`
use flakelab_core::fit::{fit, FitOptions};
use flakelab_core::measurement::{read_measurement, ReadOptions};
use std::time::Instant;

fn main() {
    for path in std::env::args().skip(1) {
        let m = match read_measurement(&path, ReadOptions::default()) {
            Ok(m) => m,
            Err(e) => {
                eprintln!("{e}");
                continue;
            }
        };
        // The best of 10 batches of 20 fits (a shared machine's noise only ever adds time).
        let mut us = f64::INFINITY;
        let mut last = None;
        for _ in 0..10 {
            let t = Instant::now();
            for _ in 0..20 {
                last = Some(fit(&m.samples, FitOptions::default()));
            }
            us = us.min(t.elapsed().as_secs_f64() / 20.0 * 1e6);
        }
        match last {
            Some(Ok(r)) => println!("{path}: {us:.0} µs, {} iterations, log RMS {:.4}", r.report.iterations, r.report.log_rms),
            Some(Err(e)) => println!("{path}: {us:.0} µs, error {e}"),
            None => {}
        }
    }
}
