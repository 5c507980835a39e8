//! Invariants of the forward model: reciprocity and energy (directional albedo ≤ 1), plus the
//! white-furnace closed form of README "The model, and where it deviates from the paper".

use flakelab_core::composition::FlakeKind;
use flakelab_core::flakes::FlakeShape;
use flakelab_core::fresnel::{fresnel, gauss_legendre};
use flakelab_core::geometry::specular_centred;
use flakelab_core::synth::SplitMix64;
use flakelab_core::{Composition, Effective, Rgb};
use std::f64::consts::PI;

/// ∫ BRDF(wi, wo) cos ϑ dωo over the hemisphere, integrated in specular-centred coordinates
/// (the lobes sit at θ = 0, where the θ panels are finest), 10 panels of 16 Gauss–Legendre nodes
/// per piece in θ and in φ. Against 20 panels it differs by at most 6.1e-7 on this file's paints.
fn albedo(p: &Effective, sigma_deg: f64) -> Rgb {
    albedo_of(p, sigma_deg, |wi, wo| p.eval(wi, wo))
}

/// [`albedo`] of any part `f` of the paint's BRDF (a term of the model, say).
fn albedo_of(p: &Effective, sigma_deg: f64, f: impl Fn([f64; 3], [f64; 3]) -> Rgb) -> Rgb {
    let lobe = (4.0 * p.w).clamp(1e-3, 0.5);
    // Panels that resolve every flake population (in air a lobe is ≈ 3√δ_k wide).
    let mut breaks = vec![0.0, lobe];
    for (d, _) in p.populations() {
        breaks.push((4.0 * 3.0 * d.sqrt()).min(1.5));
    }
    breaks.push(PI);
    breaks.sort_by(f64::total_cmp);
    breaks.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
    let mut total = Rgb::ZERO;
    for c in 0..3 {
        let per_theta = |theta: f64| {
            let per_phi = |phi: f64| {
                let (wi, wo) = specular_centred(sigma_deg, theta.to_degrees(), phi.to_degrees());
                if wo[2] <= 0.0 {
                    0.0
                } else {
                    f(wi, wo)[c] * wo[2]
                }
            };
            gauss_legendre(per_phi, 0.0, 2.0 * PI, 10) * theta.sin()
        };
        total[c] = breaks.windows(2).map(|b| gauss_legendre(per_theta, b[0], b[1], 10)).sum();
    }
    total
}

/// The largest directional albedo of the paint of `c` at the incidences `sigmas` (degrees),
/// asserting that none exceeds `bound`.
fn largest_albedo(c: &Composition, sigmas: &[f64], bound: f64) -> f64 {
    let p = c.effective();
    let mut worst: f64 = 0.0;
    for &sigma in sigmas {
        let a = albedo(&p, sigma);
        worst = worst.max(a.max_component());
        // Energy: a passive surface reflects at most the light; `bound` adds the quadrature's error.
        assert!(a.max_component() <= bound, "directional albedo {a:?} above {bound} at σ = {sigma}° for {c:?}");
    }
    worst
}

fn random_composition(rng: &mut SplitMix64) -> Composition {
    let a = Rgb([rng.uniform(), rng.uniform(), rng.uniform()]);
    let r = Rgb([rng.uniform(), rng.uniform(), rng.uniform()]);
    Composition::new(
        rng.range(1.3, 1.7),
        rng.range(0.01, 0.15),
        rng.range(3f64, 20.0).to_radians().powi(2),
        a,
        r,
        rng.range(0.0, 4e5),
        rng.range(50.0, 400.0),
        rng.range(8.0, 25.0),
    )
    .unwrap()
}

#[test]
fn reciprocity() {
    let mut rng = SplitMix64(7);
    for _ in 0..20 {
        let p = random_composition(&mut rng).effective();
        for _ in 0..50 {
            let dir = |rng: &mut SplitMix64| {
                let z = rng.range(0.05, 1.0);
                let ph = rng.range(0.0, 2.0 * PI);
                let s = (1.0 - z * z).sqrt();
                [s * ph.cos(), s * ph.sin(), z]
            };
            let (wi, wo) = (dir(&mut rng), dir(&mut rng));
            let (f1, f2) = (p.eval(wi, wo), p.eval(wo, wi));
            for c in 0..3 {
                // 1e-12 relative: the terms are symmetric in wi and wo, so only f64 rounding of
                // another order of operations could differ (measured: equal at all 3 000 values).
                assert!(
                    (f1[c] - f2[c]).abs() <= 1e-12 * f1[c].abs().max(1e-300),
                    "BRDF(wi, wo) {f1:?} vs BRDF(wo, wi) {f2:?}, channel {c}"
                );
            }
        }
    }
}

