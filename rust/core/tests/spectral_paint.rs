//! The `spectra` object of the paint file: written for spectral paints, read back to the same
//! paint, validated (grid, bands, count, the RGB colours the spectra's projection), absent from
//! RGB paints, whose files are unchanged.

use flakelab_core::colorimetry::{Spectrum, BANDS};
use flakelab_core::paint::{FlakeChoice, Paint, Provenance};
use flakelab_core::spectral::SpectralPaint;

const V1: &str = include_str!("data/silver-metallic.paint1.json");

fn provenance() -> Provenance {
    Provenance {
        input: "test".into(),
        sha256: String::new(),
        geometry: String::new(),
        samples_used: 0,
        samples_valid: 0,
        dropped_invalid: 0,
        flakelab_version: "test".into(),
    }
}

fn paint() -> SpectralPaint {
    let ramp = |lo: f64, hi: f64| Spectrum(std::array::from_fn(|k| lo + (hi - lo) * k as f64 / (BANDS - 1) as f64));
    let d = |deg: f64| deg.to_radians().powi(2);
    SpectralPaint::from_parts(ramp(0.05, 0.4), &[(d(8.0), ramp(0.2, 0.05)), (d(2.0), ramp(0.05, 0.1))], 1.5, 0.03).unwrap()
}

#[test]
fn a_spectral_paint_round_trips_byte_for_byte() {
    let sp = paint();
    let p = Paint::spectral("blue-gold", &sp, None, provenance(), FlakeChoice::Auto);
    let text = p.to_json();
    assert!(text.contains("\"spectra\"") && text.contains("\"start_nm\": 400"), "{text}");
    let back = Paint::from_json(&text, "p.json").unwrap();
    assert_eq!(back, p);
    assert_eq!(back.to_json(), text);
    let again = SpectralPaint::from_file(&back.effective, back.spectra.as_ref().unwrap()).unwrap();
    assert_eq!(again, sp);
    // Sharpest first, as the RGB populations: the 2° population is flakes[0].
    assert!(again.populations()[0].0 < again.populations()[1].0);
    assert!((again.flakes[0].0[0] - 0.05).abs() < 1e-15);
}

#[test]
fn an_rgb_paint_file_has_no_spectra_and_is_unchanged() {
    let p = Paint::from_json(V1, "silver.json").unwrap();
    assert!(p.spectra.is_none());
    let text = p.to_json();
    assert!(!text.contains("spectra"));
    assert_eq!(Paint::from_json(&text, "s.json").unwrap(), p);
}

#[test]
fn spectra_that_disagree_with_the_colours_are_refused_naming_the_field() {
    let p = Paint::spectral("x", &paint(), None, provenance(), FlakeChoice::Auto);
    let mut v: serde_json::Value = serde_json::from_str(&p.to_json()).unwrap();
    // The substrate spectrum raised by 1e-4 in one band: its RGB moves by more than 1e-6.
    let x = v["spectra"]["substrate"][10].as_f64().unwrap();
    v["spectra"]["substrate"][10] = serde_json::json!(x + 1e-4);
    let e = Paint::from_json(&v.to_string(), "edited.json").unwrap_err().to_string();
    assert!(e.contains("edited.json") && e.contains("effective.a_eff.") && e.contains("projection"), "{e}");
    for (edit, want) in [
        (serde_json::json!({"start_nm": 380}), "spectra.start_nm"),
        (serde_json::json!({"flakes": [vec![0.1; 31]]}), "1 flake spectra for 2 flake populations"),
        (serde_json::json!({"substrate": vec![0.1; 30]}), "31 bands"),
        (serde_json::json!({"substrate": vec![-0.1; 31]}), "spectra.substrate[400 nm]"),
        (serde_json::json!({"colour": 1}), "unknown field `colour`"),
    ] {
        let mut w: serde_json::Value = serde_json::from_str(&p.to_json()).unwrap();
        for (k, val) in edit.as_object().unwrap() {
            w["spectra"][k] = val.clone();
        }
        let e = Paint::from_json(&w.to_string(), "edited.json").unwrap_err().to_string();
        assert!(e.contains(want), "want '{want}' in '{e}'");
    }
}
