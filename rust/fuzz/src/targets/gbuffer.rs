//! The G-buffer targets: the EXR file (own and Blender layouts) and its meta JSON.

use super::*;

// ---------------------------------------------------------------- G-buffer EXR

pub(super) fn meta(w: usize, h: usize, lights: Vec<Light>) -> Meta {
    Meta {
        format: GBUFFER_FORMAT.into(),
        view: "front".into(),
        scene_key: "k1".into(),
        width: w,
        height: h,
        camera: Camera { position: [0.0, -4.0, 0.5], forward: [0.0, 1.0, 0.0], ortho: false, pixel_scale: 1e-3 },
        lights,
        paint_index: 1,
        group_prefix: String::new(),
        made_by: "flakelab-fuzz".into(),
    }
}

pub(super) fn small_gbuffer(w: usize, h: usize, lights: Vec<Light>) -> GBuffer {
    let n = w * h;
    let k = lights.len();
    GBuffer {
        meta: meta(w, h, lights),
        mask: (0..n).map(|i| [1.0, 0.5, 0.0][i % 3]).collect(),
        coverage: (0..n).map(|i| [1.0, 0.8, 0.0][i % 3]).collect(),
        position: (0..n).map(|i| [(i % w) as f32 * 1e-2, 0.0, (i / w) as f32 * 1e-2]).collect(),
        normal: (0..n).map(|i| if i % 2 == 0 { [0.0, -1.0, 0.0] } else { [0.6, -0.8, 0.0] }).collect(),
        backdrop: (0..n).map(|i| [0.1 * (i % 4) as f32, 0.2, 0.3]).collect(),
        irradiance: (0..k).map(|l| (0..n).map(|i| [l as f32 + 0.5, (i % 5) as f32, 2.0]).collect()).collect(),
        env: None,
    }
}

/// The meta the Blender-layout seeds are read with: 4 × 3 pixels, one light.
pub const BLENDER_W: usize = 4;
pub const BLENDER_H: usize = 3;

pub(super) fn blender_meta_json() -> String {
    let m = meta(BLENDER_W, BLENDER_H, vec![Light::Sun { name: "sun".into(), direction: [0.0, -0.6, 0.8], angle: 0.01 }]);
    meta_to_json(&m)
}

pub(super) fn meta_to_json(m: &Meta) -> String {
    // Meta is Serialize; serde_json comes through the core's dependency only, so format by hand.
    let v3 = |v: [f64; 3]| format!("[{},{},{}]", v[0], v[1], v[2]);
    let lights: Vec<String> = m
        .lights
        .iter()
        .map(|l| match l {
            Light::Point { name, position, radius } => {
                format!("{{\"kind\":\"point\",\"name\":{name:?},\"position\":{},\"radius\":{radius}}}", v3(*position))
            }
            Light::Area { name, position, normal, area } => {
                format!("{{\"kind\":\"area\",\"name\":{name:?},\"position\":{},\"normal\":{},\"area\":{area}}}", v3(*position), v3(*normal))
            }
            Light::Sun { name, direction, angle } => {
                format!("{{\"kind\":\"sun\",\"name\":{name:?},\"direction\":{},\"angle\":{angle}}}", v3(*direction))
            }
        })
        .collect();
    format!(
        "{{\"format\":{:?},\"view\":{:?},\"scene_key\":{:?},\"width\":{},\"height\":{},\"camera\":{{\"position\":{},\"forward\":{},\"ortho\":{},\"pixel_scale\":{}}},\"lights\":[{}],\"paint_index\":{},\"group_prefix\":{:?},\"made_by\":{:?}}}",
        m.format,
        m.view,
        m.scene_key,
        m.width,
        m.height,
        v3(m.camera.position),
        v3(m.camera.forward),
        m.camera.ortho,
        m.camera.pixel_scale,
        lights.join(","),
        m.paint_index,
        m.group_prefix,
        m.made_by
    )
}

/// A Blender pass EXR: 4.5's one part with short names, or 5.0's part per pass, in `compression`.
pub(super) fn blender_pass(five: bool, compression: exr::compression::Compression) -> Vec<u8> {
    use exr::prelude::*;
    let n = BLENDER_W * BLENDER_H;
    let passes: [(&str, &str, &[&str]); 4] = [
        ("Position", "Position", &["X", "Y", "Z"]),
        ("Normal", "Normal", &["X", "Y", "Z"]),
        ("IndexOB", "Object Index", &["X"]),
        ("Combined_0", "Combined_0", &["R", "G", "B"]),
    ];
    let data = |pass: &str, c: usize| -> Vec<f32> {
        (0..n)
            .map(|i| match pass {
                "Position" => (i + c) as f32 * 0.01,
                "Normal" => [0.0, -1.0, 0.0][c] * if i == 5 { 0.7 } else { 1.0 },
                "IndexOB" => (i % 2) as f32,
                _ => 0.2 + c as f32,
            })
            .collect()
    };
    let encoding = Encoding { compression, ..Encoding::SMALL_LOSSLESS };
    let size = (BLENDER_W, BLENDER_H);
    let layers: Vec<Layer<AnyChannels<FlatSamples>>> = if five {
        passes
            .iter()
            .map(|(short, long, comps)| {
                let list = comps.iter().enumerate().map(|(c, comp)| AnyChannel::new(*comp, FlatSamples::F32(data(short, c)))).collect();
                Layer::new(size, LayerAttributes::named(format!("ViewLayer.{long}").as_str()), encoding, AnyChannels::sort(list))
            })
            .collect()
    } else {
        let mut list = SmallVec::new();
        for (short, _, comps) in passes {
            for (c, comp) in comps.iter().enumerate() {
                list.push(AnyChannel::new(format!("ViewLayer.{short}.{comp}").as_str(), FlatSamples::F32(data(short, c))));
            }
        }
        vec![Layer::new(size, LayerAttributes::default(), encoding, AnyChannels::sort(list))]
    };
    let mut buf = std::io::Cursor::new(Vec::new());
    Image::from_layers(ImageAttributes::new(IntegerBounds::from_dimensions(size)), layers)
        .write()
        .to_buffered(&mut buf)
        .expect("the Blender seed is written");
    buf.into_inner()
}

