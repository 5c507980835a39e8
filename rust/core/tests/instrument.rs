//! Instrument readings against the standards' own definitions, written here independently: the
//! flop index formula at worked values, ASTM E2194's aspecular convention through the readings of
//! a paint whose colour depends on the viewing angle alone, and ISO 2813's receptor apertures.

use flakelab_core::instrument::{
    flop_index, gloss_units, multi_angle, AngleReading, Lab, ASPECULAR_DEG, GLOSS_GEOMETRIES, ILLUMINATION_DEG,
};
use flakelab_core::{Effective, Rgb};

mod common;
use common::{erf, fresnel_textbook as fresnel};

fn reading(aspecular_deg: f64, l: f64) -> AngleReading {
    AngleReading { aspecular_deg, reflectance: Rgb::ZERO, lab: Lab { l, a: 0.0, b: 0.0 } }
}

#[test]
fn flop_index_is_the_x_rite_formula_at_worked_values() {
    // FI = 2.69 (L*15 − L*110)^1.11 / (L*45)^0.86. L* 100, 50, 20: 2.69 · 80^1.11 / 50^0.86.
    let r = [reading(15.0, 100.0), reading(45.0, 50.0), reading(110.0, 20.0)];
    let want = 2.69 * 80f64.powf(1.11) / 50f64.powf(0.86);
    // 1e-12: the same formula in f64 (measured: equal).
    assert!((flop_index(&r) - want).abs() < 1e-12, "flop index {} vs {want}", flop_index(&r));
    // The same worked by hand: 80^1.11 = 129.59, 50^0.86 = 28.92 → 12.05 (a bright metallic's flop);
    // 0.005: the hand value is rounded to two decimals (12.0522).
    assert!((want - 12.05).abs() < 0.005, "flop index of the worked values {want} vs 12.05 by hand");
    // A solid colour, flat L*: no flop; reversed (L*15 < L*110): the sign is kept.
    let flat = [reading(15.0, 60.0), reading(45.0, 60.0), reading(110.0, 60.0)];
    assert_eq!(flop_index(&flat), 0.0, "flop index of a flat L*");
    let rev = [reading(15.0, 20.0), reading(45.0, 50.0), reading(110.0, 100.0)];
    // 1e-12: the same formula with the sign kept (measured: equal).
    assert!((flop_index(&rev) + want).abs() < 1e-12, "reversed flop index {} vs −{want}", flop_index(&rev));
}

#[test]
fn aspecular_angles_follow_astm_e2194() {
    // ASTM E2194: light at 45°, the detector γ from the specular direction, positive towards the
    // illuminator, so it sits at polar angle |45° − γ| (γ = 15°: 30°; −15°: 60°; 110°: 65° on the
    // light's side). A shade-only paint reflects a (1 − r(45°))(1 − r(ϑ)) (π·BRDF, README "The
    // model"), which tells ϑ apart at every aspecular angle.
    let (a, eta) = (0.4, 1.5);
    let paint = Effective::new(Rgb::splat(a), Rgb::ZERO, 0.01, eta, 0.004).unwrap();
    let readings = multi_angle(&paint);
    assert_eq!(readings.iter().map(|r| r.aspecular_deg).collect::<Vec<_>>(), ASPECULAR_DEG.to_vec(), "aspecular angles of the readings");
    for r in &readings {
        let viewer = (ILLUMINATION_DEG - r.aspecular_deg).abs().to_radians();
        let want = a * (1.0 - fresnel(ILLUMINATION_DEG.to_radians(), eta)) * (1.0 - fresnel(viewer, eta));
        // The gloss lobe (w = 0.23°) is 15° or more away: e^{−(15°/0.23°)²/2} ≈ 0. 1e-12: the
        // core's cosine form of Fresnel against the sin/tan form here, f64 rounding (measured ≤ 6e-17).
        assert!(
            (r.reflectance[0] - want).abs() < 1e-12,
            "shade reflectance factor at aspecular {}°: {} vs {want}",
            r.aspecular_deg,
            r.reflectance[0]
        );
    }
}

#[test]
fn gloss_apertures_are_iso_2813s() {
    // ISO 2813, receptor aperture (full angles, in the plane of incidence × perpendicular to it):
    // 20°: 1.8° × 3.6°; 60°: 4.4° × 11.7°; 85°: 4.0° × 6.0°.
    assert_eq!(GLOSS_GEOMETRIES, [(20.0, 1.8, 3.6), (60.0, 4.4, 11.7), (85.0, 4.0, 6.0)], "gloss geometries and apertures");
}

#[test]
fn gloss_units_integrate_iso_2813s_apertures() {
    // A binder whose gloss lobe (w = 1.5°) is about as wide as the receptor apertures, over a
    // black substrate: near the mirror exp((cos α cos β − 1)/w²) is a Gaussian of standard
    // deviation w in each of the aperture's angles, so a receptor of full widths A × B in the
    // plane and across it catches the share erf(A/(2√2 w)) erf(B/(2√2 w)) of the lobe's
    // r_η(σ) per unit irradiance, and the meter reads 100 r_η(σ)/r_glass(σ) times that, with
    // ISO 2813's black glass of n = 1.567.
    let (eta, w) = (1.5, 1.5f64.to_radians());
    let paint = Effective::new(Rgb::ZERO, Rgb::ZERO, 0.01, eta, w).unwrap();
    let iso: [(f64, f64, f64); 3] = [(20.0, 1.8, 3.6), (60.0, 4.4, 11.7), (85.0, 4.0, 6.0)];
    for (got, (sigma, along, across)) in gloss_units(&paint).iter().zip(iso) {
        let share = erf(along.to_radians() / (2.0 * 2f64.sqrt() * w)) * erf(across.to_radians() / (2.0 * 2f64.sqrt() * w));
        let s = sigma.to_radians();
        let want = 100.0 * fresnel(s, eta) / fresnel(s, 1.567) * share;
        // The closed form drops second-order terms: r_η(θd) and cos ϑ/cos σ vary across the
        // aperture in the plane of incidence. 2e-3 at 20° and 60° (measured 2.8e-4, 1.2e-3);
        // 2 % at 85°, where r_η is steep near grazing (measured 1.3 %). A 20°/60° aperture swap
        // changes the share by 2.5×, a full width taken for a half width by 30 % or more.
        let tol = if sigma > 80.0 { 0.02 } else { 2e-3 };
        assert!(
            (got.gloss_units / want - 1.0).abs() < tol,
            "gloss units at {sigma}° of a lobe as wide as the aperture: {} vs {want} from ISO 2813's {along}° × {across}°",
            got.gloss_units
        );
    }
}
