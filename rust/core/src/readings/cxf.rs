//! CxF3 (ISO 17972-1) multi-angle readings, by the element and attribute names of the CxF3 core
//! schema (namespace `http://colorexchangeformat.com/CxF3-core`, as colour-cxf's generated
//! bindings spell it):
//!
//! `CxF/Resources/ObjectCollection/Object[@Name]/ColorValues/ReflectanceSpectrum[@ColorSpecification,
//! @StartWL]` holds a spectrum (reflectance factors, whitespace-separated), and
//! `CxF/Resources/ColorSpecificationCollection/ColorSpecification[@Id]/MeasurementSpec` its
//! `GeometryChoice/MultiAngle/BRDFAngle[@Notation]` (`IlluminationAngle`, `Aspecular`,
//! optional `Azimuth`, degrees) and `WavelengthRange[@StartWL, @Increment]`.
//!
//! Read: spectra at 10 nm that cover 400–700 nm (380–730 is common) are cut to 400–700; anything
//! else is refused. The BRDFAngle's angles are the geometry; a `Notation` that is a reciprocal name
//! of the same angles (`r45as15`) marks it reciprocal. Gloss is read from, and written to, the
//! Object's `TagCollection[@Name="flakelab"]/Tag[@Name="gloss60", @Value]`.
//! Write: spectral readings only (CxF3's `ColorCIELab` needs a tristimulus spec per geometry;
//! not written here).

use super::{check_value, Gloss, Reading, ReadingSet, Value};
use crate::colorimetry::{Spectrum, BANDS, START_NM, STEP_NM};
use crate::error::{excerpt, shorten, Error, Location, Result};
use crate::readings::Geometry;
use roxmltree::{Document, Node};
use std::collections::HashMap;
use std::fmt::Write;

/// The CxF3 core namespace.
pub const NAMESPACE: &str = "http://colorexchangeformat.com/CxF3-core";

struct Spec {
    geometry: std::result::Result<Geometry, String>,
    start_wl: Option<u32>,
    increment: Option<u32>,
}

fn is(n: &Node, local: &str) -> bool {
    n.is_element() && n.tag_name().name() == local && n.tag_name().namespace() == Some(NAMESPACE)
}

fn child<'a, 'i>(n: Node<'a, 'i>, local: &str) -> Option<Node<'a, 'i>> {
    n.children().find(|c| is(c, local))
}

fn children<'a, 'i: 'a>(n: Node<'a, 'i>, local: &'a str) -> impl Iterator<Item = Node<'a, 'i>> + 'a {
    n.children().filter(move |c| is(c, local))
}