/// A G-buffer seed written by the core, read back as bytes.
pub(super) fn written(g: &GBuffer) -> Vec<u8> {
    let p = scratch("gbuffer-seed", "exr");
    let ps = p.to_string_lossy().to_string();
    g.write(&ps).expect("the seed G-buffer is written");
    let b = std::fs::read(&p).expect("the seed G-buffer is read");
    std::fs::remove_file(&p).ok();
    b
}

/// The same G-buffer as the core writes it, in another compression (the exr crate's writer).
pub(super) fn recompressed(g: &GBuffer, compression: exr::compression::Compression) -> Vec<u8> {
    use exr::prelude::*;
    let p = scratch("gbuffer-seed", "exr");
    let ps = p.to_string_lossy().to_string();
    g.write(&ps).expect("the seed G-buffer is written");
    let mut image = read_all_flat_layers_from_file(&ps).expect("the seed G-buffer reads");
    std::fs::remove_file(&p).ok();
    for l in image.layer_data.iter_mut() {
        l.encoding.compression = compression;
    }
    let mut buf = std::io::Cursor::new(Vec::new());
    image.write().to_buffered(&mut buf).expect("the recompressed seed is written");
    buf.into_inner()
}

/// Rewrites an EXR's `dataWindow` to claim `w × h` pixels (the chunk table left as it was).
pub fn claim_size(exr: &[u8], w: i32, h: i32) -> Vec<u8> {
    let mut b = exr.to_vec();
    let key = b"dataWindow\0box2i\0";
    if let Some(at) = b.windows(key.len()).position(|x| x == key) {
        let v = at + key.len() + 4;
        b[v..v + 16].copy_from_slice(&[0i32, 0, w - 1, h - 1].iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>());
    }
    b
}

pub(super) fn run_gbuffer(input: &[u8]) -> Outcome {
    let mut out = Outcome::default();
    let path = write_scratch("gbuffer", "exr", input);
    out.add(GBuffer::read_for(&path, "k1"));
    static META: OnceLock<String> = OnceLock::new();
    out.add(GBuffer::from_blender(&path, None, META.get_or_init(blender_meta_json)));
    out
}

pub(super) fn gbuffer_seeds() -> Vec<Vec<u8>> {
    use exr::compression::Compression;
    let sun = Light::Sun { name: "Sonne ☀".into(), direction: [0.0, -0.6, 0.8], angle: 0.02 };
    let point = Light::Point { name: "key".into(), position: [1.0, -2.0, 2.0], radius: 0.1 };
    let area = Light::Area { name: "fill".into(), position: [-1.0, -2.0, 1.0], normal: [0.6, 0.8, 0.0], area: 0.5 };
    let one = small_gbuffer(4, 3, vec![sun.clone()]);
    let three = small_gbuffer(3, 2, vec![point, area, sun]);
    let none = small_gbuffer(1, 1, vec![]);
    let mut seeds = vec![written(&one), written(&three), written(&none)];
    for c in [Compression::Uncompressed, Compression::RLE, Compression::ZIP1, Compression::PIZ, Compression::PXR24, Compression::B44] {
        seeds.push(recompressed(&one, c));
    }
    // A header that claims 10⁵ × 10⁵ pixels over a file of a few hundred bytes.
    seeds.push(claim_size(&seeds[0], 100_000, 100_000));
    seeds.push(claim_size(&recompressed(&one, Compression::Uncompressed), 100_000, 100_000));
    for five in [false, true] {
        seeds.push(blender_pass(five, Compression::ZIP16));
    }
    seeds.push(blender_pass(true, Compression::RLE));
    seeds
}

pub(super) fn blender_passes_file() -> &'static str {
    static PATH: OnceLock<String> = OnceLock::new();
    PATH.get_or_init(|| {
        let p = scratch_dir().join("blender-passes.exr");
        std::fs::create_dir_all(scratch_dir()).ok();
        std::fs::write(&p, blender_pass(true, exr::compression::Compression::ZIP16)).expect("the pass file is written");
        p.to_string_lossy().to_string()
    })
}

pub(super) fn run_meta(input: &[u8]) -> Outcome {
    let mut out = Outcome::default();
    let text = String::from_utf8_lossy(input);
    if let Some(g) = out.add(GBuffer::from_blender(blender_passes_file(), None, &text)) {
        assert_eq!(g.mask.len(), g.meta.width * g.meta.height);
    }
    out
}

pub(super) fn meta_seeds() -> Vec<Vec<u8>> {
    let mut m = meta(BLENDER_W, BLENDER_H, vec![Light::Sun { name: "sun".into(), direction: [0.0, -0.6, 0.8], angle: 0.01 }]);
    let mut seeds = vec![meta_to_json(&m).into_bytes()];
    m.lights = vec![
        Light::Point { name: "key".into(), position: [1.0, -2.0, 2.0], radius: 0.1 },
        Light::Area { name: "fill".into(), position: [-1.0, -2.0, 1.0], normal: [0.6, 0.8, 0.0], area: 0.5 },
    ];
    m.camera.ortho = true;
    seeds.push(meta_to_json(&m).into_bytes());
    m.width = 100_000;
    m.height = 100_000;
    seeds.push(meta_to_json(&m).into_bytes());
    seeds
}
