fn main() {
    use flakelab_core::material::*;
    let o = openpbr_start(
        &flakelab_core::presets::preset("silver-metallic").unwrap().effective,
        &fit_table(&flakelab_core::presets::preset("silver-metallic").unwrap().effective),
    );
    let t = std::time::Instant::now();
    let _ = principled_eval(&o, Distribution::MultiscatterGgx, CyclesCoat::Compensated, [0.0, 0.0, 1.0], [0.3, 0.0, 0.95f64.sqrt()]);
    println!("tables {:.1} ms", t.elapsed().as_secs_f64() * 1e3);
    let t = std::time::Instant::now();
    let n = 100000;
    let mut s = 0.0;
    for i in 0..n {
        s += principled_eval(
            &o,
            Distribution::MultiscatterGgx,
            CyclesCoat::Compensated,
            [0.0, 0.1, 0.99f64.sqrt()],
            [0.3, 0.0001 * i as f64 / n as f64, 0.9],
        )
        .0[0];
    }
    println!("eval {:.0} ns ({s})", t.elapsed().as_secs_f64() * 1e9 / n as f64);
}
