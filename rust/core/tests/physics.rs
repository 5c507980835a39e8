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
                    p.eval(wi, wo)[c] * wo[2]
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
        // Shade only: integrate t_η a_eff/π cos ϑ analytically over ϑ by quadrature.
        let shade = gauss_legendre(
            |t: f64| (1.0 - fresnel(cos_s, 1.45)) * (1.0 - fresnel(t.cos(), 1.45)) * e.a_eff[0] / PI * t.cos() * t.sin() * 2.0 * PI,
            0.0,
            PI / 2.0,
            32,
        );
        // 1e-14: 512 Gauss–Legendre nodes on a smooth integrand, and a_eff from the core's
        // 256-node average of the internal Fresnel, agree to f64 rounding (measured ≤ 7.8e-16).
        let want = 1.0 - fresnel(cos_s, 1.45);
        assert!((shade - want).abs() < 1e-14, "shade albedo of a white substrate at σ = {sigma}°: {shade} vs 1 − r_η(σ) = {want}");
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