#[test]
fn white_furnace_shade_reflects_one_minus_fresnel() {
    // a = 1, no flakes: the shade term reflects exactly 1 − r_η(σ) at every incidence.
    let c = Composition::new(1.45, 0.05, 0.01, Rgb::splat(1.0), Rgb::ZERO, 0.0, 200.0, 15.0).unwrap();
    let mut e = c.effective();
    for sigma in [0.0f64, 30.0, 60.0, 80.0] {
        let cos_s = sigma.to_radians().cos();
        // The model's own shade term (`Effective::terms`), integrated over the hemisphere.
        // Normal-centred: the shade is smooth over the hemisphere up to its horizon.
        let wi = [sigma.to_radians().sin(), 0.0, cos_s];
        let shade = gauss_legendre(
            |th: f64| {
                let per_phi = |ph: f64| e.terms(wi, [th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()]).shade[0];
                gauss_legendre(per_phi, 0.0, 2.0 * PI, 2) * th.cos() * th.sin()
            },
            0.0,
            PI / 2.0,
            4,
        );
        // 1e-12: the integrand is smooth, so the quadrature is exact to rounding, and a_eff comes
        // from the core's 256-node average of the internal Fresnel (measured ≤ 4.4e-16).
        let want = 1.0 - fresnel(cos_s, 1.45);
        assert!((shade - want).abs() < 1e-12, "shade albedo of a white substrate at σ = {sigma}°: {shade} vs 1 − r_η(σ) = {want}");
    }
    // And through the full model with a very narrow gloss: gloss + shade ≤ 1.
    e.w = 0.02;
    for sigma in [0.0, 30.0, 60.0] {
        let a = albedo(&e, sigma);
        // 1e-6: the quadrature's error, ≤ 6.4e-8 here (against 20 panels).
        assert!(a[0] <= 1.0 + 1e-6, "gloss + shade albedo of a white substrate at σ = {sigma}°: {a:?}");
        // The printed gloss lobe reflects r_η cos σ, so the sum falls short of 1 towards grazing
        // (measured 1.0000, 0.9953, 0.9596): 0.95 holds it at 60°, and the README's "≈ 0.96 at
        // σ = 60°" is 0.96 to its two decimals.
        assert!(a[0] > 0.95, "gloss + shade albedo of a white substrate at σ = {sigma}°: {a:?}");
        if sigma == 60.0 {
            assert!((a[0] - 0.96).abs() < 0.005, "gloss + shade albedo of a white substrate at σ = 60°: {} vs the README's 0.96", a[0]);
        }
    }
}

#[test]
fn directional_albedo_of_valid_paints_is_at_most_one() {
    let mut rng = SplitMix64(11);
    let mut worst: f64 = 0.0;
    for _ in 0..16 {
        let mut c = random_composition(&mut rng);
        // Include the brightest corner: a white substrate under highly reflective flakes.
        if rng.uniform() < 0.3 {
            c.substrate_albedo = Rgb::splat(1.0);
            c.flake_reflectance = Rgb::splat(1.0);
        }
        worst = worst.max(largest_albedo(&c, &[0.0, 20.0, 45.0, 70.0, 85.0], 1.0));
    }
    eprintln!("largest directional albedo found: {worst:.4}");
}

