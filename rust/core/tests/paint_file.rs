//! The paint file: `flakelab.paint/2` with flake populations and kinds; `/1` files read and
//! upgraded; bad distributions and unknown fields refused with the reason.

use flakelab_core::composition::FlakeKind;
use flakelab_core::paint::{Paint, Provenance, FORMAT};
use flakelab_core::{Effective, Rgb};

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

fn two_population_paint() -> Paint {
    let d = |deg: f64| deg.to_radians().powi(2);
    let e = Effective::with_populations(
        Rgb([0.02, 0.02, 0.025]),
        &[(d(2.0), Rgb([0.2, 0.2, 0.21])), (d(8.0), Rgb([0.45, 0.46, 0.48]))],
        1.5,
        0.02,
    )
    .unwrap();
    Paint::new("two", e, None, provenance())
}

#[test]
fn a_version_1_file_is_read_and_upgraded_to_the_same_paint() {
    assert!(V1.contains("\"flakelab.paint/1\""));
    let p = Paint::from_json(V1, "silver.json").unwrap();
    assert_eq!(p.format, FORMAT);
    assert!(p.effective.flakes.is_single());
    let c = p.composition.unwrap();
    assert_eq!(c.flake_kind, FlakeKind::Translucent);
    assert_eq!(p.attributes.unwrap().get(flakelab_core::design::Attribute::GlitterSharpness), 1.0);
    // The numbers are the file's (δ as written, one lobe).
    let v: serde_json::Value = serde_json::from_str(V1).unwrap();
    assert_eq!(p.effective.delta, v["effective"]["delta"].as_f64().unwrap());
    // Written as /2 and read again: the same paint.
    let again = Paint::from_json(&p.to_json(), "again.json").unwrap();
    assert_eq!(again, p);
}

#[test]
fn a_two_population_opaque_paint_round_trips() {
    let p = two_population_paint();
    let c = p.composition.expect("R_eff 0.69 needs opaque flakes, and has them");
    assert_eq!(c.flake_kind, FlakeKind::Opaque);
    let text = p.to_json();
    assert!(text.contains("\"flakes\"") && text.contains("\"opaque\""));
    let back = Paint::from_json(&text, "two.json").unwrap();
    assert_eq!(back, p);
    assert_eq!(back.effective.flakes.len(), 2);
}

fn edited(f: impl FnOnce(&mut serde_json::Value)) -> String {
    let mut v: serde_json::Value = serde_json::from_str(&two_population_paint().to_json()).unwrap();
    f(&mut v);
    serde_json::to_string(&v).unwrap()
}

#[test]
fn bad_distributions_and_unknown_fields_are_refused_with_the_reason() {
    let negative = edited(|v| {
        v["effective"]["flakes"][0]["share"][0] = serde_json::json!(-0.1);
        v["effective"]["flakes"][1]["share"][0] = serde_json::json!(1.1);
    });
    let e = Paint::from_json(&negative, "neg.json").unwrap_err().to_string();
    assert!(e.contains("neg.json") && e.contains("negative"), "{e}");

    let unnormalised = edited(|v| v["effective"]["flakes"][0]["share"][1] = serde_json::json!(0.9));
    let e = Paint::from_json(&unnormalised, "norm.json").unwrap_err().to_string();
    assert!(e.contains("sum to 1"), "{e}");

    let increasing_order = edited(|v| {
        let f = v["effective"]["flakes"].as_array_mut().unwrap();
        f.swap(0, 1);
    });
    let e = Paint::from_json(&increasing_order, "order.json").unwrap_err().to_string();
    assert!(e.contains("sharpest first"), "{e}");

    let unknown_v1 = V1.replacen("\"eta\": 1.4,", "\"eta\": 1.4, \"haze\": 0.2,", 1);
    assert_ne!(unknown_v1, V1);
    let e = Paint::from_json(&unknown_v1, "old.json").unwrap_err().to_string();
    assert!(e.contains("old.json") && e.contains("haze"), "{e}");

    let v1_with_flakes = V1.replacen("\"eta\": 1.4,", "\"eta\": 1.4, \"flakes\": [],", 1);
    let e = Paint::from_json(&v1_with_flakes, "old2.json").unwrap_err().to_string();
    assert!(e.contains("flakelab.paint/1"), "{e}");
}
