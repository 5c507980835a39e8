//! The per-view fit's tests: its weights, its agreement with the table.

use super::*;

#[test]
fn grazing_lights_do_not_pull_the_shade_down() {
    // White pearl seen at 30°, lit from the viewer's side away from the lobes (σ −30…−60°,
    // the model 0.064–0.070 of 1/sr in green, nearly all shade). Weighed by 1/f^{4/3} alone,
    // the lights within 10° of the horizon (where tη(σ) → 0, the model 0.016–0.03) pulled the
    // table's shade down: −16 % at −30° to −50°. Weighed as they light a pixel: −5.3 % to 0
    // (measured).
    let p = crate::presets::preset("white-pearl").unwrap().effective;
    let lut = super::super::table::fit_table(&p);
    let v = 30f64.to_radians();
    let wo = [v.sin(), 0.0, v.cos()];
    for s in [-30.0f64, -40.0, -50.0, -60.0] {
        let s = s.to_radians();
        let wi = [-s.sin(), 0.0, s.cos()];
        let (got, want) = (lut.eval(wi, wo)[1], p.eval(wi, wo)[1]);
        assert!((got / want - 1.0).abs() < 0.06, "σ {:.0}°: the table {got:.4}, the model {want:.4}", s.to_degrees());
    }
}

#[test]
fn a_columns_closures_are_what_the_table_computes_there() {
    // The candidates are compared through the lobes' cached values at the scoring lights;
    // the table (Cycles' reference) computes the same closures from the stored α and
    // anisotropy: at a column's own view angle the two agree to rounding.
    let p = crate::presets::preset("blue-metallic").unwrap().effective;
    let lut = super::super::table::fit_table(&p);
    for k in [3, 12, 20, 31] {
        let cv = super::super::table::column_cos(k);
        let fit = fit_view(&p, cv, &[GlossShape::Round, GlossShape::MirrorCentred]);
        let wo = [(1.0 - cv.max(0.02).powi(2)).sqrt(), 0.0, cv.max(0.02)];
        let scoring = Scoring::new(&p, wo, true);
        let lobes = Lobes::new(&scoring.lights, wo);
        for (wi, v) in scoring.lights.iter().zip(fit.values(&lobes)) {
            let t = lut.eval(*wi, wo);
            for c in 0..3 {
                assert!((v[c] - t[c]).abs() <= 1e-9 * (1.0 + t[c]), "column {k}, light {wi:?}: {v:?} vs {t:?}");
            }
        }
    }
}
