//! Recovery: synthetic measurements from known parameters on the paper's 980-direction grid
//! (Sect. 8.1), with 1 % multiplicative noise, fitted back.

use flakelab_core::fit::closed_form::{self, Basis};
use flakelab_core::fit::{fit, FitOptions};
use flakelab_core::synth::{paper_grid_measurement, SplitMix64};
use flakelab_core::{Effective, Rgb};

/// A realistic draw: a_eff 0.01–0.6, R_eff 0.01–0.35 per channel, √δ 3°–15°, η 1.40–1.55,
/// w 0.02–0.12.
fn draw(rng: &mut SplitMix64) -> Effective {
    let a = Rgb([rng.range(0.01, 0.6), rng.range(0.01, 0.6), rng.range(0.01, 0.6)]);
    let r = Rgb([rng.range(0.01, 0.35), rng.range(0.01, 0.35), rng.range(0.01, 0.35)]);
    let spread: f64 = rng.range(3.0, 15.0);
    Effective::new(a, r, spread.to_radians().powi(2), rng.range(1.40, 1.55), rng.range(0.02, 0.12)).unwrap()
}

fn within(got: f64, want: f64, rel: f64, abs: f64) -> bool {
    (got - want).abs() <= (rel * want.abs()).max(abs)
}

/// Every draw recovers a_eff and R_eff within 3 % (or 0.003), δ and w within 5 %, η within 0.01 —
/// or, where the grid and the noise do not determine a parameter that well, within four of the
/// standard errors the fit reports (2 200 checked values: at 3σ a few would fall outside by
/// chance alone, at 4σ the expected count is 0.14). The reported errors must be honest: the RMS of
/// (fitted − true)/standard error over all draws and parameters is 1 for a calibrated fit.
#[test]
fn default_fit_recovers_known_paints_from_noisy_grid() {
    let mut rng = SplitMix64(2004);
    let draws = 200;
    let mut worst = [0.0f64; 5];
    let mut failures = Vec::new();
    let mut outside_spec = 0;
    let (mut z2, mut nz) = (0.0, 0usize);
    for k in 0..draws {
        let truth = draw(&mut rng);
        let m = paper_grid_measurement(&truth, 0.01, 1000 + k);
        let r = match fit(&m.samples, FitOptions::default()) {
            Ok(r) => r,
            Err(e) => {
                failures.push(format!("draw {k}: {e} for {truth:?}"));
                continue;
            }
        };
        let (got, se) = (r.effective, r.report.std_errors);
        // The README's fixed tolerances ("The fit", Measured): a_eff and R_eff 3 % or 0.003, δ and
        // w 5 %, η 0.01.
        let mut checks = Vec::new();
        for c in 0..3 {
            checks.push((got.a_eff[c], truth.a_eff[c], se.a_eff[c], 0.03, 0.003));
            checks.push((got.r_eff[c], truth.r_eff[c], se.r_eff[c], 0.03, 0.003));
        }
        checks.push((got.delta, truth.delta, se.delta, 0.05, 0.0));
        checks.push((got.w, truth.w, se.w, 0.05, 0.0));
        checks.push((got.eta, truth.eta, se.eta, 0.0, 0.01));
        let mut in_spec = true;
        for &(g, t, s, rel, abs) in &checks {
            z2 += ((g - t) / s).powi(2);
            nz += 1;
            in_spec &= within(g, t, rel, abs);
            if !within(g, t, rel, abs) && (g - t).abs() > 4.0 * s {
                failures.push(format!("draw {k}: {g} vs true {t} (standard error {s})\n   got {got:?}\n   truth {truth:?}"));
            }
        }
        outside_spec += usize::from(!in_spec);
        for c in 0..3 {
            worst[0] = worst[0].max((got.a_eff[c] / truth.a_eff[c] - 1.0).abs());
            worst[1] = worst[1].max((got.r_eff[c] / truth.r_eff[c] - 1.0).abs());
        }
        worst[2] = worst[2].max((got.delta / truth.delta - 1.0).abs());
        worst[3] = worst[3].max((got.w / truth.w - 1.0).abs());
        worst[4] = worst[4].max((got.eta - truth.eta).abs());
    }
    let z_rms = (z2 / nz as f64).sqrt();
    eprintln!(
        "{draws} draws: worst relative error a_eff {:.4}, R_eff {:.4}, delta {:.4}, w {:.4}; worst |Δη| {:.4}; \
         {outside_spec} draws outside the fixed tolerances (all within 4 standard errors); RMS of error/standard error {z_rms:.3}",
        worst[0], worst[1], worst[2], worst[3], worst[4]
    );
    assert!(failures.is_empty(), "{} failures:\n{}", failures.len(), failures.join("\n"));
    // 2 200 values of (fitted − true)/standard error: for a calibrated fit their RMS is 1 ± 0.015
    // if they were independent (the 11 of one draw are not); 0.9–1.1 allows a tenth of
    // miscalibration, measured 1.003.
    assert!((0.9..1.1).contains(&z_rms), "RMS of (fitted − true)/standard error {z_rms}: the standard errors are not calibrated");
    // At most 2 % of the draws outside the fixed tolerances (and those within 4 standard errors,
    // above); measured 1 of 200, a 15° lobe over a bright substrate (README).
    assert!(outside_spec <= draws as usize / 50, "{outside_spec} of {draws} draws outside the fixed tolerances");
}

