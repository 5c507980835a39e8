//! The renderer's material: what Cycles' closures compute (a reference implementation, tested
//! against Cycles renders in `blender_tests/`), and the weights of those closures fitted to the
//! model per view angle: the table the node group reads.
//!
//! No shading node sees the light direction, so the material is a sum of closures whose colours
//! and roughnesses may depend only on the view angle ϑ (cos ϑ = N·V):
//!
//!   f_mat(wi, wo) = G(ϑ) · Beckmann(α_g(ϑ)) + C(ϑ) · Beckmann(α_f(ϑ)) + B(ϑ) · Beckmann(α_b(ϑ))
//!                 + S(ϑ) · Beckmann(α_s(ϑ)) + A(ϑ) / π
//!
//! with G, C, B, S, A RGB and four Beckmann microfacet lobes (Cycles' Glossy BSDF, no Fresnel):
//! the binder's gloss, and the flake lobe as the sum of a narrow and a broad lobe, which follows
//! the refracted Gaussian seen from air better than one lobe does; α_b = 2.2 α_f for one flake
//! population, and for several (whose spread one ratio cannot hold) α_b/α_f is searched per view
//! angle among 1.6–10 (`view_fit::BROAD_SCALES`); S, the sharp flake lobe (round), is nil but
//! for a paint of several populations whose sharpest is narrower than 4° in air
//! (`view_fit::sharp_flakes`), its energy fitted. Each other lobe may be stretched
//! across the plane of the view (Cycles' anisotropy with the view as the tangent). For each of
//! [`TABLE_COLUMNS`] view angles the roughnesses are searched around the model's own widths (gloss
//! w/√2, flakes η√(2δ), the refracted lobe seen from air) and the colours are the non-negative
//! least-squares fit of the model over light directions all around the hemisphere, each weighed
//! as the rendered pixel's ΔE00 weighs it (`view_fit`); of the candidate fits (gloss lobe round or
//! mirror-centred, emphasis on the plane of incidence or on the rest, flake lobes round or
//! stretched) the column keeps the one nearest the model in ΔE00. The remaining error — the
//! model's light-side factors tη(σ) and the refracted lobe's shape, which no view-only weight can
//! follow — is measured by [`fidelity`].

mod closure;
mod export;
mod fidelity;
mod principled;
mod sparkle;
mod standard;
mod table;
mod view_fit;