/// White furnace over random paints with opaque or translucent flakes and one to three flake
/// populations, the brightest corners included (white substrate, mirror flakes, a dense
/// aluminium layer): energy stays ≤ 1 at every incidence.
#[test]
fn every_composition_of_either_flake_kind_reflects_at_most_the_light() {
    let mut rng = SplitMix64(2026);
    let mut worst: f64 = 0.0;
    for k in 0..18 {
        let mut c = random_composition(&mut rng);
        c.flake_kind = if k % 2 == 0 { FlakeKind::Opaque } else { FlakeKind::Translucent };
        if k % 3 != 0 {
            let n = 2 + k % 2;
            let pops: Vec<(f64, Rgb)> = (0..n)
                .map(|_| {
                    (rng.range(1.0f64, 20.0).to_radians().powi(2), Rgb([rng.range(0.1, 1.0), rng.range(0.1, 1.0), rng.range(0.1, 1.0)]))
                })
                .collect();
            let (flakes, delta, _) = FlakeShape::from_populations(&pops).unwrap();
            c.flakes = flakes;
            c.delta = delta;
        }
        if k % 4 == 1 {
            c.substrate_albedo = Rgb::splat(1.0);
            c.flake_reflectance = Rgb::splat(1.0);
        }
        if k % 6 == 0 {
            // Flakes stacked about four deep.
            c.flake_density = 4.0 * 1e9 / (c.flake_area * c.thickness);
        }
        // 1e-6 for the quadrature, whose error (against 20 panels) is at most 6.0e-7 here; the
        // largest albedo found is 0.87, so the bound is far from tight anyway.
        worst = worst.max(largest_albedo(&c, &[0.0, 30.0, 60.0, 85.0], 1.0 + 1e-6));
    }
    eprintln!("largest directional albedo found (both flake kinds, populations): {worst:.4}");
}

#[test]
fn a_fitted_paint_gets_the_readmes_default_flakes() {
    // README "The model": the composition is a family; a fit chooses 16 µm flakes (⟨S⟩ = 201 µm²)
    // in a 15 µm layer with a peak flake reflectance of 0.9, and D follows (Eq. 3).
    use flakelab_core::composition::FlakeLoading;
    let e = Effective::new(Rgb([0.05, 0.08, 0.1]), Rgb([0.1, 0.12, 0.15]), 0.01, 1.5, 0.03).unwrap();
    let c = Composition::from_effective(&e, FlakeLoading::DEFAULT_SHAPE, FlakeKind::Translucent).unwrap();
    let disc = PI * 8.0 * 8.0; // a 16 µm disc
                               // Exact constants: 1e-12 is f64 rounding.
    assert!((c.flake_area - disc).abs() < 1e-12 * disc, "flake area {} µm² vs a 16 µm disc's {disc}", c.flake_area);
    assert!((c.thickness - 15.0).abs() < 1e-12, "flake layer thickness {} µm", c.thickness);
    let peak = (0..3).map(|k| c.flake_reflectance[k]).fold(0.0, f64::max);
    assert!((peak - 0.9).abs() < 1e-12, "peak flake reflectance {peak}");
    // D⟨S⟩h r reproduces R_eff (Eqs. 3, 5 inverted and applied again: f64 rounding of a closed form).
    let back = c.effective();
    for k in 0..3 {
        assert!((back.r_eff[k] - e.r_eff[k]).abs() < 1e-12, "R_eff channel {k}: {} vs {}", back.r_eff[k], e.r_eff[k]);
    }
}

/// ∫ g(cos β) dω over the hemisphere of β (or the sphere, `upto` = π), on panels that resolve a
/// lobe of angular width `width` near β = 0.
fn over_hemisphere(g: impl Fn(f64) -> f64, width: f64, upto: f64) -> f64 {
    let f = |b: f64| 2.0 * PI * g(b.cos()) * b.sin();
    let split = (10.0 * width).min(0.5 * upto);
    gauss_legendre(f, 0.0, split, 16) + gauss_legendre(f, split, upto, 16)
}

