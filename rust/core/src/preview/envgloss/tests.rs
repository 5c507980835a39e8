//! The environment reflection's tests: the prefilter, the ladder, the cosine-weighed lobe's moments.

use super::*;

fn image(w: usize, h: usize, f: impl Fn([f64; 3]) -> f64) -> Vec<f32> {
    let mut px = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        for x in 0..w {
            let (d, _) = texel_direction(x, y, w, h);
            let v = f(d) as f32;
            px.extend_from_slice(&[v, 0.5 * v, 0.25]);
        }
    }
    px
}

#[test]
fn a_uniform_image_stays_uniform_at_every_width() {
    let px = image(256, 128, |_| 2.0);
    let env = Environment { pixels: &px, width: 256, height: 128, channels: 3 };
    let p = Prefiltered::new(&env, [1.0, 2.0, 0.5], 0.3, 2);
    for k in 0..WIDTHS.len() {
        for d in [[0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [0.0, -1.0, 0.0], [0.3, 0.4, -0.866]] {
            let v = p.lookup(k, d);
            assert!((v[0] - 2.0).abs() < 1e-9 && (v[1] - 2.0).abs() < 1e-9 && (v[2] - 0.125).abs() < 1e-9, "{k}: {v:?}");
        }
    }
}

#[test]
fn the_prefiltered_radiance_is_the_lobe_average_of_a_smooth_world() {
    // L = 1 + z (elevation's sine): the kernel's mean about m of a linear function is
    // 1 + m_z·⟨cos Θ⟩, ⟨cos Θ⟩ = coth(1/w²) − w² over the sphere (exact for the full kernel).
    let px = image(1024, 512, |d| 1.0 + d[2]);
    let env = Environment { pixels: &px, width: 1024, height: 512, channels: 3 };
    let p = Prefiltered::new(&env, [1.0; 3], 0.0, 2);
    for (k, &w) in WIDTHS.iter().enumerate().skip(1).take(4) {
        let mean_cos = 1.0 / (1.0 / (w * w)).tanh() - w * w;
        for m in [[0.0f64, 0.0, 1.0], [0.8, 0.0, 0.6], [0.0, 0.96, 0.28], [0.6, 0.0, -0.8]] {
            let want = 1.0 + m[2] * mean_cos;
            let got = p.lookup(k, m)[0];
            // The kernel cut at 4w and the texels' grid, of a world between 0 and 2: 0.01
            // (measured up to 0.006, at the pole of the 32 × 16 rung of w = 0.35).
            assert!((got - want).abs() < 0.01, "w {w} m {m:?}: {got} against {want}");
        }
    }
}

#[test]
fn blend_takes_the_rungs_around_w_in_log_w() {
    assert_eq!(blend_in(&WIDTHS, 0.005), (0, 0, 0.0));
    assert_eq!(blend_in(&WIDTHS, 2.0), (5, 5, 0.0));
    let (a, b, t) = blend_in(&WIDTHS, (WIDTHS[2] * WIDTHS[3]).sqrt());
    assert_eq!((a, b), (2, 3));
    assert!((t - 0.5).abs() < 1e-6);
    let (l0, inv) = log_ladder(&WIDTHS).expect("the ladder is log-uniform");
    assert!((((WIDTHS[4].ln() as f32) - l0) * inv - 4.0).abs() < 1e-5);
    assert!(log_ladder(&[0.01, 0.02, 0.05]).is_none());
}

#[test]
fn the_cosine_weighed_lobe_is_the_lobe_where_the_cosine_is_flat() {
    let m = LobeMoments::shared();
    // Seen along the normal a narrow lobe keeps its centre and its width.
    let (b, w) = m.at(1.0, 0.02);
    assert!(b < 1e-6 && (w / 0.02 - 1.0).abs() < 0.01, "{b} {w}");
    // At 20°, to first order the centre moves by w² tan ϑ (the peak of e^{−δ²/2w²} cos(ϑ − δ)).
    let (c, w0) = (20f64.to_radians().cos(), 0.03);
    let (b, w) = m.at(c, w0);
    let first = w0 * w0 * 20f64.to_radians().tan();
    assert!((b / first - 1.0).abs() < 0.05 && (w / w0 - 1.0).abs() < 0.02, "{b} vs {first}, {w}");
    // Towards grazing views a broad lobe narrows and turns towards the normal: at 85°,
    // w 0.33, the mean direction 0.3778 rad from m and w' 0.2755 (the same moments over a
    // Fibonacci sphere of 2·10⁶ points, computed apart from this code).
    let (b, w) = m.at(85f64.to_radians().cos(), 0.33);
    assert!((b / 0.3778 - 1.0).abs() < 0.03 && (w / 0.2755 - 1.0).abs() < 0.03, "{b} {w}");
}

#[test]
fn the_lookup_is_the_cosine_weighed_lobes_average_of_the_world() {
    // A studio-like world (a horizon band and a soft box) prefiltered on the ladder; the
    // lookup at the moments' direction and width against ∫ lobe · max(cos σ, 0) · L over
    // ∫ lobe · max(cos σ, 0) by a Fibonacci sphere of 60 000 points, for tilted surfaces at
    // views 30°–85°, w 0.06–0.8.
    let world = |d: [f64; 3]| {
        let el = d[2].clamp(-1.0, 1.0).asin().to_degrees();
        let az = d[1].atan2(d[0]).to_degrees();
        let band = if el.abs() < 8.0 { 6.0 } else { 0.0 };
        let boxed = if (10.0..30.0).contains(&el) && az.abs() < 20.0 { 20.0 } else { 0.0 };
        band + boxed + if el > 0.0 { 0.8 } else { 0.15 }
    };
    let px = image(1024, 512, world);
    let env = Environment { pixels: &px, width: 1024, height: 512, channels: 3 };
    let pre = Prefiltered::new(&env, [1.0; 3], 0.0, 2);
    let n_pts = 60_000;
    let pts: Vec<[f64; 3]> = (0..n_pts)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n_pts as f64;
            let (r, ph) = ((1.0 - z * z).sqrt(), i as f64 * PI * (3.0 - 5f64.sqrt()));
            [r * ph.cos(), r * ph.sin(), z]
        })
        .collect();
    let lw: Vec<f64> = pts.iter().map(|&d| world(d)).collect();
    let moments = LobeMoments::shared();
    let (mut sum, mut worst, mut cells) = (0.0f64, 0.0f64, 0);
    for tilt in [0.0f64, 40.0] {
        let n = [tilt.to_radians().sin(), 0.0, tilt.to_radians().cos()];
        // A tangent across the tilt, so that the mirror directions sweep the box's azimuths.
        let t = [0.0, 1.0, 0.0];
        for view in [30.0f64, 60.0, 75.0, 85.0] {
            let (sv, cv) = view.to_radians().sin_cos();
            let wo: [f64; 3] = std::array::from_fn(|i| -sv * t[i] + cv * n[i]);
            let m: [f64; 3] = std::array::from_fn(|i| 2.0 * cv * n[i] - wo[i]);
            for w in [0.06, 0.14, 0.33, 0.8] {
                let (mut num, mut den) = (0.0, 0.0);
                for (d, l) in pts.iter().zip(&lw) {
                    let cs = d[0] * n[0] + d[1] * n[1] + d[2] * n[2];
                    if cs > 0.0 {
                        let p = ((d[0] * m[0] + d[1] * m[1] + d[2] * m[2] - 1.0) / (w * w)).exp() * cs;
                        num += p * l;
                        den += p;
                    }
                }
                let truth = num / den;
                let (bend, we) = moments.at(cv, w);
                // m turned towards n by `bend`, in their plane.
                let u: [f64; 3] = std::array::from_fn(|i| n[i] - cv * m[i]);
                let ul = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
                let mk: [f64; 3] = std::array::from_fn(|i| m[i] * bend.cos() + u[i] / ul * bend.sin());
                let got = pre.lookup_width(we, mk)[0];
                let e = (got / truth).ln().abs();
                sum += e;
                worst = worst.max(e);
                cells += 1;
                assert!(e < 0.4, "tilt {tilt}, view {view}, w {w}: {got} against {truth}");
            }
        }
    }
    println!("the lookup against the cosine-weighed lobe's average: mean |log error| {:.3}, max {worst:.3}", sum / cells as f64);
    // Measured: mean 0.063, max 0.23 (the first-order bend at the lobe's width: 0.128, 0.39).
    assert!(sum / (cells as f64) < 0.09, "mean |log error| {}", sum / cells as f64);
}