pub use closure::{beckmann, beckmann_aniso};
pub use export::{albedos_at_normal_view, openpbr_start, read_table_exr, write_table_exr};
pub use fidelity::{
    delta_e_of_brdf, fidelity, fidelity_geometries, fidelity_geometries_out_of_plane, fidelity_out_of_plane, stats, uniform_world,
    FIDELITY_GAMMA_DEG, FIDELITY_SIGMA_DEG, OUT_OF_PLANE_PHI_DEG, OUT_OF_PLANE_THETA_DEG, UNIFORM_WORLD_VIEWS_DEG,
};
pub use principled::{eval as principled_eval, table_values as principled_table_values, CyclesCoat, Distribution, OpenPbr};
pub use sparkle::{jitter_coverage, sparkle, Sparkle, GLINT};
pub use standard::{export_error, fit_geometries, fit_standard, openpbr, usd_preview, Standard, StandardFit, Target};
pub use table::{
    column_cos, cycles_alpha, fit_table, fit_table_with, gloss_ratio, row_v, texel_u, texel_u_coefficients, GlossShape, MaterialTable,
    BROAD, ROW_NAMES, TABLE_COLUMNS, TABLE_ROWS,
};

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn beckmann_is_normalised_and_reciprocal() {
        // ∫ D cos θh dω = 1 for the Beckmann distribution: check through the BSDF at normal
        // incidence, where G₂ ≈ 1 for a narrow lobe: ∫ f cos ϑ dω ≈ 1.
        let alpha: f64 = 0.1;
        let wi = [0.0, 0.0, 1.0];
        let n = 400;
        let mut sum = 0.0;
        for i in 0..n {
            let t = (i as f64 + 0.5) / n as f64 * 0.8;
            for j in 0..64 {
                let ph = (j as f64 + 0.5) / 64.0 * 2.0 * PI;
                let wo = [t.sin() * ph.cos(), t.sin() * ph.sin(), t.cos()];
                sum += beckmann(wi, wo, alpha) * wo[2] * t.sin() * (0.8 / n as f64) * (2.0 * PI / 64.0);
            }
        }
        assert!((sum - 1.0).abs() < 0.01, "{sum}");
        let (a, b) = ([0.3, 0.1, 0.95f64.sqrt()], [-0.5, 0.2, 0.71f64.sqrt()]);
        assert!((beckmann(a, b, 0.2) - beckmann(b, a, 0.2)).abs() < 1e-15);
    }

    #[test]
    fn table_exr_round_trips_pixels_and_provenance() {
        let lut = fit_table(&crate::synth::sample_paint());
        let dir = std::env::temp_dir().join(format!("flakelab_exr_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.exr").to_string_lossy().to_string();
        write_table_exr(&lut, &path, &[("paint", "sample → red".into()), ("version", crate::VERSION.into())]).unwrap();
        let (attrs, px) = read_table_exr(&path).unwrap();
        assert_eq!(px, lut.pixels());
        assert!(attrs.contains(&("flakelab:paint".to_string(), "sample ? red".to_string())), "{attrs:?}");
        assert!(attrs.iter().any(|(k, v)| k == "flakelab:version" && v == crate::VERSION));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_table_exr_claiming_a_huge_size_is_refused_before_allocating() {
        // A G-buffer seed of the fuzz harness whose header claims 100000 × 100000 pixels (the
        // exr crate would allocate 160 GB for its RGBA before reading a pixel).
        let seed = concat!(env!("CARGO_MANIFEST_DIR"), "/../fuzz/seeds/gbuffer/zip-claims-100000x100000");
        let e = read_table_exr(seed).unwrap_err().to_string();
        assert!(e.contains("claims 100000×100000 pixels") && e.contains("a table has 32×8"), "{e}");
    }

    #[test]
    fn jittered_grid_coverage_has_the_small_ball_limit() {
        // Small balls do not overlap: f → (4/3)πr³ (one point per unit cell).
        for r in [0.1, 0.2] {
            let want = 4.0 / 3.0 * PI * r * r * r;
            assert!((jitter_coverage(r) - want).abs() < 0.1 * want + 0.003, "{r}: {} vs {want}", jitter_coverage(r));
        }
        assert!(jitter_coverage(1.5) > 0.99 && jitter_coverage(0.0) == 0.0);
    }

    #[test]
    fn the_table_material_follows_the_model() {
        let p = crate::synth::sample_paint();
        let lut = fit_table(&p);
        let (median, p95, max) = stats(fidelity(&p, &lut).iter().map(|x| x.2).collect());
        // At most half the naive Principled baseline (README, "The paint material") (median 3.3, p95 23).
        assert!(median <= 1.6 && p95 <= 11.0, "median {median:.2}, p95 {p95:.2}, max {max:.2}");
        // Out of the plane of incidence, the gloss lobe stretched about the mirror direction (the
        // table this paint gets) is much nearer the model than a round Beckmann lobe: median 1.8
        // against 3.7, p95 11.6 against 24.9 (README "The paint material").
        let (median, p95, max) = stats(fidelity_out_of_plane(&p, &lut));
        let (m0, q0, _) = stats(fidelity_out_of_plane(&p, &fit_table_with(&p, GlossShape::Round)));
        assert!(
            median <= 0.6 * m0 && p95 <= 0.6 * q0,
            "out of plane: median {median:.2}, p95 {p95:.2}, max {max:.2} (round lobe {m0:.2}, {q0:.2})"
        );
    }

    #[test]
    fn the_anisotropic_lobe_is_cycles_beckmann_stretched() {
        // No anisotropy: the isotropic lobe, bit for bit.
        let (wi, wo) = ([0.3, 0.2, 0.93f64.sqrt()], [-0.5, 0.1, 0.74f64.sqrt()]);
        assert!((beckmann_aniso(wi, wo, 0.2, 0.0) / beckmann(wi, wo, 0.2) - 1.0).abs() < 1e-12);
        // Normalised like any microfacet lobe: for a view near the normal (10°, so the tangent is
        // defined) and a narrow lobe (G₂ ≈ 1), ∫ f cos σ dωi = ∫ D (wo·h)/cos ϑ dωh ≈ 1, whatever
        // the anisotropy (the frame is fixed by wo).
        let (sv, cv) = 10f64.to_radians().sin_cos();
        let wo = [sv, 0.0, cv];
        for a in [0.0, 0.3, 0.6, -0.4] {
            let (alpha, n) = (0.05, 600);
            let mut sum = 0.0;
            for i in 0..n {
                let t = (i as f64 + 0.5) / n as f64 * 0.6;
                for j in 0..128 {
                    let ph = (j as f64 + 0.5) / 128.0 * 2.0 * PI;
                    // Light directions around the mirror of wo, (−sin ϑ, 0, cos ϑ).
                    let (_, wi) = crate::geometry::specular_centred(10.0, t.to_degrees(), ph.to_degrees());
                    sum += beckmann_aniso(wi, wo, alpha, a) * wi[2] * t.sin() * (0.6 / n as f64) * (2.0 * PI / 128.0);
                }
            }
            assert!((sum - 1.0).abs() < 0.02, "a {a}: {sum}");
        }
        // Cycles' (α, a) gives back the widths asked for: α_x = α(1 − a), α_y = α/(1 − a), or for
        // a < 0 α_x = α/(1 + a), α_y = α(1 + a).
        for (ax, r) in [(0.05, 2.0), (0.1, 0.5), (0.02, 30.0)] {
            let (alpha, a) = cycles_alpha(ax, r);
            let (x, y) = if a >= 0.0 { (alpha * (1.0 - a), alpha / (1.0 - a)) } else { (alpha / (1.0 + a), alpha * (1.0 + a)) };
            assert!((x - ax).abs() < 1e-12 && (y / x - r).abs() < 1e-9, "{ax} {r}: {x} {y}");
        }
    }

    #[test]
    fn stretched_by_one_over_cos_the_gloss_lobe_is_round_about_the_mirror() {
        // At view ϑ, light a small angle Θ from the view's mirror direction in the plane and
        // across it: a Beckmann lobe of ratio 1/cos ϑ falls off alike both ways (the model's
        // gloss lobe e^{(cos Θ − 1)/w²} does by construction), a round one does not.
        for view in [30.0f64, 50.0, 65.0] {
            let (sv, cv) = view.to_radians().sin_cos();
            let wo = [sv, 0.0, cv];
            // A narrow lobe, so that D's fall-off dominates the slower factors (1/cos σ, G₂).
            let (alpha, a) = cycles_alpha(0.01, gloss_ratio(cv));
            let theta = 0.008f64;
            // Light around the mirror direction of wo, (−sin ϑ, 0, cos ϑ): in the plane, then across it.
            let along = [-(view.to_radians() + theta).sin(), 0.0, (view.to_radians() + theta).cos()];
            let across = [-sv * theta.cos(), theta.sin(), cv * theta.cos()];
            // f cos σ: the lobe's fall-off without the light's foreshortening in 1/(4 cos σ cos ϑ).
            let lobe = |l: [f64; 3], a: f64, alpha: f64| beckmann_aniso(l, wo, alpha, a) * l[2];
            let peak = lobe([-sv, 0.0, cv], a, alpha);
            let (fa, fc) = (lobe(along, a, alpha) / peak, lobe(across, a, alpha) / peak);
            assert!((fa.ln() / fc.ln() - 1.0).abs() < 0.1, "view {view}: falloff along {fa:.4}, across {fc:.4}");
            let peak0 = lobe([-sv, 0.0, cv], 0.0, 0.01);
            let (fa0, fc0) = (lobe(along, 0.0, 0.01) / peak0, lobe(across, 0.0, 0.01) / peak0);
            assert!((fa0.ln() / fc0.ln() - 1.0).abs() > 0.2, "view {view}: a round lobe is round too? {fa0:.4} {fc0:.4}");
        }
    }
}
