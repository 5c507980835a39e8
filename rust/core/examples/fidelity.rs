use flakelab_core::material::{fidelity, fidelity_out_of_plane, fit_table, stats};
fn main() {
    for (name, _) in flakelab_core::presets::PRESETS {
        let p = flakelab_core::presets::preset(name).unwrap().effective;
        let lut = fit_table(&p);
        let (m1, q1, _) = stats(fidelity(&p, &lut).iter().map(|x| x.2).collect());
        let (m2, q2, _) = stats(fidelity_out_of_plane(&p, &lut));
        println!("{name:<22} in plane {m1:5.2} / {q1:5.2}   out of plane {m2:5.2} / {q2:5.2}");
    }
}
