use super::lights::{basis, cap_irradiance, polygon_irradiance};
use super::*;
use crate::preview::envmap::equirect_direction;
use crate::preview::gbuffer::{Camera, Light, FORMAT};

/// The irradiance per unit radiance under one corner of an a × b rectangle at height h, facing
/// it (the differential-area-to-rectangle form factor times π; Howell's catalogue, C-11).
fn corner(a: f64, b: f64, h: f64) -> f64 {
    let (x, y) = (a / h, b / h);
    let (sx, sy) = ((1.0 + x * x).sqrt(), (1.0 + y * y).sqrt());
    0.5 * (x / sx * (y / sx).atan() + y / sy * (x / sy).atan())
}

#[test]
fn lamberts_formula_gives_the_closed_form_under_a_rectangle() {
    // A 2 × 1 rectangle at height 0.7; the point under its centre sees four 1 × 0.5 corners.
    let r = [[-1.0, -0.5, 0.7], [1.0, -0.5, 0.7], [1.0, 0.5, 0.7], [-1.0, 0.5, 0.7]];
    let e = polygon_irradiance(&r, [0.0; 3], [0.0, 0.0, 1.0]);
    assert!((e - 4.0 * corner(1.0, 0.5, 0.7)).abs() < 1e-12, "{e}");
    // Under a corner, and with the outline's order reversed.
    let mut rev = r;
    rev.reverse();
    let e = polygon_irradiance(&rev, [1.0, 0.5, 0.0], [0.0, 0.0, 1.0]);
    assert!((e - corner(2.0, 1.0, 0.7)).abs() < 1e-12, "{e}");
    // A surface facing away sees nothing; one on edge sees the half above its horizon.
    assert_eq!(polygon_irradiance(&r, [0.0; 3], [0.0, 0.0, -1.0]), 0.0);
    let half = polygon_irradiance(&r, [0.0; 3], [1.0, 0.0, 0.0]);
    // By symmetry, the half x > 0 seen by a vertical surface: ∫ cos θ_x over it, here by a
    // 400 × 200 midpoint rule (dA cos θ_x cos θ_l / π r²).
    let mut sum = 0.0;
    for i in 0..400 {
        for j in 0..200 {
            let (x, y) = ((i as f64 + 0.5) / 400.0, -0.5 + (j as f64 + 0.5) / 200.0);
            let d2 = x * x + y * y + 0.49;
            sum += (x / d2.sqrt()) * (0.7 / d2.sqrt()) / d2 / PI * (1.0 / 400.0) * (1.0 / 200.0);
        }
    }
    assert!((half / PI - sum).abs() < 1e-5 * sum, "{half} vs {}", sum * PI);
}

#[test]
fn a_cap_across_the_horizon_integrates_what_lies_above_it() {
    let alpha: f64 = 0.5;
    let d = unit([0.2, 0.0, 1.0 * 0.3]);
    let n = [0.0, 0.0, 1.0];
    let src = Prepared::new(&Source::Sun { direction: d, angle: 2.0 * alpha, strength: [1.0; 3] });
    let Prepared::Sun { cap, .. } = &src else { unreachable!() };
    let got = cap_irradiance(d, cap, alpha, n);
    // ∫cap max(cos θ, 0) dω / (π sin²α) on a fine (ring, azimuth) grid.
    let (b1, b2) = basis(d);
    let (rings, az) = (2000, 2000);
    let mut sum = 0.0;
    for i in 0..rings {
        let t = (i as f64 + 0.5) / rings as f64 * alpha;
        for j in 0..az {
            let p = 2.0 * PI * (j as f64 + 0.5) / az as f64;
            let w = add(scale(d, t.cos()), add(scale(b1, t.sin() * p.cos()), scale(b2, t.sin() * p.sin())));
            sum += dot(w, n).max(0.0) * t.sin() * (alpha / rings as f64) * (2.0 * PI / az as f64);
        }
    }
    let want = sum / (PI * alpha.sin().powi(2));
    assert!((got - want).abs() < 2e-3 * want, "{got} vs {want}");
    // Above the horizon: exactly cos θ.
    let up = unit([0.3, 0.1, 1.0]);
    assert!((cap_irradiance(up, cap, alpha, n) - up[2]).abs() < 1e-15);
}

const W: usize = 20;

