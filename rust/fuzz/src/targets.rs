//! The fuzz targets: each parser of the core, its seeds (made here from the core's own writers
//! and the repository's files) and the checks made on what it returns. A target returns the
//! error messages it got (each must be short) and panics on a broken invariant of a value it
//! accepted (a panic is a finding either way).

use flakelab_core::measurement::{merl, parse_csv, read_measurement, write_csv, Measurement, ReadOptions};
use flakelab_core::model::Effective;
use flakelab_core::paint::{Paint, Provenance};
use flakelab_core::preview::gbuffer::{Camera, GBuffer, Light, Meta, FORMAT as GBUFFER_FORMAT};
use flakelab_core::Rgb;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;

/// What one input did: how many of the calls made on it parsed, and the messages of those that
/// did not.
#[derive(Debug, Default)]
pub struct Outcome {
    pub parsed: usize,
    pub messages: Vec<String>,
}

impl Outcome {
    fn add<T>(&mut self, r: flakelab_core::Result<T>) -> Option<T> {
        match r {
            Ok(v) => {
                self.parsed += 1;
                Some(v)
            }
            Err(e) => {
                self.messages.push(e.to_string());
                None
            }
        }
    }
}

pub struct Target {
    pub name: &'static str,
    pub about: &'static str,
    /// The longest input the mutator makes (besides one giant digit string).
    pub max_len: usize,
    pub dict: &'static [&'static str],
    pub seeds: fn() -> Vec<Vec<u8>>,
    pub run: fn(&[u8]) -> Outcome,
    /// Inputs that take long (a full MERL table): picked as a base an eighth as often.
    pub heavy: fn(&[u8]) -> bool,
}

fn light(_: &[u8]) -> bool {
    false
}

pub const TARGETS: &[Target] = &[
    Target {
        name: "csv",
        about: "measurement CSV: parse_csv (both drop_invalid settings) and read_measurement on a file, every geometry kind",
        max_len: 64 << 10,
        dict: &[
            "sigma_deg",
            "theta_deg",
            "phi_deg",
            "theta_i_deg",
            "phi_i_deg",
            "theta_o_deg",
            "phi_o_deg",
            "theta_h_deg",
            "theta_d_deg",
            "phi_d_deg",
            "r",
            "g",
            "b",
            ",",
            "\n",
            "\r\n",
            "#",
            " ",
            "\u{feff}",
            "\0",
            "\u{1b}[2J",
            "Z\u{a0}",
        ],
        seeds: csv_seeds,
        run: run_csv,
        heavy: light,
    },
    Target {
        name: "merl",
        about: "MERL binary: MerlTable::from_bytes (and to_measurement), wrong_header, check_len, read_measurement; full-size tables from a compact patch list",
        max_len: 4096,
        dict: &[],
        seeds: merl_seeds,
        run: run_merl,
        heavy: |b| b.starts_with(MERL_FULL),
    },
    Target {
        name: "paint",
        about: "paint JSON (flakelab.paint/1 and /2): Paint::from_json, and what it accepts writes and reads back equal",
        max_len: 64 << 10,
        dict: &[
            "\"format\"",
            "\"flakelab.paint/1\"",
            "\"flakelab.paint/2\"",
            "\"effective\"",
            "\"composition\"",
            "\"flakes\"",
            "\"flake_kind\"",
            "\"opaque\"",
            "\"translucent\"",
            "\"scale\"",
            "\"share\"",
            "\"fit\"",
            "\"provenance\"",
            "\"attributes\"",
            "\"design\"",
            "\"composition_error\"",
            "null",
            "[]",
            "{}",
            "[1e308,1e308,1e308]",
            "\"\\ud800\"",
            "[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[",
            "{\"scale\":1,\"share\":[1,1,1]}",
        ],
        seeds: paint_seeds,
        run: run_paint,
        heavy: light,
    },
    Target {
        name: "gbuffer",
        about: "G-buffer EXR: GBuffer::read_for (Flakelab's own EXR) and GBuffer::from_blender (Blender's 4.5 and 5.0 layouts), every compression the exr crate writes",
        max_len: 64 << 10,
        dict: &[
            "dataWindow",
            "displayWindow",
            "box2i",
            "channels",
            "chlist",
            "compression",
            "lineOrder",
            "flakelab:meta",
            "text",
            "tiles",
            "chunkCount",
            "\0\0\0\0",
            "\u{7f}\u{7f}\u{7f}\u{7f}",
        ],
        seeds: gbuffer_seeds,
        run: run_gbuffer,
        heavy: light,
    },
    Target {
        name: "gbuffer-meta",
        about: "the G-buffer meta JSON given to GBuffer::from_blender (with a valid pass file)",
        max_len: 64 << 10,
        dict: &[
            "\"kind\"",
            "\"point\"",
            "\"area\"",
            "\"sun\"",
            "\"width\"",
            "\"height\"",
            "\"lights\"",
            "\"camera\"",
            "\"paint_index\"",
            "\"group_prefix\"",
            "18446744073709551615",
            "4294967296",
            "null",
        ],
        seeds: meta_seeds,
        run: run_meta,
        heavy: light,
    },
    Target {
        name: "envmap",
        about: "environment images from Blender: preview::envmap::median_cut (sizes, channels, light count, pixels)",
        max_len: 16 << 10,
        dict: &[],
        seeds: envmap_seeds,
        run: run_envmap,
        heavy: light,
    },
    Target {
        name: "set",
        about: "design requests: parse_set (`--set NAME=VALUE`)",
        max_len: 4096,
        dict: &["=", ",", "shade_hsl", "glitter_hsl", "glitter_spread", "gloss_spread", "glitter_sharpness"],
        seeds: set_seeds,
        run: run_set,
        heavy: light,
    },
];

