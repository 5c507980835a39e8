//! Criterion benchmark: the exact preview's pass traced by the core (`preview::trace`) at
//! 640×480 — a UV sphere of 3 968 triangles on a floor, lit by 3 area lights and the 16
//! directions of a uniform sky (the default scene's rig), seen whole (a quarter of the pixels
//! paint) and from close up (every pixel paint, the costliest view). Target: the pass ≤ 5 s a
//! view; `blender_tests/bench_preview.py` times it in Blender on the default scene's views, the
//! file's write included.

use criterion::{criterion_group, criterion_main, Criterion};
use flakelab_core::preview::envmap::median_cut;
use flakelab_core::preview::gbuffer::{Camera, Light, Meta, FORMAT};
use flakelab_core::preview::trace::{trace, Frame, Setup, Source, Specular, Surface};
use std::f64::consts::PI;
use std::hint::black_box;

fn unit(v: [f64; 3]) -> [f64; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    v.map(|x| x / l)
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// A UV sphere (64 × 32, radius 0.45 on the floor) and the floor's quad: corners, smooth
/// normals, object per triangle (0 paint, 1 floor).
fn scene() -> (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<u32>) {
    let (mut v, mut n, mut o) = (Vec::new(), Vec::new(), Vec::new());
    let at = |i: usize, j: usize| {
        let (th, ph) = (PI * j as f64 / 32.0, 2.0 * PI * i as f64 / 64.0);
        let d = [th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()];
        ([(0.45 * d[0]) as f32, (0.45 * d[1]) as f32, (0.45 + 0.45 * d[2]) as f32], d.map(|x| x as f32))
    };
    for j in 0..32 {
        for i in 0..64 {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            for tri in [[a, b, c], [a, c, d]] {
                if j == 0 && tri[1].0 == tri[0].0 || j == 31 && tri[2].0 == tri[1].0 {
                    continue; // the poles' degenerate halves
                }
                for (p, nn) in tri {
                    v.push(p);
                    n.push(nn);
                }
                o.push(0);
            }
        }
    }
    for tri in [[[-60.0, -60.0], [60.0, -60.0], [60.0, 60.0]], [[-60.0, -60.0], [60.0, 60.0], [-60.0, 60.0]]] {
        for p in tri {
            v.push([p[0], p[1], 0.0]);
            n.push([0.0, 0.0, 1.0]);
        }
        o.push(1);
    }
    (v, n, o)
}

/// A perspective camera at `eye` looking at the sphere's centre, 50 mm on a 36 mm sensor.
fn setup(eye: [f64; 3], w: usize, h: usize) -> (Setup, Meta) {
    let target = [0.0, 0.0, 0.45];
    let f = unit([target[0] - eye[0], target[1] - eye[1], target[2] - eye[2]]);
    let r = unit(cross(f, [0.0, 0.0, 1.0]));
    let u = cross(r, f);
    let px = 36.0 / 50.0 / w as f64; // the image plane at 1 m, per pixel
    let tl = [0, 1, 2].map(|c| eye[c] + f[c] - r[c] * px * w as f64 / 2.0 + u[c] * px * h as f64 / 2.0);
    let area = |pos: [f64; 3], size: f64, power: f64| {
        let nrm = unit([target[0] - pos[0], target[1] - pos[1], target[2] - pos[2]]);
        let a = unit(cross(nrm, [0.0, 0.0, 1.0]));
        let b = cross(a, nrm);
        Source::Area { position: pos, u: a.map(|x| x * size), v: b.map(|x| x * size), normal: nrm, ellipse: false, strength: [power; 3] }
    };
    let mut sources = vec![area([2.5, -2.5, 3.0], 2.0, 400.0), area([-3.0, -1.5, 1.5], 3.0, 150.0), area([0.0, 3.0, 2.5], 1.0, 300.0)];
    let mut lights: Vec<Light> =
        (0..3).map(|k| Light::Area { name: format!("area {k}"), position: [0.0; 3], normal: [0.0, 0.0, -1.0], area: 1.0 }).collect();
    let sky = vec![0.07f32; 256 * 128 * 3];
    for e in median_cut(&sky, 256, 128, 3, 16).unwrap() {
        let angle = (2.0 * (e.solid_angle / PI).sqrt()).min(179f64.to_radians());
        sources.push(Source::Sun { direction: e.direction, angle, strength: e.irradiance });
        lights.push(Light::Sun { name: "sky".into(), direction: e.direction, angle });
    }
    let frame = Frame {
        origin: eye,
        top_left: tl,
        right: r.map(|x| x * px),
        down: u.map(|x| -x * px),
        forward: f,
        ortho: false,
        clip_start: 0.1,
        clip_end: 1000.0,
    };
    let objects = vec![
        Surface { paint: true, albedo: [0.0; 3], specular: None },
        Surface { paint: false, albedo: [0.18; 3], specular: Some(Specular { roughness: 0.8, ior: 1.5, ior_level: 0.5 }) },
    ];
    let setup = Setup {
        frame,
        sources,
        objects,
        world: [0.07; 3],
        world_rotation: 0.0,
        aa: 3,
        area_samples: 16,
        sun_samples: 4,
        environment_lights: Vec::new(),
    };
    let meta = Meta {
        format: FORMAT.into(),
        view: "bench".into(),
        scene_key: "bench".into(),
        width: w,
        height: h,
        camera: Camera { position: eye, forward: f, ortho: false, pixel_scale: px },
        lights,
        paint_index: 1,
        group_prefix: String::new(),
        made_by: String::new(),
    };
    (setup, meta)
}

fn bench_trace(c: &mut Criterion) {
    let (v, n, o) = scene();
    let mut g = c.benchmark_group("trace");
    g.sample_size(10);
    for (name, eye) in [("whole, 640x480", [2.2, -2.6, 1.5]), ("close up, 640x480", [0.35, -0.45, 0.75])] {
        let (setup, meta) = setup(eye, 640, 480);
        let paint = trace(meta.clone(), &setup, &v, &n, &o, None, 0).unwrap().mask.iter().filter(|&&m| m > 0.0).count();
        println!("{name}: {paint} paint pixels");
        g.bench_function(name, |b| b.iter(|| black_box(trace(meta.clone(), &setup, &v, &n, &o, None, 0).unwrap())));
    }
    g.finish();
}

criterion_group!(benches, bench_trace);
criterion_main!(benches);