/// An orthographic camera 5 m above the origin looking down at [−1, 1]², W × W pixels.
fn setup(sources: Vec<Source>, objects: Vec<Surface>) -> Setup {
    let px = 2.0 / W as f64;
    Setup {
        frame: Frame {
            origin: [0.0, 0.0, 5.0],
            top_left: [-1.0, 1.0, 5.0],
            right: [px, 0.0, 0.0],
            down: [0.0, -px, 0.0],
            forward: [0.0, 0.0, -1.0],
            ortho: true,
            clip_start: 0.0,
            clip_end: 100.0,
        },
        sources,
        objects,
        world: [0.1, 0.2, 0.3],
        world_rotation: 0.0,
        aa: 3,
        area_samples: 16,
        sun_samples: 4,
        environment_lights: Vec::new(),
    }
}

fn meta(lights: usize) -> Meta {
    Meta {
        format: FORMAT.into(),
        view: "top".into(),
        scene_key: "k".into(),
        width: W,
        height: W,
        camera: Camera { position: [0.0, 0.0, 5.0], forward: [0.0, 0.0, -1.0], ortho: true, pixel_scale: 0.1 },
        lights: (0..lights).map(|k| Light::Sun { name: format!("l{k}"), direction: [0.0, 0.0, 1.0], angle: 0.0 }).collect(),
        paint_index: 1,
        group_prefix: String::new(),
        made_by: String::new(),
    }
}

/// A quad (two triangles) at height z over [x0, x1] × [y0, y1], normal up.
fn quad(x0: f32, x1: f32, y0: f32, y1: f32, z: f32, out: &mut Vec<[f32; 3]>, normals: &mut Vec<[f32; 3]>) {
    out.extend_from_slice(&[[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y0, z], [x1, y1, z], [x0, y1, z]]);
    normals.extend_from_slice(&[[0.0, 0.0, 1.0]; 6]);
}

fn pixel(x: usize, y: usize) -> usize {
    y * W + x
}

#[test]
fn a_flat_panel_under_an_area_light_a_sun_and_a_point_light() {
    let (mut v, mut n) = (Vec::new(), Vec::new());
    quad(-1.0, 1.0, -1.0, 1.0, 0.0, &mut v, &mut n);
    let objects = vec![0u32; 2];
    let sources = vec![
        Source::Area {
            position: [0.0, 0.0, 0.7],
            u: [2.0, 0.0, 0.0],
            v: [0.0, 1.0, 0.0],
            normal: [0.0, 0.0, -1.0],
            ellipse: false,
            strength: [10.0, 20.0, 30.0],
        },
        Source::Sun { direction: unit([0.0, 0.6, 0.8]), angle: 0.02, strength: [3.0, 3.0, 3.0] },
        Source::Point { position: [0.3, -0.2, 2.0], radius: 0.0, strength: [100.0, 100.0, 100.0] },
        // Behind the panel: no light reaches its top.
        Source::Area {
            position: [0.0, 0.0, -0.5],
            u: [1.0, 0.0, 0.0],
            v: [0.0, 1.0, 0.0],
            normal: [0.0, 0.0, -1.0],
            ellipse: true,
            strength: [50.0; 3],
        },
    ];
    let s = setup(sources, vec![Surface { paint: true, albedo: [0.5; 3], specular: None }]);
    let g = trace(meta(4), &s, &v, &n, &objects, None, 2).unwrap();
    // Pixel (10, 10)'s centre ray lands at (0.05, −0.05).
    let i = pixel(10, 10);
    assert_eq!((g.mask[i], g.coverage[i]), (1.0, 1.0));
    assert!((g.position[i][0] - 0.05).abs() < 1e-7 && (g.position[i][1] + 0.05).abs() < 1e-7 && g.position[i][2].abs() < 1e-7);
    assert_eq!(g.normal[i], [0.0, 0.0, 1.0]);
    let (x, y) = (0.05, -0.05);
    let e = corner(1.0 - x, 0.5 - y, 0.7) + corner(1.0 + x, 0.5 - y, 0.7) + corner(1.0 - x, 0.5 + y, 0.7) + corner(1.0 + x, 0.5 + y, 0.7);
    for (c, p) in [10.0, 20.0, 30.0].iter().enumerate() {
        let want = p / (PI * 2.0) * e;
        assert!((g.irradiance[0][i][c] as f64 - want).abs() < 1e-5 * want, "{} vs {want}", g.irradiance[0][i][c]);
    }
    assert!((g.irradiance[1][i][0] as f64 - 3.0 * 0.8).abs() < 1e-6);
    let r = [0.3 - x, -0.2 - y, 2.0];
    let want = 100.0 / (4.0 * PI) * (2.0 / norm(r)) / dot(r, r);
    assert!((g.irradiance[2][i][1] as f64 - want).abs() < 1e-5 * want);
    assert_eq!(g.irradiance[3][i], [0.0; 3]);
    // The whole view is paint: no backdrop anywhere.
    assert!(g.backdrop.iter().all(|b| *b == [0.0; 3]) && g.mask.iter().all(|&m| m == 1.0));
}