pub fn target(name: &str) -> Option<&'static Target> {
    TARGETS.iter().find(|t| t.name == name)
}

/// A per-process, per-thread scratch file for the readers that take a path.
pub fn scratch(target: &str, ext: &str) -> PathBuf {
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    thread_local! { static INDEX: usize = NEXT.fetch_add(1, Ordering::Relaxed); }
    let dir = scratch_dir();
    std::fs::create_dir_all(&dir).ok();
    let k = INDEX.with(|i| *i);
    dir.join(format!("{target}-t{k}.{ext}"))
}

pub fn scratch_dir() -> PathBuf {
    std::env::temp_dir().join(format!("flakelab-fuzz-{}", std::process::id()))
}

fn write_scratch(target: &str, ext: &str, bytes: &[u8]) -> String {
    let p = scratch(target, ext);
    std::fs::write(&p, bytes).expect("the scratch file can be written");
    p.to_string_lossy().to_string()
}

// ---------------------------------------------------------------- measurement CSV

/// What any accepted measurement must satisfy: samples, each with unit directions above the
/// horizon and a finite non-negative value.
fn check_measurement(m: &Measurement) {
    assert!(!m.samples.is_empty() || m.kind == flakelab_core::measurement::GeometryKind::HalfDiff, "an accepted CSV without samples");
    for s in &m.samples {
        for d in [s.wi, s.wo] {
            let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            assert!((n - 1.0).abs() < 1e-9, "sample at {}: a direction of length {n}", s.origin);
            assert!(d[2] > 0.0, "sample at {}: a direction below the horizon ({d:?})", s.origin);
        }
        assert!(s.value.0.iter().all(|v| v.is_finite() && *v >= 0.0), "sample at {}: value {:?}", s.origin, s.value.0);
    }
}

fn run_csv(input: &[u8]) -> Outcome {
    let mut out = Outcome::default();
    let text = String::from_utf8_lossy(input);
    for drop_invalid in [false, true] {
        if let Some(m) = out.add(parse_csv(&text, "fuzz.csv", ReadOptions { drop_invalid, merl_stride: 0 })) {
            check_measurement(&m);
        }
    }
    let path = write_scratch("csv", "csv", input);
    if let Some(m) = out.add(read_measurement(&path, ReadOptions::default())) {
        check_measurement(&m);
    }
    out
}

