//! Tests of `gbuffer.rs`.

use super::*;

fn small() -> GBuffer {
    let (w, h) = (4, 3);
    let n = w * h;
    GBuffer {
        meta: Meta {
            format: FORMAT.into(),
            view: "v".into(),
            scene_key: "k".into(),
            width: w,
            height: h,
            camera: Camera { position: [0.0, 0.0, 2.0], forward: [0.0, 0.0, -1.0], ortho: true, pixel_scale: 1e-3 },
            lights: vec![Light::Sun { name: "s".into(), direction: [0.0, 0.6, 0.8], angle: 0.1 }],
            paint_index: 1,
            group_prefix: String::new(),
            made_by: "test".into(),
        },
        mask: vec![1.0; n],
        coverage: vec![1.0; n],
        position: vec![[0.0; 3]; n],
        normal: vec![[0.0, 0.0, 1.0]; n],
        backdrop: vec![[0.0; 3]; n],
        irradiance: vec![vec![[1.0; 3]; n]],
        env: None,
    }
}

fn temp(name: &str) -> String {
    std::env::temp_dir().join(format!("flakelab-gbuffer-{}-{name}.exr", std::process::id())).to_string_lossy().to_string()
}

/// The EXR with its `dataWindow` rewritten to claim `w × h` pixels.
fn claim(bytes: &[u8], w: i32, h: i32) -> Vec<u8> {
    let key = b"dataWindow\0box2i\0";
    let at = bytes.windows(key.len()).position(|x| x == key).expect("a dataWindow") + key.len() + 4;
    let mut b = bytes.to_vec();
    for (k, v) in [0i32, 0, w - 1, h - 1].iter().enumerate() {
        b[at + 4 * k..at + 4 * k + 4].copy_from_slice(&v.to_le_bytes());
    }
    b
}

#[test]
fn a_header_that_claims_more_pixels_than_the_file_holds_is_refused_before_reading() {
    // Found by the fuzzer (rust/fuzz/seeds/gbuffer): the exr crate allocates every channel at
    // the size the header claims (10⁵ × 10⁵ pixels: 40 GB a channel) before it reads a block.
    let path = temp("claim");
    small().write(&path).unwrap();
    let good = std::fs::read(&path).unwrap();
    for (w, h, want) in [
        (100_000, 100_000, "its header claims 100000×100000 pixels; a G-buffer has at most 67108864"),
        (4, 40_000, "blocks, more than its"),
        (768, 768, "bytes of pixels, more than its"),
    ] {
        std::fs::write(&path, claim(&good, w, h)).unwrap();
        let t0 = std::time::Instant::now();
        let e = GBuffer::read(&path).unwrap_err().to_string();
        assert!(e.contains(want) && e.contains(&path) && e.contains("not a readable EXR"), "{e}");
        assert!(t0.elapsed().as_secs_f64() < 0.5, "{:?}", t0.elapsed());
    }
    std::fs::write(&path, &good).unwrap();
    assert_eq!(GBuffer::read(&path).unwrap(), small());
    std::fs::remove_file(&path).ok();
}

#[test]
fn what_a_meta_says_wrong_is_quoted_short() {
    // Found by the fuzzer (rust/fuzz/seeds/gbuffer-meta): serde's message quoted a string whole.
    let long = "x".repeat(100_000);
    let good = serde_json::to_string(&small().meta).unwrap();
    let cases = [
        (good.replace("\"width\":4", &format!("\"width\":\"{long}\"")), "invalid type: string \"xxx".to_string()),
        (good.replace("\"kind\":\"sun\"", &format!("\"kind\":\"{long}\"")), "unknown variant `xxx".to_string()),
        (good.replace(FORMAT, &long), format!("format '{}…'", "x".repeat(40))),
        (good.replace("\"name\":\"s\"", &format!("\"name\":\"{long}\"")).replace("0.8", "0.9"), format!("light '{}…'", "x".repeat(40))),
        // width × height overflows usize: refused, not wrapped (or a panic in a checked build).
        (good.replace("\"width\":4", &format!("\"width\":{}", usize::MAX / 2)), "out of range".to_string()),
    ];
    for (meta, want) in cases {
        let e = GBuffer::from_blender("/nonexistent.exr", None, &meta).unwrap_err().to_string();
        assert!(e.contains(&want), "want '{want}' in '{}'", &e[..e.len().min(400)]);
        assert!(e.chars().count() <= 300, "a {}-character message", e.chars().count());
    }
}

#[test]
fn the_environment_s_reflection_round_trips_and_a_bad_one_is_named() {
    let path = temp("env");
    let mut g = small();
    let n = g.mask.len();
    g.env = Some(EnvGloss {
        lights: vec![0],
        widths: vec![0.01, 0.1],
        radiance: vec![(0..n).map(|i| [i as f32, 1.0, 2.0]).collect(), vec![[0.5; 3]; n]],
    });
    g.write(&path).unwrap();
    assert_eq!(GBuffer::read(&path).unwrap(), g);
    // A light index beyond the rig, and widths that do not increase: refused, naming the header.
    for (lights, widths) in [(vec![5], vec![0.01, 0.1]), (vec![0], vec![0.1, 0.01])] {
        let mut bad = g.clone();
        bad.env.as_mut().unwrap().lights = lights;
        bad.env.as_mut().unwrap().widths = widths;
        bad.write(&path).unwrap();
        let err = GBuffer::read(&path).unwrap_err().to_string();
        assert!(err.contains("flakelab:env_gloss"), "{err}");
    }
    std::fs::remove_file(&path).ok();
}