#[test]
fn shadows_coverage_backdrop_and_sky() {
    let (mut v, mut n) = (Vec::new(), Vec::new());
    // Paint over x ∈ [−1, −0.84]: 1.6 pixels of 0.1 m.
    quad(-1.0, -0.84, -1.0, 1.0, 0.0, &mut v, &mut n);
    // The floor (albedo 0.5) over x ∈ [−0.84, 0.5], the sky beyond.
    quad(-0.84, 0.5, -1.0, 1.0, 0.0, &mut v, &mut n);
    // A blocker at 1 m over y > 0.
    quad(-2.0, 2.0, 0.0, 2.0, 1.0, &mut v, &mut n);
    let objects = vec![0, 0, 1, 1, 2, 2];
    let s = setup(
        vec![Source::Sun { direction: [0.0, 0.0, 1.0], angle: 0.0, strength: [2.0, 2.0, 2.0] }],
        vec![
            Surface { paint: true, albedo: [0.0; 3], specular: None },
            Surface { paint: false, albedo: [0.5, 0.5, 0.5], specular: None },
            Surface { paint: false, albedo: [0.0; 3], specular: None },
        ],
    );
    let mut s = s;
    // The camera sits below the blocker: clip start 4.5 m puts the frame at z = 0.5.
    s.frame.top_left[2] = 0.5;
    s.frame.origin[2] = 0.5;
    let g = trace(meta(1), &s, &v, &n, &objects, None, 1).unwrap();
    let lit = pixel(0, 15);
    let shadowed = pixel(0, 5);
    assert_eq!(g.irradiance[0][lit], [2.0; 3]);
    assert_eq!(g.irradiance[0][shadowed], [0.0; 3]);
    // Pixel 1 (x ∈ [−0.9, −0.8]) is paint at its sub-rays x + 1/6 and x + 1/2 of three columns.
    assert_eq!((g.mask[pixel(1, 15)], g.coverage[pixel(1, 15)]), (EDGE, 6.0 / 9.0));
    // Its rest is lit floor: (1 − 2/3) · 0.5 · 2/π.
    let want = (1.0 / 3.0 * 0.5 * 2.0 / PI) as f32;
    assert!((g.backdrop[pixel(1, 15)][0] - want).abs() < 1e-7);
    assert!((g.backdrop[pixel(5, 15)][0] - 3.0 * want).abs() < 1e-7);
    assert_eq!(g.backdrop[pixel(5, 5)], [0.0; 3]);
    // Beyond the floor, the sky's colour.
    assert_eq!(g.backdrop[pixel(19, 15)], [0.1, 0.2, 0.3]);
    assert_eq!(g.mask[pixel(5, 15)], 0.0);
}

#[test]
fn a_penumbra_lies_between_light_and_shadow() {
    let (mut v, mut n) = (Vec::new(), Vec::new());
    quad(-1.0, 1.0, -1.0, 1.0, 0.0, &mut v, &mut n);
    // A blocker edge along x = 0 at 0.5 m, under a 1 m square light at 1 m.
    quad(-3.0, 0.0, -3.0, 3.0, 0.5, &mut v, &mut n);
    let objects = vec![0, 0, 1, 1];
    let mut s = setup(
        vec![Source::Area {
            position: [0.0, 0.0, 1.0],
            u: [1.0, 0.0, 0.0],
            v: [0.0, 1.0, 0.0],
            normal: [0.0, 0.0, -1.0],
            ellipse: false,
            strength: [1.0; 3],
        }],
        vec![Surface { paint: true, albedo: [0.0; 3], specular: None }, Surface { paint: false, albedo: [0.0; 3], specular: None }],
    );
    s.frame.top_left[2] = 0.4;
    s.area_samples = 64;
    let g = trace(meta(1), &s, &v, &n, &objects, None, 2).unwrap();
    let row: Vec<f32> = (0..W).map(|x| g.irradiance[0][pixel(x, 10)][0]).collect();
    // Under the blocker's edge (x = 0), the light is half hidden; far from it, wholly.
    let unshadowed = 4.0 * corner(0.5, 0.5, 1.0) / PI;
    let edge = (row[9] + row[10]) as f64 / 2.0;
    assert!((edge / (unshadowed * 0.5) - 1.0).abs() < 0.1, "{row:?}");
    assert_eq!(row[0], 0.0);
    // Wholly lit at (0.95, −0.05), beside the light: the closed form, noise-free.
    let lit = (corner(1.45, 0.55, 1.0) - corner(0.45, 0.55, 1.0) + corner(1.45, 0.45, 1.0) - corner(0.45, 0.45, 1.0)) / PI;
    assert!((row[W - 1] as f64 - lit).abs() < 1e-5 * lit, "{} vs {lit}", row[W - 1]);
    // Rising across the penumbra.
    assert!(row[..=10].windows(2).all(|w| (w[1] - w[0]) as f64 >= -0.02 * unshadowed), "{row:?}");
}

