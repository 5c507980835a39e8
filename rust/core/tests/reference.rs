//! The core against the independent reference of `common` (written from the paper's equations
//! and the README's deviations): `Effective::eval`, the SIMD `eval_batch` and the exact preview's
//! kernel, over every preset and random paints of one to three flake populations, at the paper's
//! 980-direction grid and random directions out of the plane of incidence.

use flakelab_core::geometry::specular_centred;
use flakelab_core::presets::{preset, PRESETS};
use flakelab_core::preview::gbuffer::{Camera, GBuffer, Light};
use flakelab_core::preview::{FrameOptions, Preview};
use flakelab_core::synth::{paper_grid, SplitMix64};
use flakelab_core::{Effective, Rgb};
use std::f64::consts::PI;

mod common;
use common::{meta, reference_brdf};

/// A paint and its parameters as the reference takes them.
struct Case {
    name: String,
    paint: Effective,
    pops: Vec<(f64, Rgb)>,
}

fn cases() -> Vec<Case> {
    let mut out: Vec<Case> = PRESETS
        .iter()
        .map(|(name, _)| {
            let paint = preset(name).unwrap().effective;
            Case { name: name.to_string(), pops: paint.populations(), paint }
        })
        .collect();
    let mut rng = SplitMix64(19);
    for k in 0..6 {
        let pops: Vec<(f64, Rgb)> = (0..1 + k % 3)
            .map(|_| (rng.range(0.5f64, 20.0).to_radians().powi(2), Rgb([rng.range(0.0, 0.5), rng.range(0.0, 0.5), rng.range(0.0, 0.5)])))
            .collect();
        let a = Rgb([rng.uniform(), rng.uniform(), rng.uniform()]);
        let paint = Effective::with_populations(a, &pops, rng.range(1.35, 1.7), rng.range(0.005, 0.2)).unwrap();
        // The core sorts the populations sharpest first; the reference sums them in any order.
        out.push(Case { name: format!("random paint {k} ({} populations)", pops.len()), paint, pops });
    }
    out
}

/// A direction of the upper hemisphere, uniform in solid angle, at least 0.05 above the horizon.
fn direction(rng: &mut SplitMix64) -> [f64; 3] {
    let z = rng.range(0.05, 1.0);
    let ph = rng.range(0.0, 2.0 * PI);
    let s = (1.0 - z * z).sqrt();
    [s * ph.cos(), s * ph.sin(), z]
}

/// The paper's grid and 300 random pairs of directions (out of the plane of incidence).
fn geometries() -> Vec<([f64; 3], [f64; 3])> {
    let mut out: Vec<_> =
        paper_grid().iter().map(|g| specular_centred(g[0], g[1], g[2])).filter(|(wi, wo)| wi[2] > 1e-6 && wo[2] > 1e-6).collect();
    let mut rng = SplitMix64(5);
    out.extend((0..300).map(|_| (direction(&mut rng), direction(&mut rng))));
    out
}

#[test]
fn eval_and_its_simd_batch_equal_the_reference() {
    let geo = geometries();
    let (wi, wo): (Vec<_>, Vec<_>) = geo.iter().copied().unzip();
    let mut batch = vec![Rgb::ZERO; geo.len()];
    let mut worst: f64 = 0.0;
    for case in cases() {
        let a = case.paint.a_eff;
        case.paint.eval_batch(&wi, &wo, &mut batch);
        for (k, &(i, o)) in geo.iter().enumerate() {
            let want = reference_brdf(a, &case.pops, case.paint.eta, case.paint.w, i, o);
            for (what, got) in [("eval", case.paint.eval(i, o)), ("eval_batch", batch[k])] {
                for c in 0..3 {
                    let rel = (got[c] - want[c]).abs() / want[c].abs().max(1e-300);
                    worst = worst.max(rel);
                    // 1e-9 relative, the bar for two exact formulas in f64: the textbook sin/tan
                    // Fresnel against the core's cosine form and another order of operations
                    // differ by rounding only (measured 4.3e-13 over presets, random paints and directions).
                    assert!(
                        rel < 1e-9,
                        "{}: BRDF by {what} {:e} vs the reference {:e}, channel {c}, wi {i:?}, wo {o:?}",
                        case.name,
                        got[c],
                        want[c]
                    );
                }
            }
        }
    }
    eprintln!("eval and eval_batch vs the reference at {} geometries: worst relative difference {worst:.2e}", geo.len());
}

