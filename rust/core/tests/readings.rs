//! Multi-angle readings: geometry names and directions, the readings CSV and CxF3 files.

use flakelab_core::colorimetry::{Spectrum, BANDS};
use flakelab_core::geometry::specular_centred;
use flakelab_core::instrument::{Lab, ASPECULAR_DEG};
use flakelab_core::readings::{
    csv, cxf, named_set, read_readings, write_readings, Geometry, Gloss, Reading, ReadingSet, Value, NAMED_SETS,
};
use flakelab_core::Rgb;

fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    (0..3).all(|k| (a[k] - b[k]).abs() < tol)
}

fn deg(d: f64) -> (f64, f64) {
    d.to_radians().sin_cos()
}

#[test]
fn names_round_trip() {
    for name in ["45as15", "45as-15", "r45as15", "15as-45", "45as25az90", "45as60az-125.3", "15as46.9az104.5", "45as110", "0as30"] {
        let g = Geometry::parse(name).unwrap();
        assert_eq!(g.to_string(), name);
        assert_eq!(Geometry::parse(&g.name()).unwrap(), g);
    }
    let g = Geometry::parse("45as60az-125.3").unwrap();
    assert_eq!((g.illumination_deg, g.aspecular_deg, g.azimuth_deg, g.reciprocal), (45.0, 60.0, -125.3, false));
    assert!(Geometry::parse("r45as15").unwrap().reciprocal);
    // X-Rite's software spelling, read as the canonical name.
    assert_eq!(Geometry::parse("45asMinus15").unwrap().to_string(), "45as-15");
    assert_eq!(Geometry::parse("45as25azMinus90").unwrap().to_string(), "45as25az-90");
    for (bad, why) in [
        ("45x15", "not a geometry name"),
        ("45as", "not a geometry name"),
        ("45as1e1", "not a geometry name"),
        ("95as15", "illumination angle 95 is outside [0, 90)"),
        ("45as200", "aspecular angle 200 is outside [-180, 180]"),
        ("45as-60", "below the horizon"),
        ("45as140", "below the horizon"),
    ] {
        let e = Geometry::parse(bad).unwrap_err();
        assert!(e.contains(why), "{bad}: {e}");
    }
}

#[test]
fn in_plane_directions_follow_astm_e2194() {
    // 45° light at +x: wi = (sin 45, 0, cos 45).
    let wi45 = [deg(45.0).0, 0.0, deg(45.0).1];
    // 45as15: the detector 30° from the normal on the specular side (−x).
    let cases = [
        ("45as15", [-deg(30.0).0, 0.0, deg(30.0).1]),
        ("45as-15", [-deg(60.0).0, 0.0, deg(60.0).1]),
        ("45as45", [0.0, 0.0, 1.0]),
        ("45as110", [deg(65.0).0, 0.0, deg(65.0).1]),
    ];
    for (name, want) in cases {
        let (wi, wo) = Geometry::parse(name).unwrap().directions();
        assert!(close(wi, wi45, 1e-15) && close(wo, want, 1e-15), "{name}: {wi:?} {wo:?}");
    }
    // 15as-45: light 15° at +x, the detector 60° on the specular side.
    let (wi, wo) = Geometry::parse("15as-45").unwrap().directions();
    assert!(close(wi, [deg(15.0).0, 0.0, deg(15.0).1], 1e-15) && close(wo, [-deg(60.0).0, 0.0, deg(60.0).1], 1e-15));
    // Reciprocal: light and detector exchanged.
    let (wi, wo) = Geometry::parse("r45as15").unwrap().directions();
    assert!(close(wo, wi45, 1e-15) && close(wi, [-deg(30.0).0, 0.0, deg(30.0).1], 1e-15));
    // The same directions as instrument.rs's multi-angle readings.
    for g in ASPECULAR_DEG {
        let (wi, wo) = Geometry::in_plane(45.0, g).unwrap().directions();
        let (a, b) = specular_centred(45.0, g.abs(), if g > 0.0 { 0.0 } else { 180.0 });
        assert!(close(wi, a, 1e-15) && close(wo, b, 1e-15), "{g}");
    }
}