#[test]
fn the_sky_is_the_environment_image_in_cycles_mapping() {
    let (w, h) = (16, 8);
    let mut px = vec![0.0f32; w * h * 3];
    let (bx, by) = (5, 6);
    px[(by * w + bx) * 3] = 7.0;
    let d = equirect_direction(bx as f64 + 0.5, by as f64 + 0.5, w, h);
    let s = setup(vec![], vec![Surface { paint: true, albedo: [0.0; 3], specular: None }]);
    let env = Environment { pixels: &px, width: w, height: h, channels: 3 };
    let scene = Scene {
        bvh: Bvh::new(&[]),
        vertices: &[],
        normals: &[],
        objects: &[],
        surfaces: &s.objects,
        layers: vec![None],
        lights: vec![],
        regions: vec![],
        env: Some(env),
        prefiltered: None,
        setup: &s,
        offset: 0.0,
    };
    let got = scene.background(d);
    assert!((got[0] - 0.7).abs() < 1e-6 && got[1] == 0.0, "{got:?}");
    // The environment's reflection looks the image up in the same mapping.
    let pre = crate::preview::envgloss::Prefiltered::new(scene.env.as_ref().unwrap(), s.world, s.world_rotation, 1);
    assert_eq!(pre.lookup(0, d), got);
    // Turned by 90° (a Mapping rotation), the spot is seen from the direction turned back.
    let mut s2 = s.clone();
    s2.world_rotation = PI / 2.0;
    let scene = Scene { setup: &s2, env: Some(Environment { pixels: &px, width: w, height: h, channels: 3 }), ..scene };
    let back = [d[1], -d[0], d[2]];
    assert!((scene.background(back)[0] - 0.7).abs() < 1e-6);
}

#[test]
fn bad_scenes_are_refused_with_the_reason() {
    let (mut v, mut n) = (Vec::new(), Vec::new());
    quad(-1.0, 1.0, -1.0, 1.0, 0.0, &mut v, &mut n);
    let s = setup(vec![], vec![Surface { paint: true, albedo: [0.0; 3], specular: None }]);
    let err = |r: Result<GBuffer>| r.err().map(|e| e.to_string()).unwrap_or_default();
    assert!(err(trace(meta(0), &s, &v, &n, &[0, 3], None, 1)).contains("names object 3"));
    assert!(err(trace(meta(0), &s, &v[..5], &n, &[0, 0], None, 1)).contains("for 2 triangles"));
    let mut nan = v.clone();
    nan[4][1] = f32::NAN;
    assert!(err(trace(meta(0), &s, &nan, &n, &[0, 0], None, 1)).contains("triangle 1"));
    assert!(err(trace(meta(2), &s, &v, &n, &[0, 0], None, 1)).contains("0 light sources for a rig of 2"));
    let mut px = vec![0.5f32; 8 * 4 * 3];
    px[(2 * 8 + 5) * 3 + 2] = f32::INFINITY;
    let env = Some(Environment { pixels: &px, width: 8, height: 4, channels: 3 });
    assert!(err(trace(meta(0), &s, &v, &n, &[0, 0], env, 1)).contains("pixel (5, 2) is not finite"));
}

#[test]
fn a_scene_without_lights_shows_its_sky_and_unlit_paint() {
    let (mut v, mut n) = (Vec::new(), Vec::new());
    quad(-1.0, 0.0, -1.0, 1.0, 0.0, &mut v, &mut n);
    let s = setup(vec![], vec![Surface { paint: true, albedo: [0.0; 3], specular: None }]);
    let g = trace(meta(0), &s, &v, &n, &[0, 0], None, 2).unwrap();
    assert_eq!((g.mask[pixel(5, 5)], g.irradiance.len()), (1.0, 0));
    assert_eq!(g.backdrop[pixel(15, 5)], [0.1, 0.2, 0.3]);
}

