//! Flake populations: synthetic paints of one, two and three flake populations on the paper's
//! 980-direction grid (Sect. 8.1) with 1 % noise, fitted back by the default fit. The truth is
//! sampled from a reference written from the paper's equations and the README's deviations,
//! not from the core's `Effective::eval` that the fit uses (`common`, shared with `reference.rs`).

use flakelab_core::fit::{fit, FitOptions};
use flakelab_core::geometry::specular_centred;
use flakelab_core::measurement::Sample;
use flakelab_core::synth::{paper_grid, SplitMix64};
use flakelab_core::{Effective, Rgb};
use std::f64::consts::PI;

mod common;
use common::reference_brdf;

fn measure(a: Rgb, pops: &[(f64, Rgb)], eta: f64, w: f64, noise: f64, seed: u64) -> Vec<Sample> {
    let mut rng = SplitMix64(seed);
    let mut out = Vec::new();
    for (k, g) in paper_grid().iter().enumerate() {
        let (wi, wo) = specular_centred(g[0], g[1], g[2]);
        if wi[2] <= 1e-9 || wo[2] <= 1e-9 {
            continue;
        }
        let mut v = reference_brdf(a, pops, eta, w, wi, wo);
        for c in 0..3 {
            v[c] *= 1.0 + noise * rng.normal();
        }
        out.push(Sample { wi, wo, value: v, coords: [g[0], g[1], g[2], 0.0], origin: k + 1 });
    }
    out
}

fn deg2(d: f64) -> f64 {
    d.to_radians().powi(2)
}

struct Case {
    name: &'static str,
    a: Rgb,
    pops: Vec<(f64, Rgb)>,
    eta: f64,
    w: f64,
}

fn cases() -> Vec<Case> {
    vec![
        Case { name: "one population 6°", a: Rgb([0.3, 0.08, 0.05]), pops: vec![(deg2(6.0), Rgb([0.2, 0.12, 0.05]))], eta: 1.5, w: 0.05 },
        Case { name: "one population 12°", a: Rgb([0.05, 0.1, 0.3]), pops: vec![(deg2(12.0), Rgb([0.1, 0.15, 0.3]))], eta: 1.45, w: 0.03 },
        Case {
            name: "silver: sharp 2° + broad 8°",
            a: Rgb([0.05, 0.055, 0.06]),
            pops: vec![(deg2(2.0), Rgb([0.12, 0.12, 0.13])), (deg2(8.0), Rgb([0.45, 0.46, 0.48]))],
            eta: 1.5,
            w: 0.02,
        },
        Case {
            name: "pearl: coloured sharp 3°, broad 12°",
            a: Rgb([0.3, 0.3, 0.28]),
            pops: vec![(deg2(3.0), Rgb([0.05, 0.08, 0.12])), (deg2(12.0), Rgb([0.2, 0.15, 0.1]))],
            eta: 1.55,
            w: 0.04,
        },
        Case {
            name: "three populations 1.5°, 5°, 15°",
            a: Rgb([0.08, 0.04, 0.02]),
            pops: vec![(deg2(1.5), Rgb([0.04, 0.03, 0.02])), (deg2(5.0), Rgb([0.2, 0.12, 0.06])), (deg2(15.0), Rgb([0.25, 0.15, 0.08]))],
            eta: 1.48,
            w: 0.03,
        },
    ]
}

