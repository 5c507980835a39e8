//! Criterion benchmark: one preview frame at 640×480 with
//! 4 lights and with 16 environment directions, on 2 threads (targets 10 ms and 30 ms; the
//! paper: 200 ms for one light). The worst case: every pixel is paint (a plane filling the
//! frame); the default scene's views have 20–45 % paint pixels (`blender_tests/bench_preview.py`
//! measures those, and the whole slider → image path in Blender).

use criterion::{criterion_group, criterion_main, Criterion};
use flakelab_core::presets::preset;
use flakelab_core::preview::gbuffer::{Camera, GBuffer, Light, Meta, FORMAT};
use flakelab_core::preview::{FrameOptions, Preview};
use std::hint::black_box;

fn unit(v: [f64; 3]) -> [f64; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    v.map(|x| x / l)
}

/// A floor z = 0 filling a 640×480 frame seen from 1.2 m at 35° down, lit by `lights`.
fn plane(lights: Vec<Light>) -> GBuffer {
    let (w, h) = (640usize, 480usize);
    let eye = [0.0, -1.6, 1.2];
    let forward = unit([0.0, 1.6, -1.2]);
    let right = [1.0, 0.0, 0.0];
    let up = unit([0.0, 1.2, 1.6]);
    let px = 0.7 / w as f64;
    let n = w * h;
    let mut g = GBuffer {
        meta: Meta {
            format: FORMAT.into(),
            view: "bench".into(),
            scene_key: "b".into(),
            width: w,
            height: h,
            camera: Camera { position: eye, forward, ortho: false, pixel_scale: px },
            lights: lights.clone(),
            paint_index: 1,
            group_prefix: String::new(),
            made_by: "bench".into(),
        },
        mask: vec![1.0; n],
        coverage: vec![1.0; n],
        position: vec![[0.0; 3]; n],
        normal: vec![[0.0, 0.0, 1.0]; n],
        backdrop: vec![[0.0; 3]; n],
        irradiance: vec![vec![[0.0; 3]; n]; lights.len()],
        env: None,
    };
    for y in 0..h {
        for x in 0..w {
            let (sx, sy) = ((x as f64 + 0.5 - w as f64 / 2.0) * px, (h as f64 / 2.0 - y as f64 - 0.5) * px);
            let d = unit([0, 1, 2].map(|c| forward[c] + sx * right[c] + sy * up[c]));
            let t = -eye[2] / d[2];
            let p = [eye[0] + t * d[0], eye[1] + t * d[1], 0.0];
            let i = y * w + x;
            g.position[i] = p.map(|v| v as f32);
            for (l, light) in lights.iter().enumerate() {
                let wi = match light {
                    Light::Sun { direction, .. } => *direction,
                    Light::Point { position, .. } | Light::Area { position, .. } => unit([0, 1, 2].map(|k| position[k] - p[k])),
                };
                g.irradiance[l][i] = [wi[2].max(0.0) as f32; 3];
            }
        }
    }
    g
}

fn bench_preview(c: &mut Criterion) {
    let paint = preset("blue-metallic").unwrap();
    let density = paint.attributes.unwrap().get(flakelab_core::design::Attribute::SparkleDensity);
    let rig = vec![
        Light::Area { name: "key".into(), position: [2.0, -1.0, 3.0], normal: unit([-2.0, 1.0, -3.0]), area: 4.0 },
        Light::Area { name: "fill".into(), position: [-3.0, -1.0, 1.5], normal: unit([3.0, 1.0, -1.5]), area: 16.0 },
        Light::Area { name: "rim".into(), position: [-0.5, 3.0, 2.0], normal: unit([0.5, -3.0, -2.0]), area: 2.25 },
        Light::Point { name: "spot".into(), position: [0.5, -2.0, 2.0], radius: 0.05 },
    ];
    let env: Vec<Light> = (0..16)
        .map(|k| {
            let (phi, z) = (k as f64 * 2.399963, 1.0 - (k as f64 + 0.5) / 16.0);
            let r = (1.0 - z * z).sqrt();
            Light::Sun { name: format!("env{k}"), direction: [r * phi.cos(), r * phi.sin(), z], angle: 0.5 }
        })
        .collect();
    let mut g = c.benchmark_group("preview_640x480_all_paint");
    g.sample_size(30);
    for (name, lights) in [("4_lights", rig), ("16_env_directions", env)] {
        let gb = plane(lights);
        let mut pv = Preview::new(&gb);
        let mut e = paint.effective;
        for threads in [1, 2] {
            for sparkle in [false, true] {
                let opts = FrameOptions { sparkle_density: sparkle.then_some(density), threads };
                let mut k = 0u32;
                g.bench_function(format!("{name}_{threads}_threads{}", if sparkle { "_sparkle" } else { "" }), |b| {
                    b.iter(|| {
                        // A slider move: the gloss width alternates (η fixed, as in a design session).
                        k = k.wrapping_add(1);
                        e.w = if k.is_multiple_of(2) { 0.05 } else { 0.06 };
                        black_box(pv.shade(black_box(&e), opts).len())
                    })
                });
            }
        }
        println!("{name}: {} paint pixels, {:.1} MB loaded", pv.paint_pixels(), pv.memory_bytes() as f64 / 1e6);
    }
    g.finish();
}

criterion_group!(benches, bench_preview);
criterion_main!(benches);