/// A flat, tilted patch of `n` pixels under an orthographic camera along −`wo` and a sun from
/// `wi`, each pixel with its own normal: E = e0 (wi · n), so the kernel's pixel is the BRDF in
/// that pixel's frame times E.
fn tilted_patch(wi: [f64; 3], wo: [f64; 3], normals: &[[f64; 3]], e0: f32) -> GBuffer {
    let n = normals.len();
    let cam = Camera { position: wo.map(|v| v * 5.0), forward: wo.map(|v| -v), ortho: true, pixel_scale: 1e-3 };
    let m = meta(n, 1, cam, vec![Light::Sun { name: "sun".into(), direction: wi, angle: 0.0 }]);
    let cos = |nn: &[f64; 3]| (wi[0] * nn[0] + wi[1] * nn[1] + wi[2] * nn[2]) as f32;
    GBuffer {
        meta: m,
        mask: vec![1.0; n],
        coverage: vec![1.0; n],
        position: (0..n).map(|i| [i as f32 * 1e-3, 0.0, 0.0]).collect(),
        normal: normals.iter().map(|v| v.map(|x| x as f32)).collect(),
        backdrop: vec![[0.0; 3]; n],
        irradiance: vec![normals.iter().map(|nn| [e0 * cos(nn); 3]).collect()],
        env: None,
    }
}

/// `v` in a frame with z along `n` (any tangent: the model is isotropic).
fn to_local(v: [f64; 3], n: [f64; 3]) -> [f64; 3] {
    let t = if n[2].abs() < 0.9 { [0.0, 0.0, 1.0] } else { [1.0, 0.0, 0.0] };
    let cross = |a: [f64; 3], b: [f64; 3]| [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    let x = cross(t, n);
    let l = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
    let x = x.map(|c| c / l);
    let y = cross(n, x);
    let d = |a: [f64; 3]| v[0] * a[0] + v[1] * a[1] + v[2] * a[2];
    [d(x), d(y), d(n)]
}

#[test]
fn the_preview_kernel_equals_the_reference() {
    let mut rng = SplitMix64(23);
    let e0 = 2.5f32;
    // Eight light/view pairs, 64 normals each that see both: 512 geometries per paint.
    let mut patches = Vec::new();
    while patches.len() < 8 {
        let (wi, wo) = (direction(&mut rng), direction(&mut rng));
        let mut normals = Vec::new();
        while normals.len() < 64 {
            let n = direction(&mut rng);
            let (ci, co) = (to_local(wi, n)[2], to_local(wo, n)[2]);
            if ci > 0.05 && co > 0.05 {
                normals.push(n);
            }
        }
        patches.push((wi, wo, normals));
    }
    let mut worst: f64 = 0.0;
    for case in cases() {
        for (wi, wo, normals) in &patches {
            let gb = tilted_patch(*wi, *wo, normals, e0);
            let mut pv = Preview::new(&gb);
            let img = pv.shade(&case.paint, FrameOptions::default()).to_vec();
            let want: Vec<Rgb> = normals
                .iter()
                .map(|&n| {
                    let (i, o) = (to_local(*wi, n), to_local(*wo, n));
                    reference_brdf(case.paint.a_eff, &case.pops, case.paint.eta, case.paint.w, i, o) * (e0 as f64 * i[2] as f32 as f64)
                })
                .collect();
            let peak = want.iter().fold(0.0f64, |m, r| m.max(r.max_component()));
            for (k, r) in want.iter().enumerate() {
                for c in 0..3 {
                    let got = img[4 * k + c] as f64;
                    worst = worst.max((got - r[c]).abs() / r[c].abs().max(1e-6 * peak));
                    // 1e-5 relative with a floor of 1e-6 of the patch's peak: the kernel works in
                    // f32 (2⁻²⁴ ≈ 6e-8 a step), its normals and irradiance are f32 inputs
                    // (measured 1.2e-6).
                    assert!(
                        (got - r[c]).abs() <= 1e-5 * r[c].abs() + 1e-6 * peak,
                        "{}: preview pixel {k} channel {c} {got:e} vs the reference {:e} (wi {wi:?}, wo {wo:?}, n {:?})",
                        case.name,
                        r[c],
                        normals[k]
                    );
                }
            }
        }
    }
    eprintln!("preview kernel vs the reference at 512 geometries a paint: worst relative difference {worst:.2e}");
}
