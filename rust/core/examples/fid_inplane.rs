use flakelab_core::material::{fidelity, fit_table};
fn main() {
    let name = std::env::args().nth(1).unwrap();
    let p = flakelab_core::presets::preset(&name).unwrap().effective;
    println!("w {:.4} delta {:.5}", p.w, p.delta);
    let lut = fit_table(&p);
    let v: Vec<String> = fidelity(&p, &lut).iter().map(|(s, g, d)| format!("{s:.0}/{g:.0}:{d:.2}")).collect();
    println!("{}", v.join(" "));
    println!("aniso_gloss {:?}", lut.aniso_gloss.iter().map(|a| format!("{a:.2}")).collect::<Vec<_>>());
}