#[test]
fn out_of_plane_directions_match_x_rites_detectors() {
    // X-Rite's pairs (its multi-angle software's tests, in its frame with the light at −x; here
    // turned 180° about the normal): detector A = (0.640856, 0.422618, 0.640856) is 45as25az90
    // under 45° light and 15as38.3az43 under 15°; detector B = (0, 0.707107, 0.707107) is
    // 45as60az125.3 and 15as46.9az104.5.
    let turn = |v: [f64; 3]| [-v[0], -v[1], v[2]];
    let a = turn([0.640856, 0.422618, 0.640856]);
    let b = turn([0.0, 0.5f64.sqrt(), 0.5f64.sqrt()]);
    for (name, want, tol) in [
        ("45as25az90", a, 1e-6),
        ("45as60az125.3", b, 5e-4),
        ("15as38.3az43", a, 2e-3),
        ("15as46.9az104.5", b, 2e-3),
        ("45as25az-90", [a[0], -a[1], a[2]], 1e-6),
        ("45as60az-125.3", [b[0], -b[1], b[2]], 5e-4),
    ] {
        let (_, wo) = Geometry::parse(name).unwrap().directions();
        assert!(close(wo, want, tol), "{name}: {wo:?} vs {want:?}");
    }
    // Azimuth ±180 is in the plane, on the normal's side: 45as15az180 = 45as15.
    let (_, wo) = Geometry::parse("45as15az180").unwrap().directions();
    assert!(close(wo, Geometry::parse("45as15").unwrap().directions().1, 1e-15));
}

#[test]
fn named_sets_parse_and_name_their_source() {
    for s in &NAMED_SETS {
        let gs = named_set(s.name).unwrap();
        assert_eq!(gs.len(), s.geometries.len());
        assert!(!s.source.is_empty());
    }
    assert_eq!(named_set("ma-t12").unwrap().len(), 12);
    let e2194: Vec<f64> = named_set("e2194").unwrap().iter().map(|g| g.aspecular_deg).collect();
    assert_eq!(e2194, ASPECULAR_DEG.to_vec());
    assert!(named_set("ma-t99").unwrap_err().to_string().contains("unknown set 'ma-t99'"));
}

fn spectral_set() -> ReadingSet {
    let readings = named_set("ma-t12")
        .unwrap()
        .into_iter()
        .enumerate()
        .map(|(k, geometry)| {
            let s: [f64; BANDS] =
                std::array::from_fn(|b| 0.01 + 0.9 * ((k as f64 + 1.0) * 0.37 + b as f64 * 0.11).sin().abs() / (1.0 + k as f64 * 0.1));
            Reading { geometry, value: Value::Spectrum(Spectrum(s)) }
        })
        .collect();
    ReadingSet { name: "red <metallic> & co".into(), readings, gloss: Gloss { gloss20: Some(81.5), gloss60: Some(90.25), gloss85: None } }
}

fn temp(name: &str) -> String {
    std::env::temp_dir().join(format!("flakelab-readings-{}-{name}", std::process::id())).to_string_lossy().to_string()
}

#[test]
fn csv_and_cxf_round_trip() {
    let set = spectral_set();
    for ext in ["csv", "cxf"] {
        let path = temp(&format!("rt.{ext}"));
        write_readings(&path, &set).unwrap();
        let back = read_readings(&path).unwrap();
        std::fs::remove_file(&path).ok();
        assert_eq!(back.readings, set.readings, "{ext}");
        assert_eq!(back.gloss, set.gloss, "{ext}");
        if ext == "cxf" {
            assert_eq!(back.name, set.name);
        }
    }
    // RGB and CIELAB sets in the CSV, with the angle columns on reading.
    let rgb = ReadingSet {
        name: String::new(),
        readings: vec![Reading { geometry: Geometry::parse("45as15").unwrap(), value: Value::Rgb(Rgb([0.5, 0.25, 0.125])) }],
        gloss: Gloss::default(),
    };
    assert_eq!(csv::parse(&csv::to_string(&rgb, "a comment"), "x.csv").unwrap(), rgb);
    let lab = ReadingSet {
        readings: vec![Reading { geometry: Geometry::parse("15as-45").unwrap(), value: Value::Lab(Lab { l: 40.5, a: -3.25, b: 12.0 }) }],
        ..rgb.clone()
    };
    let text = csv::to_string(&lab, "");
    assert!(text.starts_with("geometry,L,a,b\n15as-45,40.5,-3.25,12\n"), "{text}");
    assert_eq!(csv::parse(&text, "x.csv").unwrap(), lab);
    let by_angles = csv::parse("azimuth_deg,L,a,b,illumination_deg,aspecular_deg\n0,40.5,-3.25,12,15,-45\n", "x.csv").unwrap();
    assert_eq!(by_angles, lab);
    assert!(cxf::to_string(&lab, "x.cxf")
        .unwrap_err()
        .to_string()
        .contains("x.cxf: CxF3 is written for spectral readings; these are lab values"));
}