/// Parses every Object with reflectance spectra; `file` names the source in errors.
pub fn parse(text: &str, file: &str) -> Result<Vec<ReadingSet>> {
    let doc = Document::parse(text)
        .map_err(|e| Error::parse(file, Location::Line(e.pos().row as usize), format!("malformed XML: {}", shorten(&e.to_string()))))?;
    let line = |n: &Node| doc.text_pos_at(n.range().start).row as usize;
    let err = |n: &Node, why: String| Error::parse(file, Location::Line(line(n)), format!("element <{}>: {why}", n.tag_name().name()));
    let root = doc.root_element();
    if !is(&root, "CxF") {
        let ns = root.tag_name().namespace().unwrap_or("no namespace");
        return Err(err(&root, format!("not a CxF3 file (root element in {}; expected <CxF> in {NAMESPACE})", excerpt(ns))));
    }
    let resources = child(root, "Resources").ok_or_else(|| err(&root, "no <Resources>".into()))?;
    let mut specs: HashMap<&str, Spec> = HashMap::new();
    for coll in children(resources, "ColorSpecificationCollection") {
        for cs in children(coll, "ColorSpecification") {
            let id = cs.attribute("Id").ok_or_else(|| err(&cs, "no Id attribute".into()))?;
            specs.insert(id, spec(cs, &err)?);
        }
    }
    let mut sets = Vec::new();
    for coll in children(resources, "ObjectCollection") {
        for obj in children(coll, "Object") {
            let mut set =
                ReadingSet { name: obj.attribute("Name").unwrap_or("").to_string(), readings: Vec::new(), gloss: Gloss::default() };
            let spectra = child(obj, "ColorValues").into_iter().flat_map(|cv| children(cv, "ReflectanceSpectrum"));
            for rs in spectra {
                let id = rs.attribute("ColorSpecification").ok_or_else(|| err(&rs, "no ColorSpecification attribute".into()))?;
                let spec = specs
                    .get(id)
                    .ok_or_else(|| err(&rs, format!("ColorSpecification '{}' is not in the ColorSpecificationCollection", excerpt(id))))?;
                let geometry = spec.geometry.clone().map_err(|why| err(&rs, format!("ColorSpecification '{}': {why}", excerpt(id))))?;
                let start = match rs.attribute("StartWL") {
                    Some(s) => Some(
                        s.trim().parse::<u32>().map_err(|_| err(&rs, format!("StartWL '{}' is not a whole number of nm", excerpt(s))))?,
                    ),
                    None => spec.start_wl,
                };
                let start =
                    start.ok_or_else(|| err(&rs, format!("no StartWL (on the spectrum or the WavelengthRange of '{}')", excerpt(id))))?;
                let values = rs
                    .text()
                    .unwrap_or("")
                    .split_ascii_whitespace()
                    .map(|t| t.parse::<f64>().map_err(|_| err(&rs, format!("not a number: '{}'", excerpt(t)))))
                    .collect::<Result<Vec<f64>>>()?;
                let spectrum = crop(&values, start, spec.increment.unwrap_or(STEP_NM)).map_err(|why| err(&rs, why))?;
                let value = Value::Spectrum(spectrum);
                check_value(&value).map_err(|why| err(&rs, why))?;
                if set.readings.iter().any(|r| r.geometry == geometry) {
                    return Err(err(&rs, format!("a second spectrum at {geometry} in Object '{}'", excerpt(&set.name))));
                }
                set.readings.push(Reading { geometry, value });
            }
            for tc in children(obj, "TagCollection").filter(|t| t.attribute("Name") == Some("flakelab")) {
                for tag in children(tc, "Tag") {
                    let name = tag.attribute("Name").unwrap_or("");
                    let Some(slot) = set.gloss.slot(name) else { continue };
                    let v = tag.attribute("Value").unwrap_or("");
                    let gu = v.trim().parse::<f64>().ok().filter(|g| g.is_finite() && *g >= 0.0);
                    *slot = Some(gu.ok_or_else(|| err(&tag, format!("{name}: '{}' is not a gloss value (GU ≥ 0)", excerpt(v))))?);
                }
            }
            if !set.readings.is_empty() {
                sets.push(set);
            }
        }
    }
    if sets.is_empty() {
        return Err(err(&root, "no Object has a ReflectanceSpectrum".into()));
    }
    Ok(sets)
}

fn spec<'a, 'i>(cs: Node<'a, 'i>, err: &dyn Fn(&Node, String) -> Error) -> Result<Spec> {
    let ms = child(cs, "MeasurementSpec");
    let (mut start_wl, mut increment) = (None, None);
    if let Some(wr) = ms.and_then(|m| child(m, "WavelengthRange")) {
        let num = |a: &str| -> Result<Option<u32>> {
            wr.attribute(a)
                .map(|v| v.trim().parse::<u32>().map_err(|_| err(&wr, format!("{a} '{}' is not a whole number of nm", excerpt(v)))))
                .transpose()
        };
        (start_wl, increment) = (num("StartWL")?, num("Increment")?);
    }
    let angles: Vec<Node> = ms
        .and_then(|m| child(m, "GeometryChoice"))
        .and_then(|g| child(g, "MultiAngle"))
        .map(|ma| children(ma, "BRDFAngle").collect())
        .unwrap_or_default();
    let geometry = match angles.as_slice() {
        [] => Err("unknown geometry: no MeasurementSpec/GeometryChoice/MultiAngle/BRDFAngle".to_string()),
        [a] => {
            let angle = |name: &str, required: bool| -> Result<f64> {
                match child(*a, name) {
                    None if !required => Ok(0.0),
                    None => Err(err(a, format!("no <{name}>"))),
                    Some(n) => {
                        let t = n.text().unwrap_or("").trim();
                        t.parse::<f64>().map_err(|_| err(&n, format!("not a number: '{}'", excerpt(t))))
                    }
                }
            };
            let (i, s, z) = (angle("IlluminationAngle", true)?, angle("Aspecular", true)?, angle("Azimuth", false)?);
            let named = a.attribute("Notation").and_then(|n| Geometry::parse(n).ok());
            let reciprocal = named.is_some_and(|g| g.reciprocal && g.illumination_deg == i && g.aspecular_deg == s && g.azimuth_deg == z);
            Ok(Geometry::new(i, s, z, reciprocal).map_err(|why| err(a, why))?)
        }
        _ => Err(format!("unknown geometry: {} BRDFAngle elements (a spectrum needs one)", angles.len())),
    };
    Ok(Spec { geometry, start_wl, increment })
}

