use flakelab_core::material::{fidelity, fidelity_out_of_plane, fit_table_with, stats, GlossShape};
fn main() {
    let p = flakelab_core::synth::sample_paint();
    for shape in [GlossShape::Round, GlossShape::MirrorCentred] {
        let lut = fit_table_with(&p, shape);
        let (m1, q1, _) = stats(fidelity(&p, &lut).iter().map(|x| x.2).collect());
        let (m2, q2, _) = stats(fidelity_out_of_plane(&p, &lut));
        println!("{shape:?} in {m1:.2}/{q1:.2} out {m2:.2}/{q2:.2}");
    }
}
