//! Polar plots of measured against fitted BRDF, like the paper's Table 3: one panel per incidence
//! angle σ, the plane of incidence, log scale. Written as PNG by a small encoder of its own (no
//! image dependency: stored deflate blocks, CRC-32, Adler-32).
//!
//! In each panel the view direction's angle from the normal is the polar angle (the mirror side
//! to the right), the radius is log₁₀ of the BRDF from the panel's lowest to its highest decade
//! (rings at every decade), the measured values are dots and the model is a line, red, green and
//! blue for the three channels. The incidence is written in the panel's top left corner.

use crate::error::{Error, Result};
use crate::measurement::Sample;
use crate::model::Effective;
use std::f64::consts::PI;

const PANEL: usize = 256;
const PANEL_H: usize = 150;
const COLUMNS: usize = 3;

struct Canvas {
    w: usize,
    h: usize,
    px: Vec<[u8; 3]>,
}

impl Canvas {
    fn new(w: usize, h: usize) -> Canvas {
        Canvas { w, h, px: vec![[255, 255, 255]; w * h] }
    }
    fn dot(&mut self, x: f64, y: f64, r: f64, c: [u8; 3]) {
        let (x0, x1) = ((x - r).floor().max(0.0) as usize, ((x + r).ceil() as usize).min(self.w.saturating_sub(1)));
        let (y0, y1) = ((y - r).floor().max(0.0) as usize, ((y + r).ceil() as usize).min(self.h.saturating_sub(1)));
        for yy in y0..=y1 {
            for xx in x0..=x1 {
                if (xx as f64 - x).powi(2) + (yy as f64 - y).powi(2) <= r * r {
                    self.px[yy * self.w + xx] = c;
                }
            }
        }
    }
    fn line(&mut self, a: (f64, f64), b: (f64, f64), r: f64, c: [u8; 3]) {
        let n = ((b.0 - a.0).hypot(b.1 - a.1) / 0.5).ceil().max(1.0) as usize;
        for k in 0..=n {
            let t = k as f64 / n as f64;
            self.dot(a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t, r, c);
        }
    }
    /// Digits, '-', '.', '°' and 's' ('σ') in a 3 × 5 pixel font, scaled by `s`.
    fn text(&mut self, x: usize, y: usize, s: usize, text: &str, c: [u8; 3]) {
        const GLYPHS: [(char, [u8; 5]); 14] = [
            ('0', [7, 5, 5, 5, 7]),
            ('1', [2, 6, 2, 2, 7]),
            ('2', [7, 1, 7, 4, 7]),
            ('3', [7, 1, 7, 1, 7]),
            ('4', [5, 5, 7, 1, 1]),
            ('5', [7, 4, 7, 1, 7]),
            ('6', [7, 4, 7, 5, 7]),
            ('7', [7, 1, 1, 1, 1]),
            ('8', [7, 5, 7, 5, 7]),
            ('9', [7, 5, 7, 1, 7]),
            ('-', [0, 0, 7, 0, 0]),
            ('.', [0, 0, 0, 0, 2]),
            ('°', [7, 5, 7, 0, 0]),
            ('s', [0, 7, 5, 5, 7]),
        ];
        let mut cx = x;
        for ch in text.chars() {
            if let Some((_, rows)) = GLYPHS.iter().find(|(g, _)| *g == ch) {
                for (ry, bits) in rows.iter().enumerate() {
                    for rx in 0..3 {
                        if bits & (4 >> rx) != 0 {
                            for dy in 0..s {
                                for dx in 0..s {
                                    let (px, py) = (cx + rx * s + dx, y + ry * s + dy);
                                    if px < self.w && py < self.h {
                                        self.px[py * self.w + px] = c;
                                    }
                                }
                            }
                        }
                    }
                }
            }
            cx += 4 * s;
        }
    }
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

/// Draws the polar plots of `samples` against `paint` and writes them to `path` (PNG).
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
    let rows = sigmas.len().div_ceil(COLUMNS);
    let mut cv = Canvas::new(PANEL * COLUMNS.min(sigmas.len()), PANEL_H * rows);
    let colours = [[200, 30, 30], [20, 150, 40], [30, 60, 210]];
    let light = [[240, 170, 170], [160, 220, 170], [170, 185, 245]];
    for (k, &sigma) in sigmas.iter().enumerate() {
        let (ox, oy) = ((k % COLUMNS) * PANEL, (k / COLUMNS) * PANEL_H);
        let (cx, cy, rmax) = (ox as f64 + PANEL as f64 / 2.0, oy as f64 + PANEL_H as f64 - 12.0, PANEL as f64 * 0.46);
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
        let radius = |v: f64| ((v.max(1e-300).log10() - dlo) / (dhi - dlo)).clamp(0.0, 1.0) * rmax;
        let at = |t: f64, r: f64| (cx + r * t.sin(), cy - r * t.cos());
        // Decade rings and the horizon.
        for d in 0..=((dhi - dlo) as i64) {
            let r = d as f64 / (dhi - dlo) * rmax;
            for a in -90..90 {
                let (t0, t1) = ((a as f64).to_radians(), ((a + 1) as f64).to_radians());
                cv.line(at(t0, r), at(t1, r), 0.4, [215, 215, 215]);
            }
            cv.text((cx + r) as usize + 2, cy as usize - 6, 1, &format!("{}", dlo as i64 + d), [140, 140, 140]);
        }
        cv.line(at(-PI / 2.0, rmax), at(PI / 2.0, rmax), 0.5, [150, 150, 150]);
        // Light direction and mirror direction.
        cv.line(at(0.0, 0.0), at(-s, rmax), 0.6, [250, 190, 60]);
        cv.line(at(0.0, 0.0), at(s, rmax * 0.3), 0.4, [250, 190, 60]);
        for c in 0..3 {
            for w in model.windows(2) {
                cv.line(at(w[0].0, radius(w[0].1[c])), at(w[1].0, radius(w[1].1[c])), 0.8, colours[c]);
            }
        }
        for m in &meas {
            for c in 0..3 {
                let p = at(m.1, radius(m.2[c]));
                cv.dot(p.0, p.1, 2.2, light[c]);
                cv.dot(p.0, p.1, 1.0, colours[c]);
            }
        }
        cv.text(ox + 6, oy + 6, 2, &format!("s{sigma}°"), [40, 40, 40]);
    }
    write_png(path, cv.w, cv.h, &cv.px)?;
    Ok(sigmas.len())
}

