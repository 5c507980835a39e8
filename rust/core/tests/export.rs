//! The standard exports' parameters against independent expectations. The fit: known Principled
//! parameters recovered, and every preset's fit nearer the model than its start. The start (the
//! export before it was fitted, `openpbr_start`): the directional albedos
//! of the shade (a closed form in the Fresnel transmittance, integrated here with its own
//! Fresnel and a midpoint rule) and of the flakes (a brute-force 2D quadrature of the model over
//! the hemisphere), the metalness of paints without flakes or without shade, and the coat's
//! roughness against the Gaussian–Beckmann correspondence α = w/√2 (README "Exports").

use flakelab_core::material::{albedos_at_normal_view, fit_table, openpbr_start};
use flakelab_core::model::Effective;
use flakelab_core::rgb::Rgb;
use std::f64::consts::{FRAC_PI_2, PI};

/// Unpolarised Fresnel reflectance of a dielectric of index `eta` seen from air, written out
/// here (not the core's `fresnel`).
fn fresnel(cos_i: f64, eta: f64) -> f64 {
    let sin_t2 = (1.0 - cos_i * cos_i) / (eta * eta);
    let cos_t = (1.0 - sin_t2).sqrt();
    let rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    let rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    0.5 * (rs * rs + rp * rp)
}

/// The shade's directional albedo per unit a_eff for a viewer along the normal: the shade term
/// a (1 − F(θi))(1 − F(0))/π (the paper's substrate term with the README's 1/π) integrated
/// over the hemisphere, 2 (1 − F(0)) ∫ (1 − F(θ)) cos θ sin θ dθ, midpoint rule of 200 000 steps.
fn shade_albedo_per_a(eta: f64) -> f64 {
    let n = 200_000;
    let h = FRAC_PI_2 / n as f64;
    let integral: f64 = (0..n).map(|k| (k as f64 + 0.5) * h).map(|t| (1.0 - fresnel(t.cos(), eta)) * t.cos() * t.sin() * h).sum();
    2.0 * (1.0 - fresnel(1.0, eta)) * integral
}

#[test]
fn a_paint_without_flakes_exports_as_a_dielectric_with_the_shade_s_albedo() {
    for eta in [1.4, 1.5, 1.6] {
        let a = Rgb([0.3, 0.1, 0.05]);
        let p = Effective::new(a, Rgb::ZERO, 6f64.to_radians().powi(2), eta, 0.05).unwrap();
        let o = openpbr_start(&p, &fit_table(&p));
        assert_eq!(o.base_metalness, 0.0, "metalness of a flake-free paint (η {eta})");
        let want = shade_albedo_per_a(eta);
        for c in 0..3 {
            // 1e-10: the reference's midpoint rule is off by about h²/24·|∫f''|/∫f (h = 7.9e-6:
            // 5e-12), which is what is measured (5.4e-12 at every η).
            let got = o.base_color[c] / a[c];
            assert!((got / want - 1.0).abs() < 1e-10, "base_color[{c}]/a_eff at η {eta}: {got} against the shade's albedo {want}");
        }
        assert_eq!(o.coat_ior, eta, "coat IOR is the binder's index");
        assert_eq!(
            (o.base_weight, o.coat_weight, o.specular_weight, o.coat_color),
            (1.0, 1.0, 0.0, [1.0; 3]),
            "base, coat and specular weights and the coat colour (η {eta})"
        );
    }
}

#[test]
fn the_shade_albedo_is_the_closed_form_beside_sharp_flakes_and_a_black_paint_is_no_metal() {
    // The shade beside sharp flakes (1°): both terms from the same nodes.
    let a = Rgb([0.3, 0.1, 0.05]);
    let p = Effective::new(a, Rgb([0.2, 0.1, 0.05]), 1f64.to_radians().powi(2), 1.5, 0.05).unwrap();
    let (_, shade) = albedos_at_normal_view(&p);
    let want = shade_albedo_per_a(1.5);
    for c in 0..3 {
        // 1e-10 as above (5.4e-12 measured): the shade term does not depend on the flakes.
        assert!((shade[c] / a[c] / want - 1.0).abs() < 1e-10, "shade albedo[{c}] beside 1° flakes: {} against {want}", shade[c] / a[c]);
    }
    // Nothing reflects: no metal (and no 0/0).
    let black = Effective::new(Rgb::ZERO, Rgb::ZERO, 0.01, 1.5, 0.05).unwrap();
    let o = openpbr_start(&black, &fit_table(&black));
    assert_eq!((o.base_metalness, o.base_color), (0.0, [0.0; 3]), "metalness and base colour of a black paint");
}

