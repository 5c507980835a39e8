//! The exact preview's kernel against the model (Eq. 1) and its own plain reference, on
//! G-buffers built here in closed form (a flat patch, a sphere); the cache file's faults.

use flakelab_core::material::fidelity_geometries;
use flakelab_core::model::Effective;
use flakelab_core::presets::preset;
use flakelab_core::preview::gbuffer::{Camera, GBuffer, Light};
use flakelab_core::preview::{shade_reference, FrameOptions, Preview};
use flakelab_core::Rgb;

mod common;
use common::meta;

fn unit(v: [f64; 3]) -> [f64; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    v.map(|x| x / l)
}

/// A flat patch z = 0 seen by an orthographic camera along −wo, lit by a sun from wi with
/// irradiance `e0` at normal incidence: E = e0·cos σ at every pixel.
fn flat_patch(wi: [f64; 3], wo: [f64; 3], e0: [f32; 3]) -> GBuffer {
    let (w, h) = (8, 6);
    let cam = Camera { position: [wo[0] * 5.0, wo[1] * 5.0, wo[2] * 5.0], forward: wo.map(|v| -v), ortho: true, pixel_scale: 1e-3 };
    let m = meta(w, h, cam, vec![Light::Sun { name: "sun".into(), direction: wi, angle: 0.0 }]);
    let n = w * h;
    let cos = wi[2] as f32;
    GBuffer {
        meta: m,
        mask: (0..n).map(|i| if i % 7 == 3 { 0.0 } else { 1.0 }).collect(),
        coverage: (0..n).map(|i| if i % 7 == 3 { 0.0 } else { 1.0 }).collect(),
        position: (0..n).map(|i| [(i % w) as f32 * 1e-3, (i / w) as f32 * 1e-3, 0.0]).collect(),
        normal: vec![[0.0, 0.0, 1.0]; n],
        backdrop: vec![[0.25, 0.5, 0.75]; n],
        irradiance: vec![(0..n).map(|i| if i % 7 == 3 { [0.0; 3] } else { e0.map(|v| v * cos) }).collect()],
        env: None,
    }
}

/// A unit sphere at the origin seen by a perspective camera on −y, lit by the given lights, each
/// with irradiance e_l·max(cos, 0) (a convex body shadows itself only by the cosine).
fn sphere(w: usize, h: usize, lights: Vec<(Light, [f32; 3])>) -> GBuffer {
    let eye = [0.3, -4.0, 0.5];
    let forward = unit([-0.3, 4.0, -0.5]);
    let up0 = [0.0, 0.0, 1.0];
    let right = unit([
        forward[1] * up0[2] - forward[2] * up0[1],
        forward[2] * up0[0] - forward[0] * up0[2],
        forward[0] * up0[1] - forward[1] * up0[0],
    ]);
    let up = [
        right[1] * forward[2] - right[2] * forward[1],
        right[2] * forward[0] - right[0] * forward[2],
        right[0] * forward[1] - right[1] * forward[0],
    ];
    let px = 0.6 / w as f64; // radians per pixel at the centre
    let cam = Camera { position: eye, forward, ortho: false, pixel_scale: px };
    let n = w * h;
    let mut g = GBuffer {
        meta: meta(w, h, cam, lights.iter().map(|l| l.0.clone()).collect()),
        mask: vec![0.0; n],
        coverage: vec![0.0; n],
        position: vec![[0.0; 3]; n],
        normal: vec![[0.0, 0.0, 1.0]; n],
        backdrop: vec![[0.1, 0.1, 0.1]; n],
        irradiance: vec![vec![[0.0; 3]; n]; lights.len()],
        env: None,
    };
    for y in 0..h {
        for x in 0..w {
            let (sx, sy) = ((x as f64 + 0.5 - w as f64 / 2.0) * px, (h as f64 / 2.0 - y as f64 - 0.5) * px);
            let d = unit([0, 1, 2].map(|c| forward[c] + sx * right[c] + sy * up[c]));
            // |eye + t d| = 1
            let b = eye.iter().zip(d).map(|(e, d)| e * d).sum::<f64>();
            let c = eye.iter().map(|e| e * e).sum::<f64>() - 1.0;
            let disc = b * b - c;
            if disc <= 0.0 {
                continue;
            }
            let t = -b - disc.sqrt();
            let p = [0, 1, 2].map(|k| eye[k] + t * d[k]);
            let i = y * w + x;
            g.mask[i] = 1.0;
            g.coverage[i] = 1.0;
            g.position[i] = p.map(|v| v as f32);
            g.normal[i] = p.map(|v| v as f32);
            for (l, (light, e)) in lights.iter().enumerate() {
                let wi = match light {
                    Light::Sun { direction, .. } => *direction,
                    Light::Point { position, .. } | Light::Area { position, .. } => unit([0, 1, 2].map(|k| position[k] - p[k])),
                };
                let cos = (wi[0] * p[0] + wi[1] * p[1] + wi[2] * p[2]).max(0.0) as f32;
                g.irradiance[l][i] = e.map(|v| v * cos);
            }
        }
    }
    g
}