fn csv_seeds() -> Vec<Vec<u8>> {
    let mut seeds = Vec::new();
    // The writer's own output, specular-centred, on the paper's grid.
    let m = flakelab_core::synth::paper_grid_measurement(&flakelab_core::synth::sample_paint(), 0.02, 7);
    let path = scratch("csv-seed", "csv");
    let p = path.to_string_lossy().to_string();
    let values: Vec<Rgb> = m.samples.iter().map(|s| s.value).collect();
    let mut small = m.clone();
    small.samples.truncate(12);
    write_csv(&p, &small, &values, "seed: the paper's grid\nsecond comment line").expect("the seed CSV is written");
    seeds.push(std::fs::read(&p).expect("the seed CSV is read"));
    std::fs::remove_file(&p).ok();
    // Spherical, and with a row below the horizon (for drop_invalid).
    seeds.push(b"theta_i_deg,phi_i_deg,theta_o_deg,phi_o_deg,r,g,b\n30,0,30,180,0.1,0.2,0.3\n45,0,10,90,1e-3,2e-3,3e-3\n60,0,60,0,5,6,7\n0,0,89.5,180,0.01,0.01,0.01\n".to_vec());
    // Half-difference (MERL's coordinates).
    seeds.push(
        b"theta_h_deg,theta_d_deg,phi_d_deg,r,g,b\n0,0,0,1,2,3\n10,20,90,0.1,0.2,0.3\n45,45,180,0.01,0.02,0.03\n80,80,359,0,0,0\n".to_vec(),
    );
    // Reordered, upper-case, CRLF, comments and blank lines, a dropped row.
    seeds.push(
        b"# exported by a device\r\n\r\nR,G,B,PHI_DEG,THETA_DEG,SIGMA_DEG\r\n1,2,3,0,0,30\r\n# mid comment\r\n0.5,0.5,0.5,90,20,45\r\n1,1,1,0,175,60\r\n"
            .to_vec(),
    );
    seeds.push(b"sigma_deg , theta_deg , phi_deg , r , g , b\n  30 , 0 , 0 , 1e-1 , 2E-1 , +3e-1  \n30,0,90,0.1,0.2,0.3\n".to_vec());
    // A repeat of one geometry, within noise and in conflict.
    seeds.push(b"sigma_deg,theta_deg,phi_deg,r,g,b\n30,0,0,1,2,3\n30,0,90,1.02,2,3\n30,0,0,5,2,3\n".to_vec());
    seeds
}

// ---------------------------------------------------------------- MERL binary

/// Inputs that start with this stand for a full-size table (33 MB, too large to mutate): the
/// table the harness makes (a smooth pattern with unmeasured cells), then `stride: u8`,
/// `length change: i8` and patches of (`cell: u32` mod 3·N, `bits: u64`) applied to it.
pub const MERL_FULL: &[u8] = b"FLAKELAB-FUZZ-MERL-FULL\n";

fn merl_header(d: [i32; 3]) -> Vec<u8> {
    d.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn merl_full_base() -> &'static [u8] {
    static BASE: OnceLock<Vec<u8>> = OnceLock::new();
    BASE.get_or_init(|| {
        let mut b = merl_header([90, 90, 180]);
        b.reserve(merl::FILE_BYTES);
        for i in 0..3 * merl::N {
            let v = if i % 97 == 13 { -1.0 } else { 1500.0 * (0.02 + 0.5 * ((i % 1000) as f64 / 1000.0).powi(3)) };
            b.extend_from_slice(&v.to_le_bytes());
        }
        b
    })
}

/// The bytes an input stands for (a full table for a [`MERL_FULL`] input), and the stride to use.
pub fn merl_expand(input: &[u8]) -> (std::borrow::Cow<'_, [u8]>, usize) {
    let Some(rest) = input.strip_prefix(MERL_FULL) else {
        return (std::borrow::Cow::Borrowed(input), 1 + input.last().map_or(0, |&b| b as usize % 8));
    };
    let mut b = merl_full_base().to_vec();
    let stride = rest.first().map_or(3, |&s| s as usize % 12);
    let change = rest.get(1).map_or(0, |&c| c as i8 as isize);
    for p in rest.get(2..).unwrap_or(&[]).chunks_exact(12) {
        let cell = u32::from_le_bytes([p[0], p[1], p[2], p[3]]) as usize % (3 * merl::N);
        let at = merl::HEADER_BYTES + 8 * cell;
        b[at..at + 8].copy_from_slice(&p[4..12]);
    }
    if change < 0 {
        b.truncate(b.len() - change.unsigned_abs());
    } else {
        b.extend(std::iter::repeat_n(0u8, change as usize));
    }
    (std::borrow::Cow::Owned(b), stride)
}

