//! Polar plots of measured against fitted BRDF, like the paper's Table 3: one panel per incidence
//! angle σ, the plane of incidence, log scale. Drawn with `plotters` (anti-aliased lines, text in
//! the bundled DejaVu Sans, `fonts/`) into an RGB buffer and encoded by the `png` crate.
//!
//! In each panel the view direction's angle from the normal is the polar angle (the mirror side
//! to the right), the radius is log₁₀ of the BRDF from the panel's lowest to its highest decade
//! (a ring and its label at every decade), the measured values are dots and the model is a line,
//! red, green and blue for the three channels; the light's direction is drawn in orange, the
//! mirror direction dashed. The incidence is the panel's caption.

use crate::error::{Error, Result};
use crate::measurement::Sample;
use crate::model::Effective;
use plotters::prelude::*;

const PANEL: usize = 360;
const PANEL_H: usize = 230;
const COLUMNS: usize = 3;
const FONT: &str = "sans-serif";

/// Registers the bundled font with plotters once (its text needs one; no system font is read).
fn font() -> Result<()> {
    static REGISTERED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *REGISTERED
        .get_or_init(|| plotters::style::register_font(FONT, FontStyle::Normal, include_bytes!("../fonts/DejaVuSans.ttf")).is_ok());
    if ok {
        Ok(())
    } else {
        Err(Error::Io { path: "fonts/DejaVuSans.ttf".into(), reason: "the bundled font could not be read".into() })
    }
}

fn drawing(path: &str) -> impl Fn(String) -> Error + '_ {
    move |e| Error::Io { path: path.to_string(), reason: format!("drawing the plot: {e}") }
}

/// Samples in the plane of incidence: (σ° rounded, signed view angle ϑ in radians, positive on
/// the mirror side, value).
fn in_plane(samples: &[Sample]) -> Vec<(i64, f64, crate::rgb::Rgb)> {
    samples
        .iter()
        .filter_map(|s| {
            let (wi, wo) = (s.wi, s.wo);
            let ri = (wi[0] * wi[0] + wi[1] * wi[1]).sqrt();
            let cross = wi[0] * wo[1] - wi[1] * wo[0];
            if cross.abs() > 1e-6 {
                return None;
            }
            let sigma = wi[2].clamp(-1.0, 1.0).acos().to_degrees().round() as i64;
            // Signed view angle: positive where wo lies opposite to the light (the mirror side).
            let side = if ri < 1e-12 {
                if wo[0] >= 0.0 {
                    1.0
                } else {
                    -1.0
                }
            } else if wi[0] * wo[0] + wi[1] * wo[1] <= 0.0 {
                1.0
            } else {
                -1.0
            };
            let theta = wo[2].clamp(-1.0, 1.0).acos() * side;
            Some((sigma, theta, s.value))
        })
        .collect()
}

/// Draws the polar plots of `samples` against `paint` and writes them to `path` (PNG). Returns
/// the number of panels.
pub fn write_polar_png(samples: &[Sample], paint: &Effective, path: &str) -> Result<usize> {
    let pts = in_plane(samples);
    let mut sigmas: Vec<i64> = pts.iter().map(|p| p.0).filter(|&s| s < 90).collect();
    sigmas.sort();
    sigmas.dedup();
    if sigmas.is_empty() {
        return Err(Error::Unidentifiable { parameter: "polar plot".into(), reason: "no samples in the plane of incidence".into() });
    }
    if sigmas.len() > 6 {
        let step = sigmas.len() as f64 / 6.0;
        sigmas = (0..6).map(|k| sigmas[(k as f64 * step) as usize]).collect();
    }
    font()?;
    let (cols, rows) = (COLUMNS.min(sigmas.len()), sigmas.len().div_ceil(COLUMNS));
    let (w, h) = (PANEL * cols, PANEL_H * rows);
    let mut buf = vec![255u8; w * h * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w as u32, h as u32)).into_drawing_area();
        let panels = root.split_evenly((rows, cols));
        for (&sigma, area) in sigmas.iter().zip(panels.iter()) {
            panel(area, sigma, &pts, paint).map_err(|e| drawing(path)(e.to_string()))?;
        }
        root.present().map_err(|e| drawing(path)(e.to_string()))?;
    }
    let px: Vec<[u8; 3]> = buf.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    write_png(path, w, h, &px)?;
    Ok(sigmas.len())
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;
type DrawResult = std::result::Result<(), DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>>;