#[test]
fn a_paint_without_shade_exports_as_a_metal_with_the_flakes_albedo() {
    let r = Rgb([0.2, 0.12, 0.05]);
    // 0.2°: the sharpest population the default fit allows; its lobe is 0.01 rad wide in θi.
    for spread_deg in [0.2f64, 1.0, 6.0, 15.0] {
        let p = Effective::new(Rgb::ZERO, r, spread_deg.to_radians().powi(2), 1.5, 0.05).unwrap();
        let o = openpbr_start(&p, &fit_table(&p));
        assert_eq!(o.base_metalness, 1.0, "metalness of a shade-free paint (√δ {spread_deg}°)");
        // Brute force: ∫ f cos θi dω over the hemisphere on a (θ, φ) midpoint grid fine enough for
        // the lobe (2000 × 64 cells, 20 000 × 8 for 0.2°; the integrand is symmetric in φ when
        // wo = n, so φ checks the core's symmetry argument too).
        let (nt, np) = (if spread_deg < 0.5 { 20000 } else { 2000 }, if spread_deg < 0.5 { 8 } else { 64 });
        let mut want = Rgb::ZERO;
        for i in 0..nt {
            let t = (i as f64 + 0.5) * FRAC_PI_2 / nt as f64;
            for j in 0..np {
                let phi = (j as f64 + 0.5) * 2.0 * PI / np as f64;
                let wi = [t.sin() * phi.cos(), t.sin() * phi.sin(), t.cos()];
                let d_omega = t.sin() * (FRAC_PI_2 / nt as f64) * (2.0 * PI / np as f64);
                want = want + p.terms(wi, [0.0, 0.0, 1.0]).glitter * (t.cos() * d_omega);
            }
        }
        let (flakes, shade) = albedos_at_normal_view(&p);
        assert_eq!(shade, Rgb::ZERO, "shade albedo of a shade-free paint (√δ {spread_deg}°)");
        for c in 0..3 {
            // 3e-5: the midpoint grid's own error, measured 9.4e-6 at 1°, 2.3e-6 at 0.2°, 2.7e-7
            // at 6° and 7e-8 at 15°.
            assert!((flakes[c] / want[c] - 1.0).abs() < 3e-5, "flake albedo[{c}] at √δ {spread_deg}°: {} against {}", flakes[c], want[c]);
            // The same number: the base colour is the flakes' albedo (no shade) capped at 1;
            // 1e-12 leaves room for f64 rounding of a sum with a zero shade (measured: equal).
            assert!(
                (o.base_color[c] - flakes[c].min(1.0)).abs() < 1e-12,
                "base_color[{c}] {} vs the flake albedo {} at √δ {spread_deg}°",
                o.base_color[c],
                flakes[c]
            );
        }
    }
}

#[test]
fn the_coat_roughness_follows_the_gloss_width() {
    // A Gaussian lobe e^{(cos Θ − 1)/w²} about the mirror is, near normal view, Beckmann's
    // e^{−tan²θh/α²} with Θ ≈ 2θh: α = w/√2; OpenPBR's roughness is √α.
    for w in [0.01, 0.02, 0.05, 0.1] {
        let p = Effective::new(Rgb([0.2, 0.2, 0.2]), Rgb([0.1, 0.1, 0.1]), 0.01, 1.5, w).unwrap();
        let o = openpbr_start(&p, &fit_table(&p));
        let want = (w / 2f64.sqrt()).sqrt();
        // 1 %: the table's fit picks the gloss α from the multiples 0.6–2.1 of w/√2 (SG in
        // material/table.rs), whose nearest other choice, 0.85, is 8 % off in √α; so 1 % tells
        // that the fit chose α = w/√2 at normal view (measured: exactly, at every w).
        assert!((o.coat_roughness / want - 1.0).abs() < 0.01, "coat roughness at w {w}: {} against √(w/√2) = {want}", o.coat_roughness);
    }
}

#[test]
fn exr_header_text_keeps_latin_1_and_replaces_the_rest() {
    // EXR text attributes are bytes: Latin-1 (up to U+00FF) is kept, anything above becomes '?'.
    use flakelab_core::material::{read_table_exr, write_table_exr};
    let p = Effective::new(Rgb([0.2, 0.1, 0.05]), Rgb([0.1, 0.1, 0.1]), 0.01, 1.5, 0.05).unwrap();
    let path = std::env::temp_dir().join(format!("flakelab_exr_text_{}.exr", std::process::id())).to_string_lossy().to_string();
    write_table_exr(&fit_table(&p), &path, &[("source", "ÿ Ā € é".to_string())]).unwrap();
    let (attrs, _) = read_table_exr(&path).unwrap();
    std::fs::remove_file(&path).ok();
    let source = attrs.iter().find(|(k, _)| k == "flakelab:source").map(|(_, v)| v.clone());
    assert_eq!(source.as_deref(), Some("ÿ ? ? é"), "{attrs:?}");
}