fn run_merl(input: &[u8]) -> Outcome {
    let mut out = Outcome::default();
    let (bytes, stride) = merl_expand(input);
    let name = "fuzz.binary";
    if let Some(e) = merl::wrong_header(&bytes[..bytes.len().min(merl::HEADER_BYTES)], name) {
        out.messages.push(e.to_string());
    }
    if merl::looks_like_merl(&bytes) {
        out.add(merl::check_len(bytes.len() as u64, name));
    }
    if let Some(t) = out.add(merl::MerlTable::from_bytes(&bytes, name)) {
        assert_eq!(t.values.len(), 3 * merl::N, "a table of {} values", t.values.len());
        let m = t.to_measurement(stride);
        check_measurement(&m);
        assert!(m.total_valid >= m.samples.len());
    }
    // The file reader judges the header and the length before it reads (a full table is read
    // through from_bytes above; writing 33 MB per input would only time the disc).
    if !input.starts_with(MERL_FULL) {
        let path = write_scratch("merl", "binary", &bytes);
        if let Some(m) = out.add(read_measurement(&path, ReadOptions::default())) {
            check_measurement(&m);
        }
    }
    out
}

fn merl_seeds() -> Vec<Vec<u8>> {
    let mut seeds = Vec::new();
    // The real header and the start of a table (truncated), with a NaN and an unmeasured cell.
    let mut t = merl_header([90, 90, 180]);
    for v in [0.5f64, -1.0, 1500.0, 0.0, f64::NAN, 3.0, 1e-300, 7.5] {
        t.extend_from_slice(&v.to_le_bytes());
    }
    seeds.push(t);
    seeds.push(merl_header([90, 90, 180]));
    seeds.push(merl_header([90, 90, 180])[..11].to_vec());
    // Other dimensions, large and negative claims.
    for d in [[90, 90, 400], [90, 90, i32::MAX], [i32::MAX, i32::MAX, 1 << 24], [-90, 90, 180], [0, 0, 0], [1, 1, 1]] {
        let mut h = merl_header(d);
        h.extend_from_slice(&[0u8; 24]);
        seeds.push(h);
    }
    // Full tables: as made; with a NaN, an infinity and a negative zero; truncated by 5 bytes;
    // one byte too long.
    let mut full = |stride: u8, change: i8, patches: &[(u32, f64)]| {
        let mut s = MERL_FULL.to_vec();
        s.push(stride);
        s.push(change as u8);
        for (cell, v) in patches {
            s.extend_from_slice(&cell.to_le_bytes());
            s.extend_from_slice(&v.to_le_bytes());
        }
        seeds.push(s);
    };
    full(3, 0, &[]);
    full(1, 0, &[(12345, f64::NAN), (2 * merl::N as u32 + 7, f64::INFINITY), (5, -0.0)]);
    full(0, -5, &[]);
    full(7, 1, &[(0, 1e308)]);
    seeds
}

// ---------------------------------------------------------------- paint JSON

fn run_paint(input: &[u8]) -> Outcome {
    let mut out = Outcome::default();
    let text = String::from_utf8_lossy(input);
    if let Some(p) = out.add(Paint::from_json(&text, "fuzz.paint.json")) {
        // What is accepted is written as /2 and reads back as the same paint.
        let back = Paint::from_json(&p.to_json(), "fuzz.paint.json (written back)")
            .unwrap_or_else(|e| panic!("an accepted paint does not read back: {}", flakelab_core::error::excerpt(&e.to_string())));
        assert!(back == p, "an accepted paint reads back different");
    }
    out
}

