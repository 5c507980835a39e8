//! Built-in presets: named paints a designer recognises, each the fit of a real paint's
//! published BRDF, projected into the manufacturing limits. The files (`rust/core/presets/`)
//! are written by `make_presets.py` there, which records the source and the fit in each.

use crate::error::{Error, Result};
use crate::paint::Paint;

/// (name, paint file text), in the order `python -m flakelab presets` lists them.
pub const PRESETS: [(&str, &str); 7] = [
    ("silver-metallic", include_str!("../presets/silver-metallic.json")),
    ("blue-metallic", include_str!("../presets/blue-metallic.json")),
    ("red-metallic", include_str!("../presets/red-metallic.json")),
    ("white-pearl", include_str!("../presets/white-pearl.json")),
    ("gold-metallic", include_str!("../presets/gold-metallic.json")),
    ("dark-grey-metallic", include_str!("../presets/dark-grey-metallic.json")),
    ("solid-yellow", include_str!("../presets/solid-yellow.json")),
];

/// The preset called `name`, parsed and validated.
pub fn preset(name: &str) -> Result<Paint> {
    let (_, text) = PRESETS.iter().find(|(n, _)| *n == name).ok_or_else(|| {
        let names: Vec<&str> = PRESETS.iter().map(|(n, _)| *n).collect();
        Error::param(name, f64::NAN, format!("no such preset (the presets are: {})", names.join(", ")))
    })?;
    Paint::from_json(text, &format!("preset:{name}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::design::{violations, Design};

    #[test]
    fn every_preset_is_a_manufacturable_fitted_paint() {
        for (name, _) in PRESETS {
            let p = preset(name).unwrap();
            assert_eq!(p.name, name);
            let c = p.composition.expect("a preset has a composition");
            assert!(violations(&c).is_empty(), "{name}: {:?}", violations(&c));
            assert!(Design::new(c).is_ok());
            // The numbers come from fitting a published paint, and the file says which.
            let fit = p.fit.as_ref().expect("a preset keeps the fit it came from");
            assert!(fit.samples > 700 && fit.log_rms < 1.0, "{name}: {fit:?}");
            assert!(p.provenance.input.contains("Günther") || p.provenance.input.contains("MERL"), "{name}: {}", p.provenance.input);
        }
        assert!(preset("chartreuse").unwrap_err().to_string().contains("silver-metallic"));
    }

    #[test]
    fn presets_look_like_their_names() {
        let eff = |n: &str| preset(n).unwrap().effective;
        // Blue, red, gold: the flake lobe's colour; silver and grey: neutral flakes.
        let b = eff("blue-metallic").r_eff;
        assert!(b[2] > 2.0 * b[0] && b[2] > 2.0 * b[1], "{b:?}");
        let r = eff("red-metallic").r_eff;
        assert!(r[0] > 3.0 * r[1] && r[0] > 3.0 * r[2], "{r:?}");
        let g = eff("gold-metallic").r_eff;
        assert!(g[0] > g[1] && g[1] > g[2], "{g:?}");
        for n in ["silver-metallic", "dark-grey-metallic"] {
            let s = eff(n).r_eff;
            assert!(s.max_component() < 1.4 * s.min_component() && s.min_component() > 0.1, "{n}: {s:?}");
        }
        // The grey is darker than the silver off the highlight; the solid has almost no flakes.
        assert!(eff("dark-grey-metallic").a_eff.max_component() < 0.5 * eff("silver-metallic").a_eff.min_component());
        assert!(eff("solid-yellow").r_eff.max_component() < 0.01);
        assert!(eff("white-pearl").a_eff.min_component() > 0.15);
    }
}