#[test]
fn bad_csv_names_file_line_column_and_reason() {
    let bands: Vec<String> = (0..BANDS).map(|k| (400 + 10 * k).to_string()).collect();
    let h = format!("geometry,{}\n", bands.join(","));
    let row = |g: &str, v: &str| format!("{g},{v}{}\n", ",0.5".repeat(BANDS - 1));
    let cases = [
        (String::new(), "r.csv: empty file".to_string()),
        ("geometry,x,y\n".into(), "r.csv:1: no value columns".into()),
        ("geometry,r,g\n".into(), "r.csv:1: missing column 'b'".into()),
        ("geometry,r,g,b,q\n".into(), "r.csv:1: unknown column 'q'".into()),
        ("geometry,r,g,b,illumination_deg\n".into(), "r.csv:1: both a 'geometry' column and angle columns".into()),
        ("illumination_deg,r,g,b\n".into(), "r.csv:1: missing the geometry".into()),
        ("geometry,r,g,b,r\n".into(), "r.csv:1: column 'r' appears twice".into()),
        (h.clone(), "r.csv: no readings after the header".into()),
        (format!("{h}{}", row("45as15", "x")), "r.csv:2: column 400: not a number: 'x'".into()),
        (format!("{h}{}", row("45as15", "-0.1")), "r.csv:2: band 400 nm = -0.1 is negative".into()),
        (format!("{h}{}", row("45as15", "NaN")), "r.csv:2: column 400: value is NaN, not a finite number".into()),
        (format!("{h}{}", row("45az15", "0.5")), "r.csv:2: column geometry: '45az15' is not a geometry name".into()),
        (format!("{h}{}", row("45as-60", "0.5")), "r.csv:2: column geometry: 45as-60: the detector is at or below the horizon".into()),
        (format!("{h}{}{}", row("45as15", "0.5"), row("45as15", "0.6")), "r.csv:3: repeats the geometry 45as15 of line 2".into()),
        (format!("{h}45as15,0.5\n"), format!("r.csv:2: expected {} values, found 2", BANDS + 1)),
        (format!("{h}{}gloss60,90{}\n", row("45as15", "0.5"), ",".repeat(BANDS - 1)), String::new()),
        (
            format!("{h}gloss60,90,1{}\n", ",".repeat(BANDS - 2)),
            "r.csv:2: column 410: a gloss60 row has its gloss units in column 400 only".into(),
        ),
        (format!("{h}gloss60,-1{}\n", ",".repeat(BANDS - 1)), "r.csv:2: column 400: negative gloss -1".into()),
        (format!("{h}gloss60,1{0}\ngloss60,2{0}\n", ",".repeat(BANDS - 1)), "r.csv:3: repeats gloss60 of line 2".into()),
    ];
    for (text, want) in cases {
        match csv::parse(&text, "r.csv") {
            Ok(set) => assert!(want.is_empty() && set.gloss.gloss60 == Some(90.0), "{text:?} parsed, want '{want}'"),
            Err(e) => assert!(!want.is_empty() && e.to_string().contains(&want), "got '{e}', want '{want}'"),
        }
    }
}