fn paint_seeds() -> Vec<Vec<u8>> {
    let mut seeds: Vec<Vec<u8>> = vec![include_bytes!("../../core/tests/data/silver-metallic.paint1.json").to_vec()];
    for (_, text) in flakelab_core::presets::PRESETS {
        seeds.push(text.as_bytes().to_vec());
        // The same paint as this Flakelab writes it (/2).
        if let Ok(p) = Paint::from_json(text, "preset") {
            seeds.push(p.to_json().into_bytes());
        }
    }
    // /2 with three flake populations and an opaque-flake composition, no fit, a design history.
    let prov = Provenance {
        input: "synthetic".into(),
        sha256: String::new(),
        geometry: "specular-centred".into(),
        samples_used: 0,
        samples_valid: 0,
        dropped_invalid: 0,
        flakelab_version: flakelab_core::VERSION.into(),
    };
    let deg2 = |d: f64| d.to_radians().powi(2);
    let pops = [(deg2(1.5), Rgb([0.1, 0.3, 0.02])), (deg2(7.0), Rgb([0.2, 0.1, 0.05])), (deg2(15.0), Rgb([0.05, 0.05, 0.2]))];
    if let Ok(e) = Effective::with_populations(Rgb([0.05, 0.04, 0.03]), &pops, 1.5, 0.08) {
        let mut p = Paint::new("three-populations", e, None, prov.clone());
        p.design.push("glitter_spread 5 → 6".into());
        seeds.push(p.to_json().into_bytes());
    }
    // A paint whose composition cannot be made (a > 1): composition null, with its error.
    if let Ok(e) = Effective::new(Rgb([1.5, 1.2, 1.1]), Rgb([0.3, 0.2, 0.1]), 0.01, 1.5, 0.05) {
        seeds.push(Paint::new("no-composition", e, None, prov).to_json().into_bytes());
    }
    seeds
}

// ---------------------------------------------------------------- G-buffer EXR