/// The lobes as the model evaluates them (`Effective::lobes`, the constants precomputed once per
/// paint and used by `eval`, `eval_batch`, the fit and the preview) are normalised: every channel
/// of the flake mixture and the fit's single lobe over the hemisphere of β (Eq. 13), the gloss
/// lobe over the sphere to 1 − e^{−2/w²} (Eq. 1's first term).
#[test]
fn the_lobes_the_model_uses_are_normalised() {
    let deg2 = |d: f64| d.to_radians().powi(2);
    let mut paints: Vec<Effective> =
        flakelab_core::presets::PRESETS.iter().map(|(n, _)| flakelab_core::presets::preset(n).unwrap().effective).collect();
    paints.push(
        Effective::with_populations(
            Rgb::splat(0.1),
            &[(deg2(0.5), Rgb([0.1, 0.0, 0.2])), (deg2(4.0), Rgb([0.2, 0.3, 0.0])), (deg2(25.0), Rgb([0.05, 0.1, 0.3]))],
            1.5,
            0.004,
        )
        .unwrap(),
    );
    let mut worst: f64 = 0.0;
    for p in &paints {
        let lobes = p.lobes();
        let narrowest = p.populations().iter().fold(p.delta, |m, (d, _)| m.min(*d)).sqrt();
        for c in 0..3 {
            if p.r_eff[c] == 0.0 {
                continue; // a channel without flakes has no shares to normalise
            }
            let z = over_hemisphere(|cb| lobes.flake_rgb(cb)[c], narrowest, PI / 2.0);
            worst = worst.max((z - 1.0).abs());
            // 1e-6, the bar for a normalisation; 16 panels of Gauss–Legendre nodes on each of two
            // smooth pieces (measured ≤ 2.4e-13 over the presets and a 0.5°–25° mixture).
            assert!((z - 1.0).abs() < 1e-6, "∫P_c(β) dω of the model's flake lobes, channel {c}, for {p:?}: {z}");
        }
        let z = over_hemisphere(|cb| lobes.flake(cb), p.delta.sqrt(), PI / 2.0);
        assert!((z - 1.0).abs() < 1e-6, "∫P(β; δ) dω of the model's single lobe for {p:?}: {z}");
        let z = over_hemisphere(|ct| lobes.gloss(ct), p.w, PI);
        let want = 1.0 - (-2.0 / (p.w * p.w)).exp();
        worst = worst.max((z - want).abs());
        assert!((z - want).abs() < 1e-6, "∫ gloss lobe dω over the sphere for {p:?}: {z} vs 1 − e^(−2/w²) = {want}");
    }
    eprintln!("lobe normalisation: worst error {worst:.2e}");
}

/// Closed forms of the two sharp terms as their lobes narrow (the model's own terms, integrated):
/// the glitter reflects R_eff t_η(σ)² (Eq. 6: its 1/(4η² cos σ̄ cos ϑ̄) is the Jacobian of the
/// refraction and of the half vector, so the lobe carries R_eff once, through the coat in and
/// out), and the gloss reflects r_η(σ) cos σ (the lobe as printed, README "The model").
/// Planted defects this catches: a doubled flake lobe, Eq. 6 without its 1/η², a gloss lobe
/// normalised to another width.
#[test]
fn narrow_glitter_and_gloss_reflect_their_closed_forms() {
    let (eta, r) = (1.5, 0.4);
    let t = |s: f64| 1.0 - fresnel(s.to_radians().cos(), eta);
    let glitter = Effective::new(Rgb::ZERO, Rgb::splat(r), 0.2f64.to_radians().powi(2), eta, 0.004).unwrap();
    let mut worst: (f64, f64) = (0.0, 0.0);
    for sigma in [0.0f64, 30.0, 60.0] {
        let got = albedo_of(&glitter, sigma, |wi, wo| glitter.terms(wi, wo).glitter)[0];
        let want = r * t(sigma).powi(2);
        worst.0 = worst.0.max((got / want - 1.0).abs());
        // 1e-3 relative: the lobe of 0.2° (the fit's sharpest) still spreads over a few degrees where t_η and the
        // cosines vary (an O(δ) error; measured ≤ 3.4e-4).
        assert!((got / want - 1.0).abs() < 1e-3, "glitter albedo at σ = {sigma}°: {got} vs R_eff t_η(σ)² = {want}");
        let gloss = Effective { r_eff: Rgb::ZERO, w: 0.003, ..glitter };
        let got = albedo_of(&gloss, sigma, |wi, wo| Rgb::splat(gloss.terms(wi, wo).gloss))[0];
        let want = fresnel(sigma.to_radians().cos(), eta) * sigma.to_radians().cos();
        worst.1 = worst.1.max((got / want - 1.0).abs());
        // 1e-4 relative: the lobe's O(w²) spread over r_η and cos ϑ (measured ≤ 1.8e-5).
        assert!((got / want - 1.0).abs() < 1e-4, "gloss albedo at σ = {sigma}°: {got} vs r_η(σ) cos σ = {want}");
    }
    eprintln!("narrow lobes: glitter worst relative error {:.2e}, gloss {:.2e}", worst.0, worst.1);
}
