//! The material's pieces against closed forms: Cycles' Beckmann shadowing against the exact
//! Beckmann Λ, and the fidelity geometries against their definitions (README "The Blender
//! material").

use flakelab_core::material::{
    beckmann, fidelity, fidelity_geometries, fidelity_geometries_out_of_plane, fidelity_out_of_plane, fit_table, stats, uniform_world,
    UNIFORM_WORLD_VIEWS_DEG,
};
use flakelab_core::presets::{preset, PRESETS};
use flakelab_core::rgb::Rgb;
use flakelab_core::Effective;
use std::f64::consts::PI;

mod common;
use common::erf;

/// Smith's Λ of the Beckmann distribution, exactly: (erf(a) − 1)/2 + e^{−a²}/(2a√π).
fn lambda_exact(a: f64) -> f64 {
    0.5 * (erf(a) - 1.0) + (-a * a).exp() / (2.0 * a * PI.sqrt())
}

#[test]
fn beckmann_shadowing_follows_the_exact_smith_lambda() {
    // G₂ = f · 4 cos σ cos ϑ / D recovered from the BSDF, against 1/(1 + Λ(wi) + Λ(wo)) with the
    // exact Λ at a = 1/(α tan θ). The rational fit Cycles uses (and the reference copies) is
    // within 1 % of it in G₂ (measured 2.9e-3); without shadowing (Λ = 0) G₂ would be
    // 1, 5 % and more off at these grazing angles.
    let mut worst: f64 = 0.0;
    for (alpha, ti, to) in [(0.3f64, 80f64, 75f64), (0.5, 70.0, 60.0), (0.2, 85.0, 80.0), (0.4, 60.0, 82.0)] {
        let (ti, to) = (ti.to_radians(), to.to_radians());
        let wi = [-ti.sin(), 0.0, ti.cos()];
        let wo = [to.sin() * 0.6, to.sin() * 0.8, to.cos()];
        let h = [wi[0] + wo[0], wi[1] + wo[1], wi[2] + wo[2]];
        let ch = h[2] / (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt();
        let tan2 = (1.0 - ch * ch) / (ch * ch);
        let d = (-tan2 / (alpha * alpha)).exp() / (PI * alpha * alpha * ch.powi(4));
        let g2 = beckmann(wi, wo, alpha) * 4.0 * wi[2] * wo[2] / d;
        let lam = |t: f64| {
            let a = 1.0 / (alpha * t.tan());
            if a > 10.0 {
                0.0
            } else {
                lambda_exact(a)
            }
        };
        let want = 1.0 / (1.0 + lam(ti) + lam(to));
        worst = worst.max((g2 / want - 1.0).abs());
        assert!(
            (g2 / want - 1.0).abs() < 0.01,
            "Beckmann G₂ at α {alpha}, θ {:.0}°/{:.0}°: {g2} vs exact Smith {want}",
            ti.to_degrees(),
            to.to_degrees()
        );
        assert!(1.0 / want - 1.0 > 0.05, "the test's geometry must be shadowed: exact 1 + Λ + Λ = {}", 1.0 / want);
    }
    eprintln!("Beckmann G₂ vs exact Smith: worst relative difference {worst:.2e}");
}

fn angle(u: [f64; 3], v: [f64; 3]) -> f64 {
    (u[0] * v[0] + u[1] * v[1] + u[2] * v[2]).clamp(-1.0, 1.0).acos().to_degrees()
}

#[test]
fn fidelity_geometries_are_their_definitions() {
    // In plane: σ 0–75° in 15° steps × aspecular γ −15°, 15°, 25°, 45°, 75°, 110°, the viewer
    // at signed polar σ − γ, kept where |σ − γ| < 90°: 33 geometries. The light at polar σ, the
    // viewer |γ| from the mirror direction, both in the x–z plane.
    let g = fidelity_geometries();
    let want: Vec<(f64, f64)> = [0.0, 15.0, 30.0, 45.0, 60.0, 75.0]
        .iter()
        .flat_map(|&s| [-15.0, 15.0, 25.0, 45.0, 75.0, 110.0].iter().map(move |&y| (s, y)))
        .filter(|(s, y): &(f64, f64)| (s - y).abs() < 90.0)
        .collect();
    assert_eq!(g.iter().map(|x| (x.0, x.1)).collect::<Vec<_>>(), want, "in-plane fidelity geometries (σ, γ)");
    assert_eq!(g.len(), 33, "in-plane fidelity geometries");
    for (s, y, wi, wo) in &g {
        let mirror = [-wi[0], -wi[1], wi[2]];
        // f64 rounding of sin/cos and acos (measured ≤ 2e-6° near the normal, where acos is steep).
        assert!((angle(*wi, [0.0, 0.0, 1.0]) - s).abs() < 1e-5 && wi[1] == 0.0, "σ {s}: light {wi:?}");
        assert!((angle(*wo, mirror) - y.abs()).abs() < 1e-5 && wo[1] == 0.0, "σ {s}, γ {y}: viewer {wo:?} vs mirror {mirror:?}");
        assert!((angle(*wo, [0.0, 0.0, 1.0]) - (s - y).abs()).abs() < 1e-5, "σ {s}, γ {y}: viewer's polar angle");
    }
    // Out of plane: σ 15–75° × Θ 3°, 8°, 15°, 25°, 40° from the mirror × rotations 45°, 90°, 135°
    // about it, kept where the view is over 5° above the horizon, then the four instrument
    // geometries (illumination, aspecular, azimuth).
    let o = fidelity_geometries_out_of_plane();
    let mut want = Vec::new();
    for s in [15.0f64, 30.0, 45.0, 60.0, 75.0] {
        for t in [3.0f64, 8.0, 15.0, 25.0, 40.0] {
            for ph in [45.0f64, 90.0, 135.0] {
                // The viewer Θ from the mirror, turned by φ about it: its height above the surface.
                let z = t.to_radians().cos() * s.to_radians().cos() + t.to_radians().sin() * ph.to_radians().cos() * s.to_radians().sin();
                if z > 5f64.to_radians().sin() {
                    want.push((s, t, ph));
                }
            }
        }
    }
    want.extend([(45.0, 25.0, 90.0), (45.0, 60.0, 125.3), (15.0, 38.3, 43.0), (15.0, 46.9, 104.5)]);
    assert_eq!(o.iter().map(|x| (x.0, x.1, x.2)).collect::<Vec<_>>(), want, "out-of-plane fidelity geometries (σ, Θ, φ)");
    for (s, t, ph, wi, wo) in &o[..o.len() - 4] {
        let mirror = [-wi[0], -wi[1], wi[2]];
        assert!((angle(*wi, [0.0, 0.0, 1.0]) - s).abs() < 1e-5, "σ {s}: light {wi:?}");
        assert!((angle(*wo, mirror) - t).abs() < 1e-5, "σ {s}, Θ {t}, φ {ph}: viewer {wo:?} vs mirror {mirror:?}");
        assert!(wo[1] != 0.0, "σ {s}, Θ {t}, φ {ph}: the viewer is out of the plane of incidence");
    }
}

#[test]
fn the_uniform_world_quadrature_integrates_closed_forms() {
    // A Lambertian 1/π reflects 1; a sharp lobe about the mirror direction, e^{(cos Θ − 1)/w²}
    // / (2π w²) with cos σ ≈ cos ϑ over it, reflects cos ϑ (w = 0.01, 0.57°: the quadrature's
    // nodes near Θ = 0 resolve it).
    for view in [0.0f64, 40.0, 70.0, 86.0] {
        let l = uniform_world(|_, _| Rgb::splat(1.0 / PI), view)[0];
        assert!((l - 1.0).abs() < 2e-3, "Lambertian at {view}°: {l}");
    }
    for view in [0.0f64, 30.0, 60.0] {
        let w: f64 = 0.01;
        let lobe = |wi: [f64; 3], wo: [f64; 3]| {
            let cos_spec = -wi[0] * wo[0] - wi[1] * wo[1] + wi[2] * wo[2];
            Rgb::splat(((cos_spec - 1.0) / (w * w)).exp() / (2.0 * PI * w * w))
        };
        let got = uniform_world(lobe, view)[0];
        let want = view.to_radians().cos();
        assert!((got / want - 1.0).abs() < 0.01, "a sharp lobe at {view}°: {got} vs cos ϑ {want}");
    }
}

#[test]
fn the_material_reflects_a_uniform_world_as_the_model_at_every_view() {
    // What an environment-lit render shows where its world is smooth: the table's closures
    // against the model, ∫ f cos σ dωi, at views from the normal to 88° (a silhouette's). The
    // fit's probes used to miss a sharp gloss lobe (silver, red, dark grey: w < 1°) at grazing
    // views, where the table reflected 0.34–0.69 of the model's light at 75–87° and 136–160×
    // at 84–87° (a glowing rim); now within 1–7 % for every preset (measured: 0.93–1.02).
    for (name, _) in PRESETS {
        let p = preset(name).unwrap().effective;
        assert_uniform_world(name, &p, &fit_table(&p), 0.9..1.06);
    }
}

/// The table fitted to `p`, after checking that it meets the presets' bar (ΔE00 median ≤ 1.6,
/// p95 ≤ 11) in the plane and out of it; `what` names the paint in the printed figures.
fn fitted_within_the_bar(what: &str, p: &Effective) -> flakelab_core::material::MaterialTable {
    let lut = fit_table(p);
    let (median, p95, _) = stats(fidelity(p, &lut).iter().map(|x| x.2).collect());
    let (median_out, p95_out, _) = stats(fidelity_out_of_plane(p, &lut));
    eprintln!("{what}: in plane {median:.2} / {p95:.2}, out of it {median_out:.2} / {p95_out:.2}");
    assert!(median <= 1.6 && p95 <= 11.0, "{what}, in the plane: median {median:.2}, p95 {p95:.2}");
    assert!(median_out <= 1.6 && p95_out <= 11.0, "{what}, out of the plane: median {median_out:.2}, p95 {p95_out:.2}");
    lut
}

/// Whether the table reflects a uniform world within `range` of the model's light at every view.
fn assert_uniform_world(what: &str, p: &Effective, lut: &flakelab_core::material::MaterialTable, range: std::ops::Range<f64>) {
    for view in UNIFORM_WORLD_VIEWS_DEG {
        let (a, b) = (uniform_world(|wi, wo| lut.eval(wi, wo), view), uniform_world(|wi, wo| p.eval(wi, wo), view));
        let r = a.luminance() / b.luminance();
        assert!(range.contains(&r), "{what} at {view}°: the material reflects {r:.3} of the model's light");
    }
}

/// A paint of three flake populations spread over 9× in √δ: the red metallic's published BRDF
/// as the default fit finds it and the design projects it into the limits (η 1.40, w 0.42°,
/// populations 0.99°, 2.49°, 8.63°; `rust/bindings/bench/preset_refit.py` fits it). A narrow
/// and a broad flake lobe at a fixed 2.2× apart in roughness cannot span that: the table read
/// ΔE00 median / p95 2.31 / 6.39 in the plane, 4.28 / 13.5 out of it. With the broad lobe's
/// roughness fitted per view angle for a paint of several populations: 1.21 / 4.36 and 2.70 /
/// 12.3; with the sharp flake lobe for the 0.99° population (1.4° in air, below the probes'
/// 2° spacing) and its energy fitted: 1.27 / 4.17 and 1.27 / 5.77. The material must meet the
/// bar of the presets (median ≤ 1.6, p95 ≤ 11) in the plane and out of it.
#[test]
fn the_material_follows_a_paint_of_three_flake_populations() {
    let pops = [
        (0.992f64.to_radians().powi(2), Rgb([0.0513, 0.0089, 0.0058])),
        (2.489f64.to_radians().powi(2), Rgb([0.0434, 0.0091, 0.0060])),
        (8.628f64.to_radians().powi(2), Rgb([0.0451, 0.0092, 0.0061])),
    ];
    let p = Effective::with_populations(Rgb([0.0150, 0.0029, 0.0025]), &pops, 1.4, 0.00736).unwrap();
    fitted_within_the_bar("three populations", &p);
}

/// A paint whose sharpest flake population is a peak no probe resolves: Polaris Silber as the
/// default fit finds it (`preset_refit.py`, the silver preset's source: η 1.40, w 5.25°,
/// populations 0.19°, 2.64°, 5.22°). Without a lobe of its own the 0.19° population's light had
/// nowhere to go: the table read ΔE00 1.34 / 4.84 in the plane and 2.20 / 7.91 out of it, and
/// reflected a uniform world at 0.92–0.98 of the model's. With the sharp flake lobe and its
/// energy fitted: 0.74 / 5.79 and 1.57 / 7.88, and 0.976–1.001 (measured).
#[test]
fn the_material_holds_a_flake_population_sharper_than_its_probes() {
    let pops = [
        (0.187f64.to_radians().powi(2), Rgb([0.0099, 0.0161, 0.0187])),
        (2.640f64.to_radians().powi(2), Rgb([0.1072, 0.1066, 0.1342])),
        (5.217f64.to_radians().powi(2), Rgb([0.0885, 0.1127, 0.1189])),
    ];
    let p = Effective::with_populations(Rgb([0.0721, 0.0828, 0.0934]), &pops, 1.4, 0.09169).unwrap();
    let lut = fitted_within_the_bar("a 0.19° population", &p);
    assert!(lut.sharp.iter().any(|c| c.luminance() > 0.0), "the sharp flake lobe is used");
    assert_uniform_world("a 0.19° population", &p, &lut, 0.96..1.03);
}

/// A design move that narrows or widens the sharpest flake population carries it across the
/// bound of the sharp flake lobe (η√δ₁ = 4° in air): the material meets the presets' bar on
/// either side and at the bound. Before the bound was 4°, at 2° (only what the probes do not
/// resolve), the populations (s, 2.5°, 8.6°) measured an out-of-plane median of 1.71 at s = 1.44°
/// and 1.68 at 1.59°, and 1.75 in the plane at 2.18°.
#[test]
fn the_material_follows_the_sharpest_population_across_the_sharp_lobes_bound() {
    let red = [Rgb([0.0513, 0.0089, 0.0058]), Rgb([0.0434, 0.0091, 0.0060]), Rgb([0.0451, 0.0092, 0.0061])];
    let cases = [
        (0.7, 2.5, 8.6),
        (1.0, 2.5, 8.6),
        (1.44, 2.5, 8.6),
        (1.6, 2.5, 8.6),
        (2.0, 2.5, 8.6),
        (2.2, 2.5, 8.6),
        (2.8, 5.0, 12.0),
        (2.95, 5.0, 12.0),
        (3.2, 5.0, 12.0),
    ];
    for (s, b, c) in cases {
        let spreads = [s, b, c];
        let pops: Vec<(f64, Rgb)> = spreads.iter().zip(red).map(|(d, r): (&f64, Rgb)| (d.to_radians().powi(2), r)).collect();
        let p = Effective::with_populations(Rgb([0.0150, 0.0029, 0.0025]), &pops, 1.4, 0.00736).unwrap();
        let lut = fitted_within_the_bar(&format!("populations {s}°, {b}°, {c}°"), &p);
        let lobe = lut.sharp.iter().any(|c| c.luminance() > 0.0);
        assert_eq!(lobe, 1.4 * s < 4.0, "{s}°: the sharp flake lobe where the sharpest population is under 4° in air");
    }
}