fn meta(w: usize, h: usize, lights: Vec<Light>) -> Meta {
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

fn small_gbuffer(w: usize, h: usize, lights: Vec<Light>) -> GBuffer {
    let n = w * h;
    let k = lights.len();
    GBuffer {
        meta: meta(w, h, lights),
        mask: (0..n).map(|i| [1.0, 0.5, 0.0][i % 3]).collect(),
        position: (0..n).map(|i| [(i % w) as f32 * 1e-2, 0.0, (i / w) as f32 * 1e-2]).collect(),
        normal: (0..n).map(|i| if i % 2 == 0 { [0.0, -1.0, 0.0] } else { [0.6, -0.8, 0.0] }).collect(),
        backdrop: (0..n).map(|i| [0.1 * (i % 4) as f32, 0.2, 0.3]).collect(),
        irradiance: (0..k).map(|l| (0..n).map(|i| [l as f32 + 0.5, (i % 5) as f32, 2.0]).collect()).collect(),
    }
}

/// The meta the Blender-layout seeds are read with: 4 × 3 pixels, one light.
pub const BLENDER_W: usize = 4;
pub const BLENDER_H: usize = 3;

fn blender_meta_json() -> String {
    let m = meta(BLENDER_W, BLENDER_H, vec![Light::Sun { name: "sun".into(), direction: [0.0, -0.6, 0.8], angle: 0.01 }]);
    meta_to_json(&m)
}

fn meta_to_json(m: &Meta) -> String {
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
fn blender_pass(five: bool, compression: exr::compression::Compression) -> Vec<u8> {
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
fn written(g: &GBuffer) -> Vec<u8> {
    let p = scratch("gbuffer-seed", "exr");
    let ps = p.to_string_lossy().to_string();
    g.write(&ps).expect("the seed G-buffer is written");
    let b = std::fs::read(&p).expect("the seed G-buffer is read");
    std::fs::remove_file(&p).ok();
    b
}

/// The same G-buffer as the core writes it, in another compression (the exr crate's writer).
fn recompressed(g: &GBuffer, compression: exr::compression::Compression) -> Vec<u8> {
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

fn run_gbuffer(input: &[u8]) -> Outcome {
    let mut out = Outcome::default();
    let path = write_scratch("gbuffer", "exr", input);
    out.add(GBuffer::read_for(&path, "k1"));
    static META: OnceLock<String> = OnceLock::new();
    out.add(GBuffer::from_blender(&path, None, META.get_or_init(blender_meta_json)));
    out
}

fn gbuffer_seeds() -> Vec<Vec<u8>> {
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

fn blender_passes_file() -> &'static str {
    static PATH: OnceLock<String> = OnceLock::new();
    PATH.get_or_init(|| {
        let p = scratch_dir().join("blender-passes.exr");
        std::fs::create_dir_all(scratch_dir()).ok();
        std::fs::write(&p, blender_pass(true, exr::compression::Compression::ZIP16)).expect("the pass file is written");
        p.to_string_lossy().to_string()
    })
}

fn run_meta(input: &[u8]) -> Outcome {
    let mut out = Outcome::default();
    let text = String::from_utf8_lossy(input);
    if let Some(g) = out.add(GBuffer::from_blender(blender_passes_file(), None, &text)) {
        assert_eq!(g.mask.len(), g.meta.width * g.meta.height);
    }
    out
}

fn meta_seeds() -> Vec<Vec<u8>> {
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

// ---------------------------------------------------------------- design requests

fn run_set(input: &[u8]) -> Outcome {
    let mut out = Outcome::default();
    out.add(flakelab_core::design::parse_set(&String::from_utf8_lossy(input)));
    out
}

fn set_seeds() -> Vec<Vec<u8>> {
    ["glitter_spread=6", "shade_hsl=210,0.5,0.2", "glitter_hsl=40, 0.3 ,1", "gloss_spread=nan", "sparkle=3", "glitter_sharpness=0.5"]
        .iter()
        .map(|s| s.as_bytes().to_vec())
        .collect()
}

// ---------------------------------------------------------------- environment images

/// An input: `w: u64`, `h: u64`, `channels: u8`, `k: u16` (little-endian), then f32 pixels.
pub fn envmap_input(w: u64, h: u64, channels: u8, k: u16, px: &[f32]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(&w.to_le_bytes());
    b.extend_from_slice(&h.to_le_bytes());
    b.push(channels);
    b.extend_from_slice(&k.to_le_bytes());
    px.iter().for_each(|v| b.extend_from_slice(&v.to_le_bytes()));
    b
}

fn run_envmap(input: &[u8]) -> Outcome {
    let mut out = Outcome::default();
    if input.len() < 19 {
        return out;
    }
    let u64_at = |o: usize| u64::from_le_bytes(input[o..o + 8].try_into().unwrap_or([0; 8]));
    let (w, h, channels, k) =
        (u64_at(0) as usize, u64_at(8) as usize, input[16] as usize, u16::from_le_bytes([input[17], input[18]]) as usize);
    let px: Vec<f32> = input[19..].chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    if let Some(lights) = out.add(flakelab_core::preview::envmap::median_cut(&px, w, h, channels, k)) {
        assert!(!lights.is_empty() && lights.len() <= k, "{} lights for k = {k}", lights.len());
        for l in &lights {
            let n = l.direction.iter().map(|v| v * v).sum::<f64>().sqrt();
            assert!((n - 1.0).abs() < 1e-9, "a light direction of length {n}");
            assert!(l.irradiance.iter().all(|v| v.is_finite() && *v >= 0.0), "irradiance {:?}", l.irradiance);
        }
    }
    out
}

fn envmap_seeds() -> Vec<Vec<u8>> {
    let sky: Vec<f32> = (0..8 * 4 * 3).map(|i| (i % 7) as f32 * 0.5).collect();
    let rgba: Vec<f32> = (0..4 * 2 * 4).map(|i| if i % 4 == 3 { 1.0 } else { 2.0 }).collect();
    vec![
        envmap_input(8, 4, 3, 6, &sky),
        envmap_input(4, 2, 4, 1, &rgba),
        envmap_input(4, 2, 4, 1024, &rgba),
        envmap_input(1, 1, 3, 2, &[1.0, f32::NAN, 0.0]),
        envmap_input(3, 1, 3, 2, &[1.0, 2.0, 3.0, -1.0, 0.0, 0.0, 1.0, 1.0, 1.0]),
    ]
}