/// The 400–700 nm bands of a spectrum starting at `start` nm with `increment` nm steps.
fn crop(values: &[f64], start: u32, increment: u32) -> std::result::Result<Spectrum, String> {
    let end = START_NM + STEP_NM * (BANDS as u32 - 1);
    let wrong = || {
        format!(
            "a spectrum of {} values from {start} nm in {increment} nm steps; expected 10 nm steps covering {START_NM}–{end} nm ({BANDS} values from {START_NM})",
            values.len()
        )
    };
    if increment != STEP_NM || start > START_NM || !(START_NM - start).is_multiple_of(STEP_NM) {
        return Err(wrong());
    }
    let skip = ((START_NM - start) / STEP_NM) as usize;
    if values.len() < skip + BANDS {
        return Err(wrong());
    }
    let mut s = [0.0; BANDS];
    s.copy_from_slice(&values[skip..skip + BANDS]);
    Ok(Spectrum(s))
}

/// XML text with `&`, `<`, `>`, `"`, `'` escaped (attribute values and element text alike).
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c if (c as u32) < 0x20 && !matches!(c, '\t' | '\n' | '\r') => {
                write!(out, "&#x{:X};", c as u32).ok();
            }
            c => out.push(c),
        }
    }
    out
}

/// The CxF3 document of a set of spectral readings (`file` names the target in errors). No
/// timestamp: the schema requires an Object's CreationDate, written as 1970-01-01T00:00:00Z
/// ("unknown"), so that the same readings give the same bytes.
pub fn to_string(set: &ReadingSet, file: &str) -> Result<String> {
    let mut objs = String::new();
    let mut specs = String::new();
    for r in &set.readings {
        let Value::Spectrum(s) = r.value else {
            return Err(Error::parse(
                file,
                Location::File,
                format!("CxF3 is written for spectral readings; these are {} values (write a CSV)", r.value.kind().name()),
            ));
        };
        let id = format!("CS_{}", r.geometry);
        let vals: Vec<String> = s.0.iter().map(|v| v.to_string()).collect();
        writeln!(
            objs,
            "          <cc:ReflectanceSpectrum ColorSpecification=\"{}\" StartWL=\"{START_NM}\">{}</cc:ReflectanceSpectrum>",
            escape(&id),
            vals.join(" ")
        )
        .ok();
        let g = r.geometry;
        let az = if g.azimuth_deg != 0.0 { format!("<cc:Azimuth>{}</cc:Azimuth>", g.azimuth_deg) } else { String::new() };
        write!(
            specs,
            "      <cc:ColorSpecification Id=\"{}\">\n        <cc:MeasurementSpec>\n          <cc:MeasurementType>Spectrum_Reflectance</cc:MeasurementType>\n          \
             <cc:GeometryChoice>\n            <cc:MultiAngle>\n              <cc:BRDFAngle Notation=\"{}\"><cc:IlluminationAngle>{}</cc:IlluminationAngle>\
             <cc:Aspecular>{}</cc:Aspecular>{az}</cc:BRDFAngle>\n            </cc:MultiAngle>\n          </cc:GeometryChoice>\n          \
             <cc:WavelengthRange StartWL=\"{START_NM}\" Increment=\"{STEP_NM}\"/>\n        </cc:MeasurementSpec>\n      </cc:ColorSpecification>\n",
            escape(&id),
            escape(&g.to_string()),
            g.illumination_deg,
            g.aspecular_deg
        )
        .ok();
    }
    let mut tags = String::new();
    for (name, _) in Gloss::NAMES {
        if let Some(gu) = set.gloss.get(name) {
            writeln!(tags, "          <cc:Tag Name=\"{name}\" Value=\"{gu}\"/>").ok();
        }
    }
    if !tags.is_empty() {
        tags = format!("        <cc:TagCollection Name=\"flakelab\">\n{tags}        </cc:TagCollection>\n");
    }
    Ok(format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<cc:CxF xmlns:cc=\"{NAMESPACE}\">\n  <cc:FileInformation>\n    <cc:Creator>Flakelab {}</cc:Creator>\n  \
         </cc:FileInformation>\n  <cc:Resources>\n    <cc:ObjectCollection>\n      <cc:Object ObjectType=\"Standard\" Name=\"{}\" Id=\"1\">\n        \
         <cc:CreationDate>1970-01-01T00:00:00Z</cc:CreationDate>\n        <cc:ColorValues>\n{objs}        </cc:ColorValues>\n{tags}      </cc:Object>\n    \
         </cc:ObjectCollection>\n    <cc:ColorSpecificationCollection>\n{specs}    </cc:ColorSpecificationCollection>\n  </cc:Resources>\n</cc:CxF>\n",
        crate::VERSION,
        escape(&set.name)
    ))
}