fn cxf_doc(spectrum: &str, spec: &str) -> String {
    format!(
        "<?xml version=\"1.0\"?>\n<cc:CxF xmlns:cc=\"http://colorexchangeformat.com/CxF3-core\">\n<cc:Resources>\n<cc:ObjectCollection>\n\
         <cc:Object ObjectType=\"Target\" Name=\"p\" Id=\"1\"><cc:ColorValues>\n{spectrum}\n</cc:ColorValues></cc:Object>\n</cc:ObjectCollection>\n\
         <cc:ColorSpecificationCollection>\n<cc:ColorSpecification Id=\"CS1\"><cc:MeasurementSpec>\n\
         <cc:MeasurementType>Spectrum_Reflectance</cc:MeasurementType>\n{spec}\n</cc:MeasurementSpec></cc:ColorSpecification>\n\
         </cc:ColorSpecificationCollection>\n</cc:Resources>\n</cc:CxF>\n"
    )
}

#[test]
fn cxf_reads_380_to_730_and_names_element_line_and_reason() {
    let geo = "<cc:GeometryChoice><cc:MultiAngle><cc:BRDFAngle Notation=\"r45as15\"><cc:IlluminationAngle>45</cc:IlluminationAngle>\
               <cc:Aspecular>15</cc:Aspecular></cc:BRDFAngle></cc:MultiAngle></cc:GeometryChoice>\n<cc:WavelengthRange StartWL=\"380\" Increment=\"10\"/>";
    let vals36: Vec<String> = (0..36).map(|k| format!("{}", 0.01 * k as f64)).collect();
    let spectrum = |v: &[String]| format!("<cc:ReflectanceSpectrum ColorSpecification=\"CS1\">{}</cc:ReflectanceSpectrum>", v.join(" "));
    let sets = cxf::parse(&cxf_doc(&spectrum(&vals36), geo), "m.cxf").unwrap();
    let r = &sets[0].readings[0];
    assert_eq!(r.geometry.to_string(), "r45as15");
    let Value::Spectrum(s) = r.value else { panic!("{r:?}") };
    assert_eq!((s.0[0], s.0[30]), (0.02, 0.32), "cut to 400–700 nm");
    let in_plane = geo.replace("Notation=\"r45as15\"", "Notation=\"45as15\"");
    let cases = [
        ("<cc:CxF>".to_string(), "m.cxf:1: malformed XML".to_string()),
        ("<?xml version=\"1.0\"?>\n<CxF/>".into(), "m.cxf:2: element <CxF>: not a CxF3 file".into()),
        (
            cxf_doc(&spectrum(&vals36[..20]), &in_plane),
            "m.cxf:6: element <ReflectanceSpectrum>: a spectrum of 20 values from 380 nm in 10 nm steps".into(),
        ),
        (
            cxf_doc("<cc:ReflectanceSpectrum StartWL=\"400\">0.5</cc:ReflectanceSpectrum>", &in_plane),
            "m.cxf:6: element <ReflectanceSpectrum>: no ColorSpecification attribute".into(),
        ),
        (
            cxf_doc(&spectrum(&vals36).replace("CS1", "CS9"), &in_plane),
            "element <ReflectanceSpectrum>: ColorSpecification 'CS9' is not in the ColorSpecificationCollection".into(),
        ),
        (
            cxf_doc(&spectrum(&vals36), "<cc:WavelengthRange StartWL=\"380\" Increment=\"10\"/>"),
            "element <ReflectanceSpectrum>: ColorSpecification 'CS1': unknown geometry".into(),
        ),
        (
            cxf_doc(&spectrum(&vals36), &in_plane.replace(">15<", ">-60<")),
            "element <BRDFAngle>: 45as-60: the detector is at or below the horizon".into(),
        ),
        (cxf_doc(&spectrum(&vals36), &in_plane.replace("Increment=\"10\"", "Increment=\"5\"")), "in 5 nm steps".into()),
        (cxf_doc(&spectrum(&vals36).replace("0.05", "x"), &in_plane), "element <ReflectanceSpectrum>: not a number: 'x'".into()),
    ];
    for (text, want) in cases {
        let e = cxf::parse(&text, "m.cxf").unwrap_err().to_string();
        assert!(e.contains(&want), "got '{e}', want '{want}'");
    }
}

#[test]
fn cxf_escapes_what_it_writes() {
    assert_eq!(cxf::escape("a<b & \"c\" 'd'>\u{1}"), "a&lt;b &amp; &quot;c&quot; &apos;d&apos;&gt;&#x1;");
}
