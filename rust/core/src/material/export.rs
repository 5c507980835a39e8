//! The table as an EXR file, and where the standard-material exports' fit starts.

use super::principled::OpenPbr;
use super::table::{MaterialTable, TABLE_COLUMNS, TABLE_ROWS};
use crate::model::Effective;
use crate::rgb::Rgb;

/// Writes the material's table as an RGBA float EXR (top row first, as EXR stores it; the same
/// rows as [`MaterialTable::pixels`]) with `provenance` as text attributes of its header (`flakelab:*`),
/// atomically. Non-Latin-1 characters (EXR text is bytes) become '?'.
pub fn write_table_exr(lut: &MaterialTable, path: &str, provenance: &[(&str, String)]) -> crate::error::Result<()> {
    use exr::prelude::*;
    let px = lut.pixels();
    let (w, h) = (TABLE_COLUMNS, TABLE_ROWS);
    let channels = SpecificChannels::rgba(|Vec2(x, y): Vec2<usize>| {
        let k = ((h - 1 - y) * w + x) * 4; // EXR's first row is the top
        (px[k], px[k + 1], px[k + 2], px[k + 3])
    });
    let mut layer = Layer::new((w, h), LayerAttributes::named("flakelab_material_table"), Encoding::FAST_LOSSLESS, channels);
    let latin1 = |s: &str| -> String { s.chars().map(|c| if (c as u32) < 256 { c } else { '?' }).collect() };
    for (k, v) in provenance {
        let (Some(key), Some(value)) = (Text::new_or_none(latin1(&format!("flakelab:{k}"))), Text::new_or_none(latin1(v))) else {
            continue;
        };
        layer.attributes.other.insert(key, AttributeValue::Text(value));
    }
    crate::atomic::write_with(path, |tmp| {
        Image::from_layer(layer)
            .write()
            .to_file(tmp)
            .map_err(|e| crate::error::Error::Io { path: path.to_string(), reason: format!("writing EXR: {e}") })
    })
}

/// Reads back a table EXR's `flakelab:*` header attributes and pixels (bottom row first).
pub fn read_table_exr(path: &str) -> crate::error::Result<(Vec<(String, String)>, Vec<f32>)> {
    use exr::prelude::*;
    let bad = |e: exr::error::Error| {
        crate::error::Error::parse(
            path,
            crate::error::Location::File,
            format!("not a readable EXR: {}", crate::error::shorten(&e.to_string())),
        )
    };
    // The header is read first and a table's size demanded before any pixel is allocated: a
    // damaged or hostile header claiming 10⁵ × 10⁵ pixels would otherwise cost 160 GB here.
    let meta = exr::meta::MetaData::read_from_file(path, false).map_err(bad)?;
    for h in meta.headers.iter() {
        let (w, h) = (h.layer_size.width(), h.layer_size.height());
        if (w, h) != (TABLE_COLUMNS, TABLE_ROWS) {
            return Err(crate::error::Error::parse(
                path,
                crate::error::Location::File,
                format!("not a material table: its header claims {w}×{h} pixels, a table has {TABLE_COLUMNS}×{TABLE_ROWS}"),
            ));
        }
    }
    let image = read_first_rgba_layer_from_file(
        path,
        |res, _| (res, vec![0f32; res.width() * res.height() * 4]),
        |(res, v): &mut (Vec2<usize>, Vec<f32>), Vec2(x, y), (r, g, b, a): (f32, f32, f32, f32)| {
            let k = ((res.height() - 1 - y) * res.width() + x) * 4;
            v[k..k + 4].copy_from_slice(&[r, g, b, a]);
        },
    )
    .map_err(bad)?;
    let attrs = image
        .layer_data
        .attributes
        .other
        .iter()
        .filter_map(|(k, v)| match v {
            AttributeValue::Text(t) => Some((k.to_string(), t.to_string())),
            _ => None,
        })
        .filter(|(k, _)| k.starts_with("flakelab:"))
        .collect();
    Ok((attrs, image.layer_data.channel_data.pixels.1))
}

/// The starting point of the export's fit (and the export before it was fitted): the coat is the
/// binder (IOR η, the gloss lobe's own roughness √(w/√2)); the base mixes a metal (the flakes)
/// and a diffuse (the shade) by metalness = the flakes' share of the luminance of the directional
/// albedo at normal view, with `base_color` the sum of the two
/// albedos — the model's own terms ([`albedos_at_normal_view`]), not the table's closures, whose
/// broad Beckmann lobe carries part of the shade (a flake-free paint once exported 93 % metal).
/// The metal's roughness is the table's flake lobe's.
pub fn openpbr_start(p: &Effective, lut: &MaterialTable) -> OpenPbr {
    let k = TABLE_COLUMNS - 1; // normal view
    let (flakes, shade) = albedos_at_normal_view(p);
    let total = flakes + shade;
    let lum = Rgb::luminance;
    let metalness = if lum(total) > 0.0 { lum(flakes) / lum(total) } else { 0.0 };
    OpenPbr {
        base_weight: 1.0,
        base_color: total.map(|v| v.min(1.0)).0,
        base_metalness: metalness,
        specular_weight: 0.0,
        specular_color: [1.0; 3],
        specular_roughness: lut.alpha_flake[k].sqrt(),
        specular_ior: 1.5,
        coat_weight: 1.0,
        coat_ior: p.eta,
        // The binder's own gloss width, w/√2 as a Beckmann α (the table's normal-view column is
        // a compromise over the hemisphere's lights, and the fit holds the coat within 1.5× of
        // its start: README "Exports").
        coat_roughness: (p.w / 2f64.sqrt()).sqrt(),
        coat_color: [1.0; 3],
    }
}

/// The directional albedos ∫ f cos θi dω of the flake and the shade terms of the model for a
/// viewer along the normal. The terms are then symmetric about the normal, so the integral is
/// 2π ∫₀^{π/2} f(θi) cos θi sin θi dθi: 16 Gauss–Legendre panels of 16 nodes, which integrate
/// the sharpest lobe the fit allows (√δ 0.18°, 0.01 rad wide in θi) to a few 1e-6 (tested
/// against a brute-force quadrature).
pub fn albedos_at_normal_view(p: &Effective) -> (Rgb, Rgb) {
    use crate::fresnel::gauss_legendre_nodes;
    use crate::model::Geometry;
    use std::f64::consts::{FRAC_PI_2, PI};
    let lobes = p.lobes();
    let (mut flakes, mut shade) = (Rgb::ZERO, Rgb::ZERO);
    gauss_legendre_nodes(0.0, FRAC_PI_2, 16, |t, wt| {
        let wi = [t.sin(), 0.0, t.cos()];
        let terms = p.terms_with(&Geometry::new(wi, [0.0, 0.0, 1.0], p.eta), &lobes);
        let k = 2.0 * PI * wt * t.cos() * t.sin();
        flakes = flakes + terms.glitter * k;
        shade = shade + terms.shade * k;
    });
    (flakes, shade)
}
