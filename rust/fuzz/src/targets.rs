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

pub(super) fn light(_: &[u8]) -> bool {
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

pub(super) fn write_scratch(target: &str, ext: &str, bytes: &[u8]) -> String {
    let p = scratch(target, ext);
    std::fs::write(&p, bytes).expect("the scratch file can be written");
    p.to_string_lossy().to_string()
}

mod envmap;
mod gbuffer;
mod measurement;
mod paint;

pub use envmap::*;
pub use gbuffer::*;
pub use measurement::*;
use paint::*;