fn paints() -> Vec<Effective> {
    ["silver-metallic", "blue-metallic", "white-pearl", "solid-yellow"].iter().map(|n| preset(n).unwrap().effective).collect()
}

#[test]
fn flat_patch_pixels_equal_the_brdf_times_cos_times_light_to_1e4() {
    let e0 = [3.0f32, 2.0, 1.5];
    let mut worst = 0.0f64;
    for p in paints() {
        for (s, g, wi, wo) in fidelity_geometries() {
            let gb = flat_patch(wi, wo, e0);
            let mut pv = Preview::new(&gb);
            let img = pv.shade(&p, FrameOptions::default()).to_vec();
            let f = p.eval(wi, wo);
            for i in 0..gb.mask.len() {
                for c in 0..3 {
                    let got = img[4 * i + c] as f64;
                    let want = if gb.mask[i] > 0.0 { f[c] * e0[c] as f64 * wi[2] } else { gb.backdrop[i][c] as f64 };
                    let rel = (got - want).abs() / want.abs().max(1e-30);
                    worst = worst.max(rel);
                    // 1e-4: the README's figure; the kernel works in f32 (2.6e-7 measured).
                    assert!(rel < 1e-4, "flat-patch pixel at σ {s} γ {g} channel {c}: preview {got:e}, model {want:e}");
                }
            }
        }
    }
    println!("flat patch: worst relative difference {worst:.2e}");
}

#[test]
fn sphere_kernel_equals_the_plain_reference_for_points_and_suns() {
    let lights = vec![
        (Light::Sun { name: "sun".into(), direction: unit([0.5, -0.6, 0.7]), angle: 0.0 }, [2.0, 2.0, 1.8]),
        (Light::Point { name: "p".into(), position: [-3.0, -2.0, 1.0], radius: 0.0 }, [0.7, 0.8, 1.0]),
        (Light::Sun { name: "low".into(), direction: unit([-0.2, -0.1, -0.3]), angle: 0.0 }, [0.5, 0.5, 0.5]),
    ];
    let gb = sphere(96, 72, lights);
    for p in paints() {
        let reference = shade_reference(&gb, |wi, wo| p.eval(wi, wo));
        for threads in [1, 2, 3] {
            let mut pv = Preview::new(&gb);
            let img = pv.shade(&p, FrameOptions { threads, ..Default::default() }).to_vec();
            let peak = reference.iter().flatten().fold(0.0f64, |a, &b| a.max(b));
            for (i, r) in reference.iter().enumerate() {
                for c in 0..3 {
                    let got = img[4 * i + c] as f64;
                    // 1e-4 relative, the README's figure, with a floor of 1e-6 of the frame's peak
                    // for the darkest pixels: the kernel works in f32 (measured 3.6e-7 relative,
                    // 2e-10 of the peak below 1e-3 of it).
                    assert!(
                        (got - r[c]).abs() <= 1e-4 * r[c].abs() + 1e-6 * peak,
                        "sphere pixel {i} channel {c} ({threads} threads): kernel {got:e} vs plain reference {:e}",
                        r[c]
                    );
                }
            }
        }
    }
}

