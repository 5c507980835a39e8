//! Prints, per preset, the standard-material exports' error against the model through the core's
//! Principled BSDF reference (Blender 4.5+, Multiscatter GGX): ΔE00 median / p95 at the fidelity
//! geometries, in the plane of incidence and out of it, for the fit's start (the export before it
//! was fitted) and for the fitted OpenPBR and UsdPreviewSurface parameters, with the fit's time.
//! Cycles' own renders of the same parameters are measured by `blender_tests/test_exports_fit.py`.
//! Run: cargo run --release --example export_fit [-- --parameters] [-- --detail] [-- --bound]

use flakelab_core::material::delta_e_of_brdf;
use flakelab_core::material::{
    fidelity_geometries, fidelity_geometries_out_of_plane, fit_table, openpbr, openpbr_start, principled_eval, stats, usd_preview,
    CyclesCoat, Distribution, OpenPbr,
};
use flakelab_core::model::Effective;
use flakelab_core::presets::{preset, PRESETS};

fn error(p: &Effective, o: &OpenPbr) -> (f64, f64, f64, f64) {
    let de = |wi, wo| delta_e_of_brdf(principled_eval(o, Distribution::MultiscatterGgx, CyclesCoat::Compensated, wi, wo), p.eval(wi, wo));
    let (m, q, _) = stats(fidelity_geometries().into_iter().map(|(_, _, wi, wo)| de(wi, wo)).collect());
    let (mo, qo, _) = stats(fidelity_geometries_out_of_plane().into_iter().map(|(_, _, _, wi, wo)| de(wi, wo)).collect());
    (m, q, mo, qo)
}

/// `--bound`: the lower bound of what a Principled BSDF can do on each preset — fitted at the
/// fidelity geometries themselves (in plane), from the start and 24 random starts, the best kept.
/// A diagnostic of the standard's reach, not the export (which never sees those geometries).
fn bound() {
    use flakelab_core::material::{fit_standard, Standard, Target};
    println!("the best Principled BSDF at the in-plane fidelity geometries (fitted there), ΔE00 median / p95");
    for (name, _) in PRESETS {
        let p = preset(name).unwrap().effective;
        let lut = fit_table(&p);
        let target = Target::of(fidelity_geometries().into_iter().map(|(_, _, wi, wo)| (wi, wo)).collect(), |wi, wo| p.eval(wi, wo));
        let start = openpbr_start(&p, &lut);
        let mut rng = flakelab_core::random::SplitMix64(7);
        let mut best = fit_standard(&target, Standard::OpenPbr, &start);
        for _ in 0..24 {
            let mut u = || rng.uniform();
            let s = OpenPbr {
                base_color: [u(), u(), u()],
                base_metalness: u(),
                specular_color: [u(), u(), u()],
                specular_roughness: 0.05 + 0.9 * u(),
                coat_color: [u(), u(), u()],
                ..start
            };
            let f = fit_standard(&target, Standard::OpenPbr, &s);
            if f.fit_median + f.fit_p95 / 5.0 < best.fit_median + best.fit_p95 / 5.0 {
                best = f;
            }
        }
        println!("{name:<20} {:5.2} / {:5.2}", best.fit_median, best.fit_p95);
    }
}

fn main() {
    if std::env::args().any(|a| a == "--bound") {
        return bound();
    }
    let show = std::env::args().any(|a| a == "--parameters");
    println!("ΔE00 median / p95 at the fidelity geometries, in plane | out of plane; the Principled BSDF reference (4.5+)");
    for (name, _) in PRESETS {
        let p = preset(name).unwrap().effective;
        let lut = fit_table(&p);
        let start = openpbr_start(&p, &lut);
        let t0 = std::time::Instant::now();
        let fit = openpbr(&p, &lut);
        let t_openpbr = t0.elapsed().as_secs_f64() * 1e3;
        let t0 = std::time::Instant::now();
        let usd = usd_preview(&p, &lut);
        let t_usd = t0.elapsed().as_secs_f64() * 1e3;
        let (a, b, c) = (error(&p, &start), error(&p, &fit.parameters), error(&p, &usd.parameters));
        println!(
            "{name:<20} start {:5.2} / {:5.2} | {:5.2} / {:5.2}   OpenPBR {:5.2} / {:5.2} | {:5.2} / {:5.2} ({t_openpbr:4.0} ms)   USD {:5.2} / {:5.2} | {:5.2} / {:5.2} ({t_usd:4.0} ms)",
            a.0, a.1, a.2, a.3, b.0, b.1, b.2, b.3, c.0, c.1, c.2, c.3
        );
        if std::env::args().any(|a| a == "--detail") {
            detail(&p, &fit.parameters);
        }
        if show {
            let st = stats(flakelab_core::material::Target::of_paint(&p).delta_e(&start));
            println!(
                "    fit geometries: start {:.2} / {:.2}, OpenPBR {:.2} / {:.2}, USD {:.2} / {:.2}\n    OpenPBR {:?}\n    USD     {:?}",
                st.0, st.1, fit.fit_median, fit.fit_p95, usd.fit_median, usd.fit_p95, fit.parameters, usd.parameters
            );
        }
    }
}

fn detail(p: &Effective, o: &OpenPbr) {
    use flakelab_core::instrument::lab_of_reflectance;
    for (s, g, wi, wo) in fidelity_geometries() {
        let a = principled_eval(o, Distribution::MultiscatterGgx, CyclesCoat::Compensated, wi, wo);
        let b = p.eval(wi, wo);
        let (la, lb) = (lab_of_reflectance(a * std::f64::consts::PI), lab_of_reflectance(b * std::f64::consts::PI));
        println!(
            "   σ {s:4} γ {g:5}  ΔE {:6.2}  L* {:6.1} vs model {:6.1}  a,b {:5.1},{:5.1} vs {:5.1},{:5.1}",
            delta_e_of_brdf(a, b),
            la.l,
            lb.l,
            la.a,
            la.b,
            lb.a,
            lb.b
        );
    }
}
