//! Tests of `model.rs`.

use super::*;
use crate::fresnel::gauss_legendre;
use std::f64::consts::FRAC_PI_2;

#[test]
fn the_models_flake_lobes_are_normalised_eq13() {
    // The constants the model evaluates with (Lobes), not a second formula: every channel of a
    // three-population mixture, and single lobes over the spreads of real paints.
    let deg2 = |d: f64| d.to_radians().powi(2);
    let mut cases = vec![Effective::with_populations(
        Rgb::ZERO,
        &[(deg2(1.5), Rgb([0.1, 0.3, 0.0])), (deg2(7.0), Rgb([0.2, 0.1, 0.05])), (deg2(15.0), Rgb([0.05, 0.05, 0.2]))],
        1.5,
        0.05,
    )
    .unwrap()];
    for spread in [0.5, 1.0, 3.0, 8.0, 15.0, 40.0] {
        cases.push(Effective::new(Rgb::ZERO, Rgb::splat(0.1), deg2(spread), 1.5, 0.05).unwrap());
    }
    for e in cases {
        let lobes = e.lobes();
        let narrowest = e.populations()[0].0;
        let f = |b: f64, c: usize| 2.0 * PI * lobes.flake_rgb(b.cos())[c] * b.sin();
        let split = (8.0 * narrowest.sqrt()).min(FRAC_PI_2);
        for c in 0..3 {
            let total = gauss_legendre(|b| f(b, c), 0.0, split, 64) + gauss_legendre(|b| f(b, c), split, FRAC_PI_2, 64);
            // Composite Gauss–Legendre, 64 panels of 16 nodes on each of two smooth pieces:
            // measured ≤ 3.4e-14 from 1, so 1e-12 is the quadrature's error with a margin of 30.
            assert!((total - 1.0).abs() < 1e-12, "∫P(β) dω of the model's lobes at δ {}, channel {c}: {total}", e.delta);
        }
    }
}

#[test]
fn beta_is_zero_at_the_mirror_direction() {
    let s = 35f64.to_radians();
    let wi = [s.sin(), 0.0, s.cos()];
    let wo = [-s.sin(), 0.0, s.cos()];
    let g = Geometry::new(wi, wo, 1.5);
    // 1e-15: f64 rounding of a cosine of 1 (measured ≤ 1.1e-16).
    assert!((g.cos_beta - 1.0).abs() < 1e-15, "cos β at the mirror direction: {}", g.cos_beta);
    assert!((g.cos_theta_spec - 1.0).abs() < 1e-15, "cos Θ at the mirror direction: {}", g.cos_theta_spec);
    // At the mirror direction the gloss Fresnel factor is the printed r_η(σ) (measured: equal).
    assert!((g.r_gloss - fresnel(s.cos(), 1.5)).abs() < 1e-15, "gloss Fresnel at the mirror direction {} vs r_η(σ)", g.r_gloss);
}

#[test]
fn eta_derivative_matches_finite_differences() {
    let wi = [0.4, 0.1, (1.0f64 - 0.17).sqrt()];
    let wo = [-0.5, 0.2, (1.0f64 - 0.29).sqrt()];
    let (_, d) = Geometry::with_eta_derivative(wi, wo, 1.47);
    let h = 1e-6;
    let (a, b) = (Geometry::new(wi, wo, 1.47 - h), Geometry::new(wi, wo, 1.47 + h));
    let fd = |x: f64, y: f64| (y - x) / (2.0 * h);
    // Central differences with h = 1e-6: their rounding, ε/h ≈ 2e-10, outweighs their truncation
    // (h² ≈ 1e-12); measured ≤ 4.4e-11, so 1e-9.
    assert!((d.r_gloss - fd(a.r_gloss, b.r_gloss)).abs() < 1e-9, "∂r_gloss/∂η {} vs {}", d.r_gloss, fd(a.r_gloss, b.r_gloss));
    assert!((d.t_eta - fd(a.t_eta, b.t_eta)).abs() < 1e-9, "∂t_η/∂η {} vs {}", d.t_eta, fd(a.t_eta, b.t_eta));
    assert!((d.f - fd(a.f, b.f)).abs() < 1e-9, "∂f/∂η {} vs {}", d.f, fd(a.f, b.f));
    assert!((d.cos_beta - fd(a.cos_beta, b.cos_beta)).abs() < 1e-9, "∂cos β/∂η {} vs {}", d.cos_beta, fd(a.cos_beta, b.cos_beta));
    // And the fused Fresnel equals the reference one (f64 rounding; measured: equal).
    let reference = fresnel((0.5 * (1.0 + wi[0] * wo[0] + wi[1] * wo[1] + wi[2] * wo[2])).sqrt(), 1.47 - h);
    assert!((a.r_gloss - reference).abs() < 1e-15, "fused gloss Fresnel {} vs the reference {reference}", a.r_gloss);
}

#[test]
fn batch_evaluation_equals_single_evaluation() {
    let p = Effective::new(Rgb([0.3, 0.08, 0.05]), Rgb([0.2, 0.12, 0.05]), 0.011, 1.5, 0.05).unwrap();
    let dirs: Vec<([f64; 3], [f64; 3])> = (0..11)
        .map(|k| {
            let (s, t, ph) = (7.0 * k as f64, 3.0 * k as f64, 33.0 * k as f64);
            crate::geometry::specular_centred(s.min(89.0), t, ph)
        })
        .chain([([0.0, 0.0, 1.0], [1.0, 0.0, -0.1])])
        .collect();
    let (wi, wo): (Vec<_>, Vec<_>) = dirs.into_iter().unzip();
    let mut out = vec![Rgb::ZERO; wi.len()];
    p.eval_batch(&wi, &wo, &mut out);
    for i in 0..wi.len() {
        let one = p.eval(wi[i], wo[i]);
        for c in 0..3 {
            // Four lanes against one: the same formulas in another order of operations, f64
            // rounding (measured ≤ 8.7e-15 relative).
            assert!((out[i][c] - one[c]).abs() <= 1e-13 * one[c].abs().max(1e-300), "BRDF {i}, batch {:?} vs single {one:?}", out[i]);
        }
    }
    assert_eq!(out[wi.len() - 1], Rgb::ZERO, "BRDF of a view below the horizon");
}

#[test]
fn invalid_parameters_are_rejected() {
    let ok = Rgb([0.1, 0.1, 0.1]);
    assert!(Effective::new(ok, ok, 0.01, 1.5, 0.05).is_ok());
    assert!(Effective::new(ok, Rgb([1.0, 0.1, 0.1]), 0.01, 1.5, 0.05).is_err());
    assert!(Effective::new(ok, ok, f64::NAN, 1.5, 0.05).is_err());
    assert!(Effective::new(ok, ok, 0.01, 1.0, 0.05).is_err());
    assert!(Effective::new(Rgb([-0.1, 0.1, 0.1]), ok, 0.01, 1.5, 0.05).is_err());
    assert!(Effective::new(ok, ok, 0.01, 1.5, 0.0).is_err());
}