/// One panel: the rings, the light and mirror directions, the model's lines, the measured dots.
fn panel(area: &Area, sigma: i64, pts: &[(i64, f64, crate::rgb::Rgb)], paint: &Effective) -> DrawResult {
    let colours = [RGBColor(200, 30, 30), RGBColor(20, 150, 40), RGBColor(30, 60, 210)];
    let s = (sigma as f64).to_radians();
    let wi = [-s.sin(), 0.0, s.cos()];
    let model: Vec<(f64, crate::rgb::Rgb)> = (-178..=178)
        .map(|d| {
            let t = (d as f64 / 2.0).to_radians();
            (t, paint.eval(wi, [t.sin(), 0.0, t.cos()]))
        })
        .collect();
    let meas: Vec<&(i64, f64, crate::rgb::Rgb)> = pts.iter().filter(|p| p.0 == sigma).collect();
    let vals = model.iter().flat_map(|m| m.1 .0).chain(meas.iter().flat_map(|m| m.2 .0)).filter(|v| *v > 0.0);
    let (lo, hi) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    let (dlo, dhi) = (lo.max(hi * 1e-5).log10().floor(), hi.log10().ceil().max(lo.log10().floor() + 1.0));
    let radius = |v: f64| ((v.max(1e-300).log10() - dlo) / (dhi - dlo)).clamp(0.0, 1.0);
    let at = |t: f64, r: f64| (r * t.sin(), r * t.cos());
    let mut chart = ChartBuilder::on(area)
        .caption(format!("incidence σ = {sigma}°"), (FONT, 15))
        .margin(4)
        .build_cartesian_2d(-1.12f64..1.12f64, -0.04f64..1.08f64)?;
    let grey = RGBColor(205, 205, 205);
    let small = |c: RGBColor| (FONT, 11).into_font().color(&c);
    for d in 0..=((dhi - dlo) as i64) {
        let r = d as f64 / (dhi - dlo);
        chart.draw_series(LineSeries::new((-90..=90).map(|a| at((a as f64).to_radians(), r)), grey.stroke_width(1)))?;
        // The decade's label on the horizon, right of its ring (the innermost ones crowd: skipped).
        if r >= 0.15 {
            let label = Text::new(format!("10{}", superscript(dlo as i64 + d)), (r - 0.02, 0.08), small(RGBColor(120, 120, 120)));
            chart.draw_series(std::iter::once(label))?;
        }
    }
    if sigma == 0 {
        let legend = Text::new("BRDF (1/sr), log: lines model, dots measured", (-1.1, 1.06), small(RGBColor(90, 90, 90)));
        chart.draw_series(std::iter::once(legend))?;
    }
    let orange = RGBColor(240, 170, 40);
    chart.draw_series(LineSeries::new([at(0.0, 0.0), at(-s, 1.0)], orange.stroke_width(2)))?;
    chart.draw_series(DashedLineSeries::new([at(0.0, 0.0), at(s, 1.0)], 4, 4, orange.stroke_width(1)))?;
    for (c, colour) in colours.iter().enumerate() {
        chart.draw_series(LineSeries::new(model.iter().map(|m| at(m.0, radius(m.1[c]))), colour.stroke_width(2)))?;
        chart.draw_series(meas.iter().map(|m| Circle::new(at(m.1, radius(m.2[c])), 2, colour.mix(0.55).filled())))?;
    }
    Ok(())
}

/// The multi-angle readings as a plot: L* against the aspecular angle (a line through dots, each
/// dot in the reading's colour), the flop strip of those colours along the top, and the flop
/// index in the title; written to `path` (PNG, 480 × 300).
pub fn write_flop_png(r: &crate::instrument::Readings, path: &str) -> Result<()> {
    use crate::preview::tonemap::srgb_encode;
    font()?;
    let (w, h) = (480usize, 300usize);
    let mut buf = vec![255u8; w * h * 3];
    let colour = |a: &crate::instrument::AngleReading| {
        let c = a.reflectance.0.map(|v| (255.0 * srgb_encode(v.clamp(0.0, 1.0))).round() as u8);
        RGBColor(c[0], c[1], c[2])
    };
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w as u32, h as u32)).into_drawing_area();
        let err = |e: String| drawing(path)(e);
        let (x0, x1) = (-25.0f64, 120.0f64);
        let top = r.multi_angle.iter().map(|a| a.lab.l).fold(100.0f64, f64::max).ceil();
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!("L* against the aspecular angle ({}° illumination), flop index {:.1}", r.illumination_deg, r.flop_index),
                (FONT, 14),
            )
            .margin(10)
            .x_label_area_size(34)
            .y_label_area_size(40)
            .build_cartesian_2d(x0..x1, 0.0..top * 1.12)
            .map_err(|e| err(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc("aspecular angle (°)")
            .y_desc("L*")
            .label_style((FONT, 11))
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|e| err(e.to_string()))?;
        let pts: Vec<(f64, f64)> = r.multi_angle.iter().map(|a| (a.aspecular_deg, a.lab.l)).collect();
        chart.draw_series(LineSeries::new(pts.iter().copied(), RGBColor(90, 90, 90).stroke_width(2))).map_err(|e| err(e.to_string()))?;
        for a in &r.multi_angle {
            let (x, y, c) = (a.aspecular_deg, a.lab.l, colour(a));
            chart.draw_series(std::iter::once(Circle::new((x, y), 7, c.filled()))).map_err(|e| err(e.to_string()))?;
            chart
                .draw_series(std::iter::once(Circle::new((x, y), 7, RGBColor(60, 60, 60).stroke_width(1))))
                .map_err(|e| err(e.to_string()))?;
            // The strip: a swatch per angle along the top, its angle under it.
            let band = Rectangle::new([(x - 4.5, top * 1.04), (x + 4.5, top * 1.11)], c.filled());
            chart.draw_series(std::iter::once(band)).map_err(|e| err(e.to_string()))?;
        }
        root.present().map_err(|e| err(e.to_string()))?;
    }
    let px: Vec<[u8; 3]> = buf.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    write_png(path, w, h, &px)
}