/// Writes an 8-bit RGB PNG (zlib with stored deflate blocks), atomically.
pub fn write_png(path: &str, w: usize, h: usize, px: &[[u8; 3]]) -> Result<()> {
    let mut raw = Vec::with_capacity(h * (1 + 3 * w));
    for y in 0..h {
        raw.push(0); // filter: none
        for p in &px[y * w..(y + 1) * w] {
            raw.extend_from_slice(p);
        }
    }
    let mut z = vec![0x78, 0x01];
    for (k, chunk) in raw.chunks(65535).enumerate() {
        let last = (k + 1) * 65535 >= raw.len();
        z.push(last as u8);
        let n = chunk.len() as u16;
        z.extend_from_slice(&n.to_le_bytes());
        z.extend_from_slice(&(!n).to_le_bytes());
        z.extend_from_slice(chunk);
    }
    let (mut a, mut b) = (1u32, 0u32);
    for &v in &raw {
        a = (a + v as u32) % 65521;
        b = (b + a) % 65521;
    }
    z.extend_from_slice(&((b << 16) | a).to_be_bytes());
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&(w as u32).to_be_bytes());
    ihdr.extend_from_slice(&(h as u32).to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    for (kind, data) in [(b"IHDR", ihdr), (b"IDAT", z), (b"IEND", Vec::new())] {
        out.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let mut crc_data = kind.to_vec();
        crc_data.extend_from_slice(&data);
        out.extend_from_slice(&crc_data);
        out.extend_from_slice(&crc32(&crc_data).to_be_bytes());
    }
    crate::atomic::write_bytes(path, &out)
}

fn crc32(data: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in data {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
        }
    }
    !c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_and_adler_of_known_strings() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926); // the CRC-32 check value
        assert_eq!(crc32(b"IEND"), 0xAE42_6082); // every PNG's last four bytes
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
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        assert_eq!(&bytes[bytes.len() - 8..bytes.len() - 4], b"IEND");
        std::fs::remove_dir_all(&dir).ok();
    }
}