#[test]
fn the_environment_s_reflection_is_the_world_where_the_mirror_direction_is_open() {
    // The orthographic camera looks straight down: the mirror direction is straight up. A
    // uniform world of (0.1, 0.2, 0.3), first over the panel alone, then with a roof 1 m up over
    // x < 0 (the camera sees the roof there and the panel at x > 0).
    let (mut v, mut n) = (Vec::new(), Vec::new());
    quad(-1.0, 1.0, -1.0, 1.0, 0.0, &mut v, &mut n);
    quad(-3.0, 0.0, -3.0, 3.0, 1.0, &mut v, &mut n);
    let objects = vec![0u32, 0, 1, 1];
    let mut s = setup(
        vec![Source::Sun { direction: [0.0, 0.0, 1.0], angle: 0.5, strength: [1.0; 3] }],
        vec![Surface { paint: true, albedo: [0.5; 3], specular: None }, Surface { paint: false, albedo: [0.5; 3], specular: None }],
    );
    s.environment_lights = vec![0];
    let g = trace(meta(1), &s, &v[..6], &n[..6], &objects[..2], None, 2).unwrap();
    let env = g.env.as_ref().expect("the reflection, with an environment light");
    assert_eq!((env.lights.clone(), env.widths.len()), (vec![0], crate::preview::envgloss::WIDTHS.len()));
    let i = pixel(10, 10);
    for rung in &env.radiance {
        assert_eq!(rung[i], [0.1, 0.2, 0.3].map(|x: f64| x as f32), "an open mirror direction sees the world");
    }
    // With the roof: a panel pixel far from its edge sees the world in every rung; one next to
    // the edge (x = 0.05) as much along its mirror direction, less in the widest lobe.
    let g = trace(meta(1), &s, &v, &n, &objects, None, 2).unwrap();
    let env = g.env.as_ref().unwrap();
    let far = pixel(18, 10);
    let near = pixel(10, 10);
    assert_eq!(g.mask[far], 1.0);
    assert_eq!(env.radiance[0][far], [0.1, 0.2, 0.3].map(|x: f64| x as f32));
    assert_eq!(env.radiance[0][near], env.radiance[0][far], "the narrowest lobe's mirror ray passes the roof's edge");
    let last = env.radiance.len() - 1;
    assert!(env.radiance[last][near][0] < 0.9 * env.radiance[last][far][0], "the widest lobe is partly under the roof");
    // Without environment lights, no reflection.
    s.environment_lights.clear();
    assert!(trace(meta(1), &s, &v, &n, &objects, None, 2).unwrap().env.is_none());
}

/// The white furnace: a white floor under its specular layer (the default floor's: roughness
/// 0.8, IOR 1.5, level ½) lit by a uniform world of radiance L (one environment region, a cap of
/// 89° about the zenith, for the base; the world itself for the layer) reflects L: what the layer
/// reflects, E_s, the base below it does not (to the layer's 16 draws a point and the 3e-4 of the
/// hemisphere the cap leaves out). Without the layer, the same floor of colour 0.5 reflects
/// 0.5 S/π.
#[test]
fn a_white_floor_under_its_gloss_reflects_a_uniform_world() {
    let (mut v, mut n) = (Vec::new(), Vec::new());
    quad(-1.0, 1.0, -1.0, 1.0, 0.0, &mut v, &mut n);
    let (alpha, strength) = (89f64.to_radians(), 2.0);
    let radiance = strength / (PI * alpha.sin().powi(2));
    let sources = vec![Source::Sun { direction: [0.0, 0.0, 1.0], angle: 2.0 * alpha, strength: [strength; 3] }];
    let gloss = Specular { roughness: 0.8, ior: 1.5, ior_level: 0.5 };
    for (albedo, specular, want) in [(1.0, Some(gloss), radiance), (0.5, None, 0.5 * strength / PI)] {
        let objects =
            vec![Surface { paint: true, albedo: [0.0; 3], specular: None }, Surface { paint: false, albedo: [albedo; 3], specular }];
        let mut s = setup(sources.clone(), objects);
        (s.environment_lights, s.world) = (vec![0], [radiance; 3]);
        let g = trace(meta(1), &s, &v, &n, &[1, 1], None, 1).unwrap();
        for p in [pixel(3, 4), pixel(10, 10), pixel(17, 12)] {
            let got = g.backdrop[p][1] as f64;
            assert!((got - want).abs() < 0.005 * want, "albedo {albedo}: {got} vs {want}");
        }
    }
}
