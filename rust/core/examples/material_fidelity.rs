//! Prints, per preset, the fidelity of the fitted table material against the model at the fidelity
//! geometries (ΔE00 of π·BRDF): median, p95, max in the plane of incidence, median and p95 out of
//! it, at how many view angles the gloss lobe is mirror-centred and the flakes stretched, and with --detail every geometry, out of the plane and in it.
//! Run: cargo run --release --example material_fidelity [-- --detail]

use flakelab_core::material::{
    delta_e_of_brdf, fidelity, fidelity_geometries, fidelity_geometries_out_of_plane, fidelity_out_of_plane, fit_table, stats,
};
use flakelab_core::presets::{preset, PRESETS};

fn main() {
    let detail = std::env::args().any(|a| a == "--detail");
    for (name, _) in PRESETS {
        let p = preset(name).unwrap().effective;
        let t0 = std::time::Instant::now();
        let lut = fit_table(&p);
        let fit_ms = t0.elapsed().as_secs_f64() * 1e3;
        let f = fidelity(&p, &lut);
        let (m, p95, max) = stats(f.iter().map(|x| x.2).collect());
        let (mo, qo, _) = stats(fidelity_out_of_plane(&p, &lut));
        let count = |v: &[f64]| v.iter().filter(|&&a| a != 0.0).count();
        let (mirror, stretched) = (count(&lut.aniso_gloss), count(&lut.aniso_flake));
        println!(
            "{name:<20} median {m:5.2}  p95 {p95:5.2}  max {max:5.2} | out of plane median {mo:5.2}  p95 {qo:5.2} | mirror-centred gloss {mirror:2}, stretched flakes {stretched:2} of 32 | table fit {fit_ms:.1} ms"
        );
        if detail {
            for (s, t, ph, wi, wo) in fidelity_geometries_out_of_plane() {
                let (a, b) = (lut.eval(wi, wo), p.eval(wi, wo));
                let terms = p.terms(wi, wo);
                println!(
                    "   σ {s:4} Θ {t:5.1} φ {ph:6.1} ϑ {:4.1}  ΔE {:6.2}   material {:.4} {:.4} {:.4}   model {:.4} {:.4} {:.4} (gloss {:.4})",
                    wo[2].acos().to_degrees(),
                    delta_e_of_brdf(a, b),
                    a[0], a[1], a[2], b[0], b[1], b[2], terms.gloss
                );
            }
            for ((s, g, de), (_, _, wi, wo)) in f.iter().zip(fidelity_geometries()) {
                let (a, b) = (lut.eval(wi, wo), p.eval(wi, wo));
                println!(
                    "   σ {s:4} γ {g:5}  ΔE {de:6.2}   material {:.4} {:.4} {:.4}   model {:.4} {:.4} {:.4}",
                    a[0], a[1], a[2], b[0], b[1], b[2]
                );
            }
        }
    }
}