#[test]
fn a_small_area_light_shades_like_a_point_and_a_large_one_spreads_the_highlight_keeping_its_energy() {
    let p = preset("silver-metallic").unwrap().effective;
    let at = [2.0, -3.0, 2.5];
    let to_centre = unit(at.map(|v| -v));
    let area = |a: f64| vec![(Light::Area { name: "a".into(), position: at, normal: to_centre, area: a }, [10.0, 10.0, 10.0])];
    let point = vec![(Light::Point { name: "p".into(), position: at, radius: 0.0 }, [10.0, 10.0, 10.0])];
    let shade = |l| {
        let gb = sphere(128, 96, l);
        let mut pv = Preview::new(&gb);
        pv.shade(&p, FrameOptions::default()).to_vec()
    };
    let (pt, tiny, big) = (shade(point), shade(area(1e-6)), shade(area(1.0)));
    let sum = |v: &[f32]| v.chunks(4).map(|c| c[1] as f64).sum::<f64>();
    let peak = |v: &[f32]| v.chunks(4).map(|c| c[1]).fold(0.0f32, f32::max);
    // A 1e-6 m² light (α ≈ 1.4e-4 rad) widens the gloss lobe by α²/4 ≈ 5e-9 against w² ≈ 1.7e-4,
    // 3e-5 of its peak: measured 3.2e-5 relative; 1e-4 allows three times that.
    for (a, b) in pt.iter().zip(&tiny) {
        assert!((a - b).abs() <= 1e-4 * a.abs() + 1e-7, "pixel of a point light {a} vs a 1e-6 m² area light {b}");
    }
    // A 1 m² light at about 4 m (α ≈ 7°) against w ≈ 0.013 (0.74°) of this paint: the peak drops,
    // the total over the image (the highlight's energy) stays within a few per cent: 3 % against
    // a measured change of 0.7 %.
    println!("area light: peak {} → {}, energy ratio {:.4}", peak(&pt), peak(&big), sum(&big) / sum(&pt));
    assert!(peak(&big) < peak(&pt), "peak pixel under the area light {} vs the point light {}", peak(&big), peak(&pt));
    let (s0, s1) = (sum(&pt), sum(&big));
    assert!((s1 / s0 - 1.0).abs() < 0.03, "green summed over the image: point light {s0}, area light {s1}");
}

#[test]
fn sparkle_keeps_the_mean_and_fades_with_distance() {
    let p = preset("silver-metallic").unwrap().effective;
    let density = preset("silver-metallic").unwrap().attributes.unwrap().get(flakelab_core::design::Attribute::SparkleDensity);
    let sun = vec![(Light::Sun { name: "sun".into(), direction: unit([0.3, -0.7, 0.6]), angle: 0.01 }, [3.0, 3.0, 3.0])];
    let mut gb = sphere(160, 120, sun);
    let contrast = |gb: &GBuffer| {
        let mut pv = Preview::new(gb);
        let plain = pv.shade(&p, FrameOptions::default()).to_vec();
        let sp = pv.shade(&p, FrameOptions { sparkle_density: Some(density), ..Default::default() }).to_vec();
        let (mut a, mut b, mut dev) = (0.0, 0.0, 0.0);
        for (x, y) in plain.chunks(4).zip(sp.chunks(4)) {
            a += x[1] as f64;
            b += y[1] as f64;
            dev += ((y[1] - x[1]) as f64).powi(2);
        }
        (b / a, (dev / plain.len() as f64 * 4.0).sqrt() / (a / plain.len() as f64 * 4.0))
    };
    // A close view (1 mm² pixels hold a few hundred flakes): visible sparkle, mean kept.
    gb.meta.camera.pixel_scale = 2e-4;
    let (mean_close, c_close) = contrast(&gb);
    // Far (pixels 100× larger in area): the contrast falls by about 10×.
    gb.meta.camera.pixel_scale = 2e-3;
    let (mean_far, c_far) = contrast(&gb);
    println!("sparkle: mean ratio close {mean_close:.4} far {mean_far:.4}, contrast close {c_close:.3} far {c_far:.3}");
    // The mean kept to 0.5 %, the README's figure (measured 0.42 % close, 0.05 % far): the
    // quantile is a hash of pixel and light, so the figure is the same on every run.
    assert!((mean_close - 1.0).abs() < 0.005, "sparkle/plain mean ratio close {mean_close}");
    assert!((mean_far - 1.0).abs() < 0.005, "sparkle/plain mean ratio far {mean_far}");
    // Contrast as 1/√λ: 100× the flakes per pixel is 10× less contrast (measured 1.91 → 0.19,
    // 10.0×); the test asks for half that fall, and for visible sparkle close (0.05).
    assert!(c_close > 0.05, "sparkle contrast close {c_close}");
    assert!(c_far < c_close / 5.0, "sparkle contrast close {c_close}, far {c_far}");
}

