//! An environment map importance-sampled into a fixed set of distant lights: median cut
//! [Debevec2005] on the equirectangular image in Cycles' mapping, cut at the horizon first, then
//! each region's energy split at its median along its longer angular side until there are `k`
//! regions. Each region becomes a
//! light at its energy centroid carrying its irradiance ∫ L (ω·d) dω (normal incidence to the
//! centroid d, RGB) and its solid angle, so a uniform sky gives `k` lights of equal solid angle.

use crate::error::{Error, Result};
use crate::rgb::Rgb;
use std::f64::consts::PI;

/// The image's sizes against its buffer: sizes come from the caller, and w·h·channels is
/// checked, since a product that wraps could match.
fn check_image(rgb: &[f32], w: usize, h: usize, channels: usize) -> Result<()> {
    let floats = w.checked_mul(h).and_then(|n| n.checked_mul(channels));
    if w == 0 || h == 0 || !(channels == 3 || channels == 4) || floats != Some(rgb.len()) {
        return Err(Error::param("environment", rgb.len() as f64, format!("expected {w}×{h}×{channels} floats")));
    }
    Ok(())
}

/// A pixel's radiance, a negative channel read as 0. HDRIs carry small negative values from
/// filtering and lossy compression (7 of the 8 Blender bundles, down to −0.0022 in `forest.exr`),
/// which no light can have; Cycles' importance map ignores them likewise. Not finite is refused
/// by the callers.
pub fn radiance(p: &[f32]) -> [f64; 3] {
    [p[0].max(0.0) as f64, p[1].max(0.0) as f64, p[2].max(0.0) as f64]
}

/// The irradiance an equirectangular environment (bottom row first) gives a surface facing up,
/// as luminance (Rec.709, `rgb::LUMA`): ∫ L cos θ dω over the upper half, pixel by pixel (the
/// bottom row looks straight down, the top row straight up; dω = (2π/w)(π/h) cos el).
pub fn upward_irradiance(rgb: &[f32], w: usize, h: usize, channels: usize) -> Result<f64> {
    check_image(rgb, w, h, channels)?;
    let mut total = 0.0;
    for y in 0..h {
        let el = PI * ((y as f64 + 0.5) / h as f64 - 0.5);
        let weight = el.sin().max(0.0) * el.cos() * (2.0 * PI / w as f64) * (PI / h as f64);
        if weight == 0.0 {
            continue;
        }
        let row: f64 = (0..w).map(|x| Rgb(radiance(&rgb[(y * w + x) * channels..])).luminance()).sum();
        total += row * weight;
    }
    Ok(total)
}

/// One distant light of the environment.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EnvLight {
    /// Unit vector towards the light (world, z up).
    pub direction: [f64; 3],
    /// ∫ L (ω·d) dω over the region (RGB), d the light's direction: the irradiance it gives a
    /// surface facing it.
    pub irradiance: [f64; 3],
    /// The region's solid angle (sr).
    pub solid_angle: f64,
}

/// Direction of pixel (x + 0.5, y + 0.5) of a `w × h` equirectangular image stored bottom row
/// first (Blender's `Image.pixels`): Cycles' mapping u = (π − φ)/2π, v = 1/2 + elevation/π.
pub fn equirect_direction(x: f64, y: f64, w: usize, h: usize) -> [f64; 3] {
    let phi = PI - 2.0 * PI * (x / w as f64);
    let el = PI * (y / h as f64 - 0.5);
    [el.cos() * phi.cos(), el.cos() * phi.sin(), el.sin()]
}