/// Every population's spread and reflectance within 5 % (or 0.003), η within 0.01, and as many
/// populations as the truth has (no spurious ones on one-lobe paints). The tolerances are the
/// recovery test's for δ and w (5 %) and η (0.01), widened for the reflectances from 3 % to 5 %:
/// a population's R shares the samples with its neighbours. Measured at 1 % noise: the worst is
/// the pearl's broad lobe (R 2.5 %, spread 1.0 %); η within 0.0004, a_eff within 0.0024.
#[test]
fn populations_are_recovered_from_the_noisy_grid() {
    let mut failures = Vec::new();
    for (k, case) in cases().into_iter().enumerate() {
        let samples = measure(case.a, &case.pops, case.eta, case.w, 0.01, 77 + k as u64);
        let r = fit(&samples, FitOptions::default()).unwrap_or_else(|e| panic!("{}: {e}", case.name));
        let got = r.effective.populations();
        eprintln!(
            "{}: η {:.4} (true {}), w {:.4} (true {}), {} populations: {}; log RMS {:.4}",
            case.name,
            r.effective.eta,
            case.eta,
            r.effective.w,
            case.w,
            got.len(),
            got.iter().map(|(d, rr)| format!("{:.3}° {:.4?}", d.sqrt().to_degrees(), rr.0)).collect::<Vec<_>>().join(", "),
            r.report.log_rms
        );
        if got.len() != case.pops.len() {
            failures.push(format!("{}: {} populations found, {} true", case.name, got.len(), case.pops.len()));
            continue;
        }
        let within = |g: f64, t: f64, rel: f64, abs: f64| (g - t).abs() <= (rel * t.abs()).max(abs);
        for ((gd, gr), (td, tr)) in got.iter().zip(&case.pops) {
            if !within(gd.sqrt(), td.sqrt(), 0.05, 0.0) {
                failures.push(format!("{}: spread {:.3}° vs {:.3}°", case.name, gd.sqrt().to_degrees(), td.sqrt().to_degrees()));
            }
            for c in 0..3 {
                if !within(gr[c], tr[c], 0.05, 0.003) {
                    failures.push(format!("{}: R[{c}] {:.4} vs {:.4}", case.name, gr[c], tr[c]));
                }
            }
        }
        if (r.effective.eta - case.eta).abs() > 0.01 {
            failures.push(format!("{}: η {:.4} vs {}", case.name, r.effective.eta, case.eta));
        }
        for c in 0..3 {
            if !within(r.effective.a_eff[c], case.a[c], 0.05, 0.003) {
                failures.push(format!("{}: a_eff[{c}] {:.4} vs {:.4}", case.name, r.effective.a_eff[c], case.a[c]));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The instrument readings follow every population of a paint: the multi-angle reflectance
/// factors at ASTM E2194's geometry (light at 45°, the detector γ from the specular direction,
/// towards the light for γ > 0) are π times the reference BRDF of all three populations there.
/// Planted defects this catches: readings from one lobe of the mean δ, or from the sharpest only.
#[test]
fn readings_follow_every_population() {
    use flakelab_core::instrument::{multi_angle, ILLUMINATION_DEG};
    let a = Rgb([0.05, 0.06, 0.09]);
    let pops = [(deg2(1.5), Rgb([0.10, 0.11, 0.12])), (deg2(5.0), Rgb([0.20, 0.18, 0.15])), (deg2(14.0), Rgb([0.08, 0.10, 0.14]))];
    let (eta, w) = (1.5, 0.03);
    let paint = Effective::with_populations(a, &pops, eta, w).unwrap();
    let il = ILLUMINATION_DEG.to_radians();
    let wi = [il.sin(), 0.0, il.cos()];
    for r in multi_angle(&paint) {
        let v = (ILLUMINATION_DEG - r.aspecular_deg).to_radians(); // signed: < 0 is on the light's side
        let wo = [-v.sin(), 0.0, v.cos()];
        let want = reference_brdf(a, &pops, eta, w, wi, wo) * PI;
        for c in 0..3 {
            // The reference and the core differ by rounding only (1.7e-13 relative over the grid,
            // 6.4e-16 at these six angles).
            assert!(
                (r.reflectance[c] - want[c]).abs() <= 1e-12 * want[c],
                "reflectance factor at aspecular {}° channel {c}: {} vs the reference {}",
                r.aspecular_deg,
                r.reflectance[c],
                want[c]
            );
        }
    }
    // And the mean-δ single lobe would read differently (what the test tells apart): 5 % at one
    // angle at least, measured 117 % at aspecular 45° and 11 %–38 % at the others.
    let single = Effective::new(a, pops.iter().fold(Rgb::ZERO, |s, p| s + p.1), paint.delta, eta, w).unwrap();
    let (m, s) = (multi_angle(&paint), multi_angle(&single));
    assert!(
        m.iter().zip(&s).any(|(x, y)| (x.reflectance[1] - y.reflectance[1]).abs() > 0.05 * x.reflectance[1]),
        "green reflectance factors of three populations and of their mean-δ single lobe should differ"
    );
}

/// A gonio-photometer's sampling (directions at random up to 70° from the normal, and the plane
/// of incidence at random angles), not a grid built around the mirror direction: few samples see
/// a sharp lobe's peak. A near-solid paint whose only flakes are a sharp, weak, coloured
/// population (√δ 0.4°, R ≤ 0.004) under a satin gloss (w 0.45, 26°): its peak is in 9 of 2 700
/// samples. The population must be found with its spread and reflectance within 5 % (or
/// 0.0003), η within 0.01, w within 5 %. (With the grid's widths ending at w = 0.3 the fit
/// started where no gloss width fits, put the gloss into a 25° flake population and ended at
/// w = 0.001 with three populations, log RMS 0.10 — as the published 2K Acrylack did on such
/// sampling, 0.27 against 0.115 now.)
#[test]
fn a_sharp_population_between_sparse_directions_is_found() {
    let (a, eta, w) = (Rgb([0.45, 0.35, 0.1]), 1.47, 0.45);
    let pops = [(deg2(0.4), Rgb([0.004, 0.002, 0.001]))];
    let mut rng = SplitMix64(2026);
    let dir = |rng: &mut SplitMix64| {
        let c = 1.0 - rng.uniform() * (1.0 - 70f64.to_radians().cos());
        let (s, ph) = ((1.0 - c * c).sqrt(), 2.0 * PI * rng.uniform());
        [s * ph.cos(), s * ph.sin(), c]
    };
    let mut samples = Vec::new();
    for k in 0..2700 {
        let (wi, wo) = if k < 2000 {
            (dir(&mut rng), dir(&mut rng))
        } else {
            let (ti, to) = (rng.uniform() * 70f64.to_radians(), (2.0 * rng.uniform() - 1.0) * 70f64.to_radians());
            ([ti.sin(), 0.0, ti.cos()], [to.sin(), 0.0, to.cos()])
        };
        let mut v = reference_brdf(a, &pops, eta, w, wi, wo);
        for c in 0..3 {
            v[c] *= 1.0 + 0.01 * rng.normal();
        }
        samples.push(Sample { wi, wo, value: v, coords: [0.0; 4], origin: k + 1 });
    }
    let peak = samples.iter().filter(|s| -s.wi[0] * s.wo[0] - s.wi[1] * s.wo[1] + s.wi[2] * s.wo[2] > 1.2f64.to_radians().cos()).count();
    assert!(peak < 40, "{peak} samples within 1.2° of the mirror direction: not a sparse peak");
    let r = fit(&samples, FitOptions::default()).unwrap();
    let got = r.effective.populations();
    eprintln!(
        "{peak} samples near the peak; log RMS {:.4}, η {:.4}, w {:.4}, populations {got:?}",
        r.report.log_rms, r.effective.eta, r.effective.w
    );
    assert_eq!(got.len(), 1, "{got:?}");
    let (d, rr) = got[0];
    assert!((d.sqrt() / pops[0].0.sqrt() - 1.0).abs() < 0.05, "spread {:.3}°", d.sqrt().to_degrees());
    for c in 0..3 {
        assert!((rr[c] - pops[0].1[c]).abs() <= (0.05 * pops[0].1[c]).max(3e-4), "R {rr:?}");
    }
    assert!((r.effective.eta - eta).abs() < 0.01 && (r.effective.w / w - 1.0).abs() < 0.05, "η {} w {}", r.effective.eta, r.effective.w);
}