/// An integer in Unicode superscript digits (the decades' labels: 10⁻³).
fn superscript(n: i64) -> String {
    n.to_string()
        .chars()
        .map(|c| match c {
            '-' => '⁻',
            '0' => '⁰',
            '1' => '¹',
            '2' => '²',
            '3' => '³',
            '4' => '⁴',
            '5' => '⁵',
            '6' => '⁶',
            '7' => '⁷',
            '8' => '⁸',
            _ => '⁹',
        })
        .collect()
}

/// Writes an 8-bit RGB PNG (the `png` crate, compressed), atomically.
pub fn write_png(path: &str, w: usize, h: usize, px: &[[u8; 3]]) -> Result<()> {
    let io = |e: png::EncodingError| Error::Io { path: path.to_string(), reason: format!("encoding PNG: {e}") };
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, w as u32, h as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(io)?;
        writer.write_image_data(px.as_flattened()).map_err(io)?;
    }
    crate::atomic::write_bytes(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decode(path: &str) -> (u32, u32, Vec<u8>) {
        let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
        let mut reader = dec.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        buf.truncate(info.buffer_size());
        (info.width, info.height, buf)
    }

    #[test]
    fn polar_plot_of_the_paper_grid() {
        let p = crate::synth::sample_paint();
        let m = crate::synth::paper_grid_measurement(&p, 0.01, 3);
        let dir = std::env::temp_dir().join(format!("flakelab_plot_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("polar.png").to_string_lossy().to_string();
        let panels = write_polar_png(&m.samples, &p, &path).unwrap();
        assert_eq!(panels, 6); // σ = 0, 10, 20, 30, 45, 60 (90 has no valid samples)
        let (w, h, px) = decode(&path);
        assert_eq!((w, h), (3 * PANEL as u32, 2 * PANEL_H as u32));
        // The model's red line and the captions' dark text are drawn; the PNG is compressed
        // (a plot is mostly white: far below the raw 3 bytes per pixel).
        let reds = px.chunks_exact(3).filter(|c| c[0] > 150 && c[1] < 80 && c[2] < 80).count();
        let dark = px.chunks_exact(3).filter(|c| c[0] < 90 && c[1] < 90 && c[2] < 90).count();
        assert!(reds > 2000 && dark > 500, "red pixels {reds}, dark pixels {dark}");
        let size = std::fs::metadata(&path).unwrap().len() as usize;
        assert!(size < px.len() / 4, "PNG of {size} bytes for {} raw", px.len());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn flop_plot_shows_each_reading_in_its_colour() {
        let p = crate::synth::sample_paint();
        let r = crate::instrument::readings(&p);
        let path = std::env::temp_dir().join(format!("flakelab_flop_{}.png", std::process::id())).to_string_lossy().to_string();
        write_flop_png(&r, &path).unwrap();
        let (w, h, px) = decode(&path);
        assert_eq!((w, h), (480, 300));
        // Each reading's sRGB colour is painted (its dot and its swatch: well over 100 pixels).
        for a in &r.multi_angle {
            let c = a.reflectance.0.map(|v| (255.0 * crate::preview::tonemap::srgb_encode(v.clamp(0.0, 1.0))).round() as u8);
            let n = px.chunks_exact(3).filter(|p| p[0] == c[0] && p[1] == c[1] && p[2] == c[2]).count();
            assert!(n > 100, "the reading at {}° (sRGB {c:?}) covers {n} pixels", a.aspecular_deg);
        }
        std::fs::remove_file(&path).ok();
    }

    #[test]
    fn a_png_round_trips_through_the_decoder() {
        let px: Vec<[u8; 3]> = (0..12u8).map(|k| [k, 255 - k, 7 * k]).collect();
        let path = std::env::temp_dir().join(format!("flakelab_png_{}.png", std::process::id())).to_string_lossy().to_string();
        write_png(&path, 4, 3, &px).unwrap();
        let (w, h, data) = decode(&path);
        assert_eq!((w, h), (4, 3));
        assert_eq!(data, px.as_flattened());
        std::fs::remove_file(&path).ok();
    }
}
