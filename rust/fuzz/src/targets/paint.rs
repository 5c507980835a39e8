//! The paint file (/1 and /2) and the `--set` request targets.

use super::*;

// ---------------------------------------------------------------- paint JSON

pub(super) fn run_paint(input: &[u8]) -> Outcome {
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

pub(super) fn paint_seeds() -> Vec<Vec<u8>> {
    let mut seeds: Vec<Vec<u8>> = vec![include_bytes!("../../../core/tests/data/silver-metallic.paint1.json").to_vec()];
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

// ---------------------------------------------------------------- design requests

pub(super) fn run_set(input: &[u8]) -> Outcome {
    let mut out = Outcome::default();
    out.add(flakelab_core::design::parse_set(&String::from_utf8_lossy(input)));
    out
}

pub(super) fn set_seeds() -> Vec<Vec<u8>> {
    ["glitter_spread=6", "shade_hsl=210,0.5,0.2", "glitter_hsl=40, 0.3 ,1", "gloss_spread=nan", "sparkle=3", "glitter_sharpness=0.5"]
        .iter()
        .map(|s| s.as_bytes().to_vec())
        .collect()
}