/// The paper's closed form, η given, no gloss, no noise: R_eff within 1 % over the realistic
/// spreads, where a naive fixed basis (βmax = 60°, p = 8) is far off (README "The fit", the trap of the closed form).
#[test]
fn closed_form_recovers_r_eff_where_a_naive_basis_does_not() {
    let (mut naive_worst, mut worst_p, mut worst_spread, mut worst_residual): (f64, f64, f64, f64) = (0.0, 0.0, 0.0, 0.0);
    for (k, spread) in [3.0f64, 5.0, 8.0, 11.0, 15.0].into_iter().enumerate() {
        let truth = Effective::new(Rgb([0.3, 0.08, 0.05]), Rgb([0.20, 0.12, 0.05]), spread.to_radians().powi(2), 1.45, 0.05).unwrap();
        let mut m = paper_grid_measurement(&truth, 0.0, k as u64);
        // Remove the gloss exactly: the closed form models glitter and shade only.
        for s in &mut m.samples {
            let t = truth.terms(s.wi, s.wo);
            s.value = t.glitter + t.shade;
        }
        let cf = closed_form::solve_adaptive(&m.samples, 1.45).unwrap();
        // Noise-free data: what is left is the lobe-following basis's own bias. R_eff 1 % is the
        // README's figure (measured ≤ 0.27 %, at 15°), a_eff 1 % (measured ≤ 0.22 %), δ the
        // recovery test's 5 % (measured ≤ 1.5 %, at 15°).
        for c in 0..3 {
            let e = (cf.r_eff[c] / truth.r_eff[c] - 1.0).abs();
            assert!(e < 0.01, "closed-form R_eff at spread {spread}°: {:?} vs {:?}", cf.r_eff, truth.r_eff);
            assert!(
                (cf.a_eff[c] / truth.a_eff[c] - 1.0).abs() < 0.01,
                "closed-form a_eff at spread {spread}°: {:?} vs {:?}",
                cf.a_eff,
                truth.a_eff
            );
        }
        assert!((cf.delta / truth.delta - 1.0).abs() < 0.05, "closed-form δ at spread {spread}°: {} vs {}", cf.delta, truth.delta);
        // The spread search that sets βmax finds the truth's √δ: its Gaussian P(β) is the
        // model's lobe, so only the golden section's tolerance is left (measured ≤ 3.6e-7).
        let est = closed_form::estimate_spread(&m.samples, 1.45);
        worst_spread = worst_spread.max((est / truth.delta.sqrt() - 1.0).abs());
        assert!((est / truth.delta.sqrt() - 1.0).abs() < 1e-5, "estimated spread {}° vs {spread}°", est.to_degrees());
        // Eq. 8's Δ² at the solution: what the basis's bias leaves of the data's energy
        // (measured ≤ 1.4e-8 of it).
        let energy: f64 = m.samples.iter().map(|s| s.value.0.iter().map(|v| v * v).sum::<f64>()).sum();
        worst_residual = worst_residual.max(cf.residual / energy);
        assert!(
            cf.residual >= 0.0 && cf.residual < 1e-6 * energy,
            "closed-form Δ² {} vs Σ BRDF² {energy} at spread {spread}°",
            cf.residual
        );
        // The fitted P(β) itself (Eq. 7 after Eq. 13): normalised over the hemisphere, and near
        // the true lobe exp((cos β − 1)/δ)/(2πδ(1 − e^{−1/δ})) at 0, 1 and 2 spreads.
        let z = flakelab_core::fresnel::gauss_legendre(
            |b: f64| 2.0 * std::f64::consts::PI * cf.p_of_beta(b) * b.sin(),
            0.0,
            cf.basis.beta_max,
            16,
        );
        // 1e-9: the closed form normalises with its own 64-node integrals (measured ≤ 1e-12).
        assert!((z - 1.0).abs() < 1e-9, "∫P(β) dω of the closed form's P at spread {spread}°: {z}");
        let d = truth.delta;
        let lobe = |b: f64| ((b.cos() - 1.0) / d).exp() / (2.0 * std::f64::consts::PI * d * (1.0 - (-1.0 / d).exp()));
        for m in [0.0, 1.0, 2.0] {
            let b = m * d.sqrt();
            let (got, want) = (cf.p_of_beta(b), lobe(b));
            worst_p = worst_p.max((got / want - 1.0).abs());
            // 1 %: the polynomial basis's bias on an exponential lobe (measured ≤ 2.7e-3).
            assert!((got / want - 1.0).abs() < 0.01, "closed-form P({m} spreads) at spread {spread}°: {got} vs the true lobe {want}");
        }
        let naive = closed_form::solve(&m.samples, 1.45, Basis { beta_max: 60f64.to_radians(), terms: 8, non_negative: false });
        if let Ok(n) = naive {
            naive_worst = naive_worst.max((n.r_eff[0] / truth.r_eff[0] - 1.0).abs());
        }
    }
    eprintln!("naive basis (βmax 60°, p 8): worst R_eff error {:.1} %", 100.0 * naive_worst);
    eprintln!("closed-form P(β) at 0–2 spreads: worst relative error {worst_p:.2e}");
    eprintln!("spread search: worst relative error {worst_spread:.2e}; Δ²/Σ BRDF² worst {worst_residual:.2e}");
    // The naive basis misses by orders of magnitude (measured 1e4 times R_eff); 10 % is well
    // clear of the 1 % the lobe-following basis meets.
    assert!(naive_worst > 0.10, "worst R_eff error of the naive basis {naive_worst}: it should fail by far more than 1 %");
}

/// Problems 1 and 2 need p + 2 samples for p basis terms (p coefficients, a_eff and the colour
/// direction): with p + 2 they solve, with p + 1 the error names P(β) and the counts.
#[test]
fn closed_form_needs_two_samples_more_than_basis_terms() {
    let truth = Effective::new(Rgb([0.3, 0.08, 0.05]), Rgb([0.20, 0.12, 0.05]), 8f64.to_radians().powi(2), 1.45, 0.05).unwrap();
    let m = paper_grid_measurement(&truth, 0.0, 3);
    let basis = Basis { beta_max: std::f64::consts::FRAC_PI_2, terms: 4, non_negative: true };
    let few: Vec<_> = m.samples.iter().step_by(37).take(6).cloned().collect();
    assert!(closed_form::solve(&few, 1.45, basis).is_ok(), "6 samples for 4 basis terms should solve");
    let err = closed_form::solve(&few[..5], 1.45, basis).unwrap_err().to_string();
    assert!(err.contains("P(beta)") && err.contains("5 samples for 4 basis terms"), "error with 5 samples for 4 terms: {err}");
}
