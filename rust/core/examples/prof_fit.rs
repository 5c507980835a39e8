use flakelab_core::fit::{fit, FitOptions};
use flakelab_core::synth::paper_grid_measurement;
use flakelab_core::{Effective, Rgb};
fn main() {
    let n: usize = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(200);
    let samples = match std::env::args().nth(2) {
        Some(path) => flakelab_core::measurement::read_measurement(&path, Default::default()).unwrap().samples,
        None => {
            let p = Effective::new(Rgb([0.30, 0.08, 0.05]), Rgb([0.20, 0.12, 0.05]), 6f64.to_radians().powi(2), 1.5, 0.05).unwrap();
            paper_grid_measurement(&p, 0.01, 1).samples
        }
    };
    let t = std::time::Instant::now();
    let mut it = 0;
    for _ in 0..n {
        let r = fit(&samples, FitOptions::default()).unwrap();
        it = r.report.iterations;
    }
    eprintln!("{} samples, {:.3} ms per fit, iterations {}", samples.len(), t.elapsed().as_secs_f64() * 1e3 / n as f64, it);
}