/// The inverse of [`equirect_direction`], bilinear: the value along unit direction `d` of a
/// `w × h` image stored bottom row first, `at(x, y)` a texel (x wraps around, y is clamped).
pub fn equirect_bilinear(d: [f64; 3], w: usize, h: usize, at: impl Fn(usize, usize) -> [f64; 3]) -> [f64; 3] {
    let phi = d[1].atan2(d[0]);
    let el = d[2].clamp(-1.0, 1.0).asin();
    let x = (PI - phi) / (2.0 * PI) * w as f64 - 0.5;
    let y = (el / PI + 0.5) * h as f64 - 0.5;
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let texel = |xi: f64, yi: f64| at((xi as i64).rem_euclid(w as i64) as usize, (yi.max(0.0) as usize).min(h - 1));
    let mix = |a: [f64; 3], b: [f64; 3], t: f64| std::array::from_fn(|i| a[i] * (1.0 - t) + b[i] * t);
    mix(mix(texel(x0, y0), texel(x0 + 1.0, y0), fx), mix(texel(x0, y0 + 1.0), texel(x0 + 1.0, y0 + 1.0), fx), fy)
}

/// `rgb`: `w·h·channels` floats (channels 3 or 4), bottom row first.
pub fn median_cut(rgb: &[f32], w: usize, h: usize, channels: usize, k: usize) -> Result<Vec<EnvLight>> {
    check_image(rgb, w, h, channels)?;
    if k == 0 || k > 1024 {
        return Err(Error::param("directions", k as f64, "must lie in [1, 1024]"));
    }
    // Per pixel: radiance × solid angle (dω = (2π/w)(π/h) cos el).
    let d_omega = |y: usize| (2.0 * PI / w as f64) * (PI / h as f64) * (PI * ((y as f64 + 0.5) / h as f64 - 0.5)).cos();
    let mut energy = vec![[0.0f64; 3]; w * h];
    let mut lum = vec![0.0f64; w * h];
    for y in 0..h {
        let dw = d_omega(y);
        for x in 0..w {
            let i = y * w + x;
            let px = &rgb[i * channels..i * channels + 3];
            if let Some(v) = px.iter().find(|v| !v.is_finite()) {
                return Err(Error::param("environment", *v as f64, format!("pixel ({x}, {y}) is not finite")));
            }
            let l = radiance(px);
            energy[i] = [l[0] * dw, l[1] * dw, l[2] * dw];
            lum[i] = Rgb(energy[i]).luminance() + 1e-300 * dw;
        }
    }
    // Regions [x0, x1) × [y0, y1), split the most energetic first (ties: the first).
    let sum = |r: &(usize, usize, usize, usize)| -> f64 {
        (r.2..r.3).flat_map(|y| (r.0..r.1).map(move |x| (x, y))).map(|(x, y)| lum[y * w + x]).sum()
    };
    // The two hemispheres first: a region across the horizon, lit as a cap about its centroid,
    // put the light of its upper part below the horizon and the lower part's above it — under a
    // floor at the horizon (the default scene's) that dimmed a tilted surface by up to a quarter
    // of what the world gives it (the studio HDRI, regions of 1–2 sr).
    let mut regions = if k >= 2 && h >= 2 { vec![(0usize, w, 0usize, h / 2), (0, w, h / 2, h)] } else { vec![(0usize, w, 0usize, h)] };
    while regions.len() < k {
        let (idx, _) = regions
            .iter()
            .enumerate()
            .filter(|(_, r)| r.1 - r.0 > 1 || r.3 - r.2 > 1)
            .map(|(i, r)| (i, sum(r)))
            .fold((usize::MAX, -1.0), |a, b| if b.1 > a.1 { b } else { a });
        if idx == usize::MAX {
            break; // every region is one pixel
        }
        let r = regions.remove(idx);
        // Longer side in angle: width scaled by cos of the region's middle elevation.
        let mid_el = PI * (0.5 * (r.2 + r.3) as f64 / h as f64 - 0.5);
        let wide = (r.1 - r.0) as f64 * (2.0 / w as f64) * mid_el.cos() >= (r.3 - r.2) as f64 / h as f64 && r.1 - r.0 > 1 || r.3 - r.2 == 1;
        let total = sum(&r);
        let (a, b) = if wide {
            let cut = median_cut_at(r.0, r.1, total, |x| (r.2..r.3).map(|y| lum[y * w + x]).sum::<f64>());
            ((r.0, cut, r.2, r.3), (cut, r.1, r.2, r.3))
        } else {
            let cut = median_cut_at(r.2, r.3, total, |y| (r.0..r.1).map(|x| lum[y * w + x]).sum::<f64>());
            ((r.0, r.1, r.2, cut), (r.0, r.1, cut, r.3))
        };
        regions.insert(idx, b);
        regions.insert(idx, a);
    }
    Ok(regions
        .iter()
        .map(|r| {
            // c: the luminance's ∫ L ω dω (its direction the centroid); m[j]: channel j's.
            let (mut omega, mut c, mut m) = (0.0, [0.0; 3], [[0.0; 3]; 3]);
            for y in r.2..r.3 {
                for x in r.0..r.1 {
                    let i = y * w + x;
                    let d = equirect_direction(x as f64 + 0.5, y as f64 + 0.5, w, h);
                    for j in 0..3 {
                        c[j] += d[j] * lum[i];
                        for (mj, e) in m[j].iter_mut().zip(d) {
                            *mj += energy[i][j] * e;
                        }
                    }
                    omega += d_omega(y);
                }
            }
            let n = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
            let direction =
                if n > 0.0 { c.map(|v| v / n) } else { equirect_direction(0.5 * (r.0 + r.1) as f64, 0.5 * (r.2 + r.3) as f64, w, h) };
            // The irradiance at normal incidence to the centroid, ∫ L (ω·d) dω = m·d: a surface
            // whose horizon the region lies above gets ∫ L (ω·n) dω = m·n, that × cos θ for the
            // luminance exactly, as from a sun of that strength (∫ L dω, used before, lit a floor
            // under a uniform world 10 % brighter than Cycles, which samples the world itself,
            // with 16 regions).
            let irradiance = m.map(|mj| (mj[0] * direction[0] + mj[1] * direction[1] + mj[2] * direction[2]).max(0.0));
            EnvLight { direction, irradiance, solid_angle: omega }
        })
        .collect())
}

