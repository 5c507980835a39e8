use flakelab_core::material::{delta_e_of_brdf, fidelity_geometries_out_of_plane, fit_table};
fn main() {
    let name = std::env::args().nth(1).unwrap();
    let p = flakelab_core::presets::preset(&name).unwrap().effective;
    println!("w {:.4} delta {:.5} eta {:.3} flakes {:?}", p.w, p.delta, p.eta, p.flakes);
    let lut = fit_table(&p);
    for (s, t, ph, wi, wo) in fidelity_geometries_out_of_plane() {
        let (m, r) = (p.eval(wi, wo), lut.eval(wi, wo));
        let de = delta_e_of_brdf(r, m);
        if de > 3.0 {
            println!(
                "σ {s:4.0} Θ {t:5.1} φ {ph:6.1}  view {:5.1}°  ΔE {de:5.2}  model {:.4} {:.4} {:.4}  mat {:.4} {:.4} {:.4}",
                wo[2].acos().to_degrees(),
                m[0],
                m[1],
                m[2],
                r[0],
                r[1],
                r[2]
            );
        }
    }
}