/// A Principled BSDF of known parameters, its values at the fit geometries as the target: the
/// fit from a start away from them finds them again (the fitting machinery, independent of the
/// model it is usually pointed at).
#[test]
fn the_export_fit_recovers_known_principled_parameters() {
    use flakelab_core::material::{fit_geometries, fit_standard, principled_eval, CyclesCoat, Distribution, OpenPbr, Standard, Target};
    let truth = OpenPbr {
        base_weight: 1.0,
        base_color: [0.55, 0.35, 0.2],
        base_metalness: 0.6,
        specular_weight: 0.0,
        specular_color: [0.8, 0.9, 1.0],
        specular_roughness: 0.35,
        specular_ior: 1.5,
        coat_weight: 1.0,
        coat_ior: 1.5,
        coat_roughness: 0.12,
        coat_color: [0.95, 0.9, 0.8],
    };
    let target =
        Target::of(fit_geometries(), |wi, wo| principled_eval(&truth, Distribution::MultiscatterGgx, CyclesCoat::Compensated, wi, wo));
    let start = OpenPbr {
        base_color: [0.4, 0.4, 0.4],
        base_metalness: 0.3,
        specular_color: [1.0; 3],
        specular_roughness: 0.2,
        coat_roughness: 0.1,
        coat_color: [1.0; 3],
        ..truth
    };
    let fit = fit_standard(&target, Standard::OpenPbr, &start);
    let got = fit.parameters;
    // 1e-6 absolute on every parameter and ΔE00 below 1e-6 at every fit geometry: the target is in
    // the family, so only the optimiser's stopping rule is left (measured: 8e-10 and 3e-9).
    let pairs = [
        ("metalness", got.base_metalness, truth.base_metalness),
        ("roughness", got.specular_roughness, truth.specular_roughness),
        ("coat roughness", got.coat_roughness, truth.coat_roughness),
    ];
    for (what, g, t) in pairs.into_iter().chain((0..3).flat_map(|c| {
        [
            ("base colour", got.base_color[c], truth.base_color[c]),
            ("specular colour", got.specular_color[c], truth.specular_color[c]),
            ("coat colour", got.coat_color[c], truth.coat_color[c]),
        ]
    })) {
        assert!((g - t).abs() < 1e-6, "{what}: {g} against {t}");
    }
    assert!(
        fit.fit_p95 < 1e-6 && fit.fit_median < 1e-6,
        "ΔE00 of the recovered parameters: median {}, p95 {}",
        fit.fit_median,
        fit.fit_p95
    );
    assert_eq!((got.coat_ior, got.specular_weight, got.coat_weight), (1.5, 0.0, 1.0), "what OpenPBR's fit holds");
}

/// The fitted exports of every preset are nearer the model at the fit geometries than their
/// start (the export before it was fitted), and keep what the standard fixes.
#[test]
fn the_fitted_exports_are_nearer_the_model_than_their_start() {
    use flakelab_core::material::{openpbr, usd_preview, Target};
    use flakelab_core::presets::{preset, PRESETS};
    for (name, _) in PRESETS {
        let p = preset(name).unwrap().effective;
        let lut = fit_table(&p);
        let target = Target::of_paint(&p);
        let mean = |v: Vec<f64>| v.iter().sum::<f64>() / v.len() as f64;
        let start_de = target.delta_e(&openpbr_start(&p, &lut));
        let (start_mean, start_p95) = (mean(start_de.clone()), flakelab_core::material::stats(start_de).1);
        let fit = openpbr(&p, &lut);
        let fit_mean = mean(target.delta_e(&fit.parameters));
        // The fit (least squares of the ΔE00 terms under a soft-L1 loss) lowers the fit
        // geometries' mean ΔE00 and their p95, measured: the mean by 1.16× (dark grey) to 2.35×
        // (pearl), the p95 by 1.26× (dark grey) to 2.85× (yellow); 1.1× fails a fit that does
        // little. Its median may rise (blue: 4.99 → 5.71, for a p95 of 21 instead of 44).
        assert!(
            fit.fit_p95 * 1.1 < start_p95 && fit_mean * 1.1 < start_mean,
            "{name}: fitted mean {fit_mean} / p95 {} against the start's {start_mean} / {start_p95}",
            fit.fit_p95,
        );
        assert_eq!(
            (fit.parameters.coat_ior, fit.parameters.coat_weight, fit.parameters.specular_weight),
            (p.eta, 1.0, 0.0),
            "{name}: the binder's coat"
        );
        let usd = usd_preview(&p, &lut).parameters;
        assert_eq!(
            (usd.coat_ior, usd.coat_color, usd.specular_color),
            (1.5, [1.0; 3], [1.0; 3]),
            "{name}: UsdPreviewSurface's fixed coat and tint"
        );
        assert!((1.0..=2.5).contains(&usd.specular_ior), "{name}: the USD base's ior {}", usd.specular_ior);
    }
}