/// The cut in (lo, hi) whose energy on the low side is nearest half of `total`.
fn median_cut_at(lo: usize, hi: usize, total: f64, slice: impl Fn(usize) -> f64) -> usize {
    let mut acc = 0.0;
    for i in lo..hi - 1 {
        let next = acc + slice(i);
        if next >= 0.5 * total {
            // Before or after slice i, whichever is nearer the median (never an empty side).
            return if next - 0.5 * total <= 0.5 * total - acc || i == lo { i + 1 } else { i };
        }
        acc = next;
    }
    hi - 1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_uniform_sky_gives_pi_times_its_radiance_upwards() {
        let (w, h, l) = (64, 32, 0.4f32);
        let rgb = vec![l; w * h * 3];
        let e = upward_irradiance(&rgb, w, h, 3).unwrap();
        assert!((e - PI * l as f64).abs() < 2e-3 * PI, "{e}");
        assert!(upward_irradiance(&rgb[1..], w, h, 3).is_err());
    }

    #[test]
    fn a_negative_pixel_is_no_light_and_a_nan_is_refused_by_name() {
        // Blender's own studio.exr has three pixels just below 0 (−6.6e-7): read as 0, as a
        // light cannot be negative; a NaN names its pixel.
        let (w, h) = (32, 16);
        let mut px = vec![0.25f32; w * h * 3];
        let mut zero = px.clone();
        px[(5 * w + 7) * 3 + 1] = -1e-6;
        zero[(5 * w + 7) * 3 + 1] = 0.0;
        assert_eq!(median_cut(&px, w, h, 3, 8).unwrap(), median_cut(&zero, w, h, 3, 8).unwrap());
        assert_eq!(upward_irradiance(&px, w, h, 3).unwrap(), upward_irradiance(&zero, w, h, 3).unwrap());
        px[(3 * w + 2) * 3] = f32::NAN;
        let e = median_cut(&px, w, h, 3, 8).unwrap_err().to_string();
        assert!(e.contains("pixel (2, 3) is not finite"), "{e}");
    }

    #[test]
    fn sizes_whose_product_overflows_are_refused() {
        // Found by the fuzzer (rust/fuzz/seeds/envmap): w·h·channels overflowed (a panic in a
        // checked build; wrapped, 2⁶² × 4 × 4 matched 4 floats, then indexing panicked).
        let px = [1.0f32; 4];
        for (w, h) in [(1usize << 62, 4usize), (usize::MAX, usize::MAX), (4, 1 << 62)] {
            let e = median_cut(&px, w, h, 4, 1).unwrap_err().to_string();
            assert!(e.contains(&format!("expected {w}×{h}×4 floats")), "{e}");
        }
    }

    #[test]
    fn uniform_sky_splits_into_equal_solid_angles_whose_sum_is_the_sphere() {
        let (w, h) = (256, 128);
        let px = vec![0.5f32; w * h * 3];
        let lights = median_cut(&px, w, h, 3, 16).unwrap();
        assert_eq!(lights.len(), 16);
        let total: f64 = lights.iter().map(|l| l.solid_angle).sum();
        assert!((total - 4.0 * PI).abs() < 1e-3, "{total}"); // the midpoint rule on 128 rows
        for l in &lights {
            // Cuts fall between pixels: equal to a few per cent.
            assert!((l.solid_angle - 4.0 * PI / 16.0).abs() < 0.05 * 4.0 * PI / 16.0, "{}", l.solid_angle);
            // ∫ L (ω·d) dω of a region of a few tenths of a steradian: a few per cent under ∫ L dω.
            assert!(l.irradiance[0] < 0.5 * l.solid_angle && l.irradiance[0] > 0.85 * 0.5 * l.solid_angle, "{l:?}");
        }
        // The lights as suns light a floor as the sky does, π L (the pixel-by-pixel integral;
        // no region straddles the horizon), where ∫ L dω per light lit it 10 % brighter.
        let floor: f64 = lights.iter().map(|l| l.irradiance[0] * l.direction[2].max(0.0)).sum();
        let sky = upward_irradiance(&px, w, h, 3).unwrap();
        assert!((floor - sky).abs() < 1e-4 * sky, "the suns {floor}, the sky {sky}");
        // The energy centroids of a uniform sky are spread over both hemispheres evenly.
        let mean_z: f64 = lights.iter().map(|l| l.direction[2]).sum::<f64>() / 16.0;
        assert!(mean_z.abs() < 0.05, "{mean_z}");
    }

    #[test]
    fn a_bright_spot_gets_its_own_light_in_its_direction() {
        let (w, h) = (128, 64);
        let mut px = vec![0.01f32; w * h * 4];
        let (sx, sy) = (40usize, 48usize); // a sun 45° up
        for y in sy - 1..=sy {
            for x in sx - 1..=sx {
                px[(y * w + x) * 4] = 1000.0;
                px[(y * w + x) * 4 + 1] = 1000.0;
                px[(y * w + x) * 4 + 2] = 1000.0;
            }
        }
        let lights = median_cut(&px, w, h, 4, 16).unwrap();
        let sun = equirect_direction(sx as f64, sy as f64, w, h);
        let best = lights.iter().max_by(|a, b| a.irradiance[0].total_cmp(&b.irradiance[0])).unwrap();
        let cos = best.direction.iter().zip(sun).map(|(a, b)| a * b).sum::<f64>();
        assert!(cos > 0.995, "brightest light {:?} vs sun {sun:?}", best.direction);
        assert!(best.solid_angle < 0.05, "the sun's region stays small: {}", best.solid_angle);
    }

    #[test]
    fn cycles_mapping_centre_of_image_looks_along_minus_x() {
        // u = 0.5 (image centre) is φ = 0 in Cycles' equirect: direction +x? u = (π − φ)/2π → φ = 0.
        let d = equirect_direction(0.5, 0.5, 1, 1);
        assert!((d[0] - 1.0).abs() < 1e-12 && d[2].abs() < 1e-12);
        let up = equirect_direction(0.5, 1.0, 1, 1);
        assert!((up[2] - 1.0).abs() < 1e-12);
    }
}