#[test]
fn cache_file_round_trips_and_faults_are_named() {
    let gb = sphere(40, 30, vec![(Light::Sun { name: "Sonne ☀".into(), direction: unit([0.3, -0.7, 0.6]), angle: 0.02 }, [1.0, 2.0, 3.0])]);
    let dir = std::env::temp_dir().join(format!("flakelab_gbuffer_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("front.exr").to_string_lossy().to_string();
    gb.write(&path).unwrap();
    let back = GBuffer::read(&path).unwrap();
    assert_eq!(back, gb);
    // Truncated: an error naming the file, never a partial image.
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let e = GBuffer::read(&path).unwrap_err().to_string();
    assert!(e.contains("front.exr") && e.contains("not a readable EXR"), "{e}");
    // Missing.
    std::fs::remove_file(&path).unwrap();
    let e = GBuffer::read(&path).unwrap_err().to_string();
    assert!(e.contains("front.exr"), "{e}");
    // Another EXR (no flakelab header).
    flakelab_core::material::write_table_exr(&flakelab_core::material::fit_table(&paints()[0]), &path, &[]).unwrap();
    let e = GBuffer::read(&path).unwrap_err().to_string();
    assert!(e.contains("not a Flakelab G-buffer"), "{e}");
    // Stale: a key that is not the scene's.
    gb.write(&path).unwrap();
    let e = GBuffer::read_for(&path, "k2").unwrap_err().to_string();
    assert!(e.contains("stale"), "{e}");
    assert!(GBuffer::read_for(&path, "k1").is_ok());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn backdrop_shows_where_there_is_no_paint_and_rgb_is_not_mixed() {
    let gb = flat_patch(unit([-0.3, 0.0, 0.9]), unit([0.2, 0.0, 0.95]), [1.0, 0.0, 0.0]);
    let p = paints()[1];
    let mut pv = Preview::new(&gb);
    let img = pv.shade(&p, FrameOptions::default()).to_vec();
    for i in 0..gb.mask.len() {
        if gb.mask[i] == 0.0 {
            assert_eq!(&img[4 * i..4 * i + 3], &[0.25, 0.5, 0.75]);
        } else {
            assert!(img[4 * i] > 0.0 && img[4 * i + 1] == 0.0 && img[4 * i + 2] == 0.0);
        }
        assert_eq!(img[4 * i + 3], 1.0);
    }
    let _ = Rgb::ZERO;
}

/// The environment's reflection (deviation 3) under a uniform world of radiance 1 on a flat
/// patch: the gloss and flake terms of a pixel equal the model's gloss and glitter integrated over
/// the hemisphere, ∫ f cos σ dωi (a fine quadrature of Eq. 1): the lobes' albedo tables make
/// the mirror-direction approximation exact for a uniform world (without them 5–45 % too bright
/// for the broad lobes at 60°).
#[test]
fn a_uniform_world_reflects_as_the_model_integrated_over_the_hemisphere() {
    use flakelab_core::preview::gbuffer::EnvGloss;
    for name in ["silver-metallic", "blue-metallic", "white-pearl"] {
        let p = preset(name).unwrap().effective;
        for view_deg in [15.0f64, 35.0, 60.0] {
            let v = view_deg.to_radians();
            let wo = [v.sin(), 0.0, v.cos()];
            let mut g = flat_patch([0.0, 0.0, 1.0], wo, [0.0; 3]);
            let n = g.mask.len();
            let widths = flakelab_core::preview::envgloss::WIDTHS.to_vec();
            g.env = Some(EnvGloss { lights: vec![0], widths: widths.clone(), radiance: vec![vec![[1.0; 3]; n]; widths.len()] });
            let mut pv = Preview::new(&g);
            let img = pv.shade(&p, FrameOptions { sparkle_density: None, threads: 1 }).to_vec();
            // ∫ (gloss + glitter) cos σ dωi by the midpoint rule in (cos σ, φ): at 15° a step in
            // σ is 0.07° and in φ 0.06°, fine for silver's 0.74° gloss (views near 0° need a
            // finer grid in cos σ, where it is coarsest).
            let (nu, nphi) = (3000, 1440);
            let mut want = [0.0f64; 3];
            for i in 0..nu {
                let u = (i as f64 + 0.5) / nu as f64; // cos σ
                let s = (1.0 - u * u).sqrt();
                for j in 0..nphi {
                    let phi = (j as f64 + 0.5) / nphi as f64 * 2.0 * std::f64::consts::PI;
                    let wi = [s * phi.cos(), s * phi.sin(), u];
                    let t = p.terms(wi, wo);
                    let dw = (1.0 / nu as f64) * (2.0 * std::f64::consts::PI / nphi as f64);
                    for c in 0..3 {
                        want[c] += (t.gloss + t.glitter[c]) * u * dw;
                    }
                }
            }
            for c in 0..3 {
                let got = img[c] as f64; // pixel 0
                                         // The tables' interpolation and quadratures: 1 % (measured within 0.5 %).
                assert!(
                    (got / want[c] - 1.0).abs() < 0.01,
                    "{name} at {view_deg}°, channel {c}: preview {got}, model integrated {}",
                    want[c]
                );
            }
        }
    }
}
