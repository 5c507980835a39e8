//! Prints, per preset, the fidelity of the fitted table material against the model at the fidelity
//! geometries (ΔE00 of π·BRDF): median, p95, max in the plane of incidence, median and p95 out of
//! it, median and p95 over a dense in-plane sweep (σ 0–75° and γ −15…110° every 5°, views up to
//! 85° from the normal: 400 geometries, where the test's 33 make the p95 their second and third
//! largest errors), at how many view angles the gloss lobe is mirror-centred and the flakes
//! stretched, what the material reflects of a uniform white world against the model over views
//! 0–88° (the least and the greatest ratio of luminance, [`uniform_world`]), and with --detail
//! every geometry, out of the plane and in it; with --paint FILE the paint file's paint instead of
//! the presets (a refit, a designed paint).
//! Run: cargo run --release --example material_fidelity [-- --detail] [--paint FILE]

use flakelab_core::material::{
    delta_e_of_brdf, fidelity, fidelity_geometries, fidelity_geometries_out_of_plane, fidelity_out_of_plane, fit_table, stats,
    uniform_world, UNIFORM_WORLD_VIEWS_DEG,
};
use flakelab_core::model::Effective;
use flakelab_core::paint::Paint;
use flakelab_core::presets::{preset, PRESETS};

/// ΔE00 of the table against the model over the dense in-plane sweep.
fn dense_in_plane(p: &Effective, lut: &flakelab_core::material::MaterialTable) -> Vec<f64> {
    let mut v = Vec::new();
    for si in 0..=15 {
        for gi in 0..=25 {
            let (s, g) = (5.0 * si as f64, -15.0 + 5.0 * gi as f64);
            let view: f64 = s - g;
            if view.abs() > 85.0 {
                continue;
            }
            let (sr, vr) = (s.to_radians(), view.to_radians());
            let (wi, wo) = ([-sr.sin(), 0.0, sr.cos()], [vr.sin(), 0.0, vr.cos()]);
            v.push(delta_e_of_brdf(lut.eval(wi, wo), p.eval(wi, wo)));
        }
    }
    v
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let detail = args.iter().any(|a| a == "--detail");
    let paints: Vec<(String, Effective)> = match args.iter().position(|a| a == "--paint") {
        Some(i) => {
            let path = args.get(i + 1).expect("--paint needs a paint file");
            let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
            vec![(path.clone(), Paint::from_json(&text, path).unwrap_or_else(|e| panic!("{path}: {e}")).effective)]
        }
        None => PRESETS.iter().map(|(name, _)| (name.to_string(), preset(name).unwrap().effective)).collect(),
    };
    for (name, p) in &paints {
        let p = *p;
        let t0 = std::time::Instant::now();
        let lut = fit_table(&p);
        let fit_ms = t0.elapsed().as_secs_f64() * 1e3;
        let f = fidelity(&p, &lut);
        let (m, p95, max) = stats(f.iter().map(|x| x.2).collect());
        let (mo, qo, _) = stats(fidelity_out_of_plane(&p, &lut));
        let (md, qd, _) = stats(dense_in_plane(&p, &lut));
        let count = |v: &[f64]| v.iter().filter(|&&a| a != 0.0).count();
        let (mirror, stretched) = (count(&lut.aniso_gloss), count(&lut.aniso_flake));
        let ratios: Vec<f64> = UNIFORM_WORLD_VIEWS_DEG
            .iter()
            .map(|&v| uniform_world(|wi, wo| lut.eval(wi, wo), v).luminance() / uniform_world(|wi, wo| p.eval(wi, wo), v).luminance())
            .collect();
        let (lo, hi) = ratios.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &r| (a.min(r), b.max(r)));
        println!(
            "{name:<20} median {m:5.2}  p95 {p95:5.2}  max {max:5.2} | out of plane median {mo:5.2}  p95 {qo:5.2} | dense in plane median {md:5.2}  p95 {qd:5.2} | uniform world {lo:.3}–{hi:.3} | mirror-centred gloss {mirror:2}, stretched flakes {stretched:2} of 32 | table fit {fit_ms:.1} ms"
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
