//! The MERL isotropic BRDF table [Matusik2003]: a header of three little-endian i32 (90, 90,
//! 180), then 3·90·90·180 little-endian f64, red table first, then green, then blue. Values are
//! scaled by 1/1500, 1.15/1500, 1.66/1500 per channel; negative entries mark cells that were not
//! measured. Index = φd + 180 (θd + 90 θh), with θh stored as √(θh/(π/2))·90 (denser near the
//! specular peak), θd as θd/(π/2)·90 and φd as φd/π·180 (φd in [0, π) by reciprocity).

use super::*;

pub const RES_TH: usize = 90;
pub const RES_TD: usize = 90;
pub const RES_PD: usize = 180;
pub const N: usize = RES_TH * RES_TD * RES_PD;
pub const HEADER_BYTES: usize = 12;
pub const FILE_BYTES: usize = HEADER_BYTES + 3 * N * 8;
pub const SCALE: [f64; 3] = [1.0 / 1500.0, 1.15 / 1500.0, 1.66 / 1500.0];
/// Default subsampling for the fit: every θh, every 3rd θd and every 6th φd → ≈ 63 k of ≈ 556 k valid cells.
pub const DEFAULT_STRIDE: usize = 3;

pub fn looks_like_merl(bytes: &[u8]) -> bool {
    bytes.len() >= HEADER_BYTES && dims(bytes) == [90, 90, 180]
}

/// The error for a binary header (a NUL byte in it: no CSV has one) that reads as three
/// positive dimensions other than 90 90 180: a MERL-like table of another size, named with
/// the dimensions it claims, whatever size they add up to (nothing is allocated for them).
pub fn wrong_header(head: &[u8], name: &str) -> Option<Error> {
    if head.len() < HEADER_BYTES || !head[..HEADER_BYTES].contains(&0) {
        return None;
    }
    let d = dims(head);
    if d == [90, 90, 180] || d.iter().any(|&x| x <= 0) {
        return None;
    }
    Some(header_error(d, name))
}

fn header_error(d: [i32; 3], name: &str) -> Error {
    // i128: exact for any three i32 (a negative dimension gives a negative count, said as is).
    let cells = d.iter().map(|&x| x as i128).product::<i128>();
    Error::parse(
        name,
        Location::Byte(0),
        format!(
            "MERL header says {} × {} × {} bins ({cells} cells); a MERL table has {RES_TH} × {RES_TD} × {RES_PD} (and a binary file is no CSV)",
            d[0], d[1], d[2]
        ),
    )
}

/// A file with the MERL header must be exactly FILE_BYTES long.
pub fn check_len(len: u64, name: &str) -> Result<()> {
    if len != FILE_BYTES as u64 {
        let what = if len < FILE_BYTES as u64 { "truncated" } else { "has trailing bytes" };
        return Err(Error::parse(
            name,
            Location::Byte(len.min(FILE_BYTES as u64)),
            format!("MERL table {what}: {len} bytes, expected {FILE_BYTES}"),
        ));
    }
    Ok(())
}

fn dims(b: &[u8]) -> [i32; 3] {
    let r = |o: usize| i32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
    [r(0), r(4), r(8)]
}

/// The angles (radians) a cell stands for: the lower edge of its index interval, which is
/// where the lookup's floor() puts the measured sample (θh index 0 is the specular peak).
pub fn cell_angles(i_th: usize, i_td: usize, i_pd: usize) -> (f64, f64, f64) {
    let t = i_th as f64 / RES_TH as f64;
    (t * t * FRAC_PI_2, i_td as f64 / RES_TD as f64 * FRAC_PI_2, i_pd as f64 / RES_PD as f64 * PI)
}

pub struct MerlTable {
    /// BRDF in 1/sr, channel-major (already scaled); negative = not measured.
    pub values: Vec<f64>,
}

impl MerlTable {
    pub fn from_bytes(b: &[u8], name: &str) -> Result<MerlTable> {
        if b.len() < HEADER_BYTES {
            return Err(Error::parse(
                name,
                Location::Byte(0),
                format!("not a MERL table: {} bytes, shorter than its {HEADER_BYTES}-byte header", b.len()),
            ));
        }
        if dims(b) != [90, 90, 180] {
            return Err(header_error(dims(b), name));
        }
        check_len(b.len() as u64, name)?;
        let mut values = Vec::with_capacity(3 * N);
        for (k, chunk) in b[HEADER_BYTES..].chunks_exact(8).enumerate() {
            let v = f64::from_le_bytes(chunk.try_into().unwrap_or([0; 8]));
            if !v.is_finite() {
                return Err(Error::parse(name, Location::Byte((HEADER_BYTES + 8 * k) as u64), format!("value {v} is not finite")));
            }
            values.push(if v < 0.0 { -1.0 } else { v * SCALE[k / N] });
        }
        Ok(MerlTable { values })
    }

    /// The valid cells with θd and φd indices divisible by `stride` and 2·`stride`
    /// (φd is twice as dense in the table), all θh.
    pub fn to_measurement(&self, stride: usize) -> Measurement {
        let stride = stride.max(1);
        let mut samples = Vec::new();
        let mut total_valid = 0usize;
        for i_th in 0..RES_TH {
            for i_td in 0..RES_TD {
                for i_pd in 0..RES_PD {
                    let idx = i_pd + RES_PD * (i_td + RES_TD * i_th);
                    let v = Rgb([self.values[idx], self.values[idx + N], self.values[idx + 2 * N]]);
                    if v.min_component() < 0.0 {
                        continue;
                    }
                    let (th, td, pd) = cell_angles(i_th, i_td, i_pd);
                    let (wi, wo) = half_diff(th, td, pd);
                    if wi[2] <= HORIZON_EPS || wo[2] <= HORIZON_EPS {
                        continue;
                    }
                    total_valid += 1;
                    if i_td % stride != 0 || i_pd % (2 * stride) != 0 {
                        continue;
                    }
                    let coords = [th.to_degrees(), td.to_degrees(), pd.to_degrees(), 0.0];
                    samples.push(Sample { wi, wo, value: v, coords, origin: idx });
                }
            }
        }
        Measurement { kind: GeometryKind::HalfDiff, samples, source: String::new(), sha256: String::new(), dropped_invalid: 0, total_valid }
    }
}

/// Writes a MERL table whose cells hold `brdf(wi, wo)` (cells below the horizon hold −1).
pub fn write(path: &str, brdf: impl Fn([f64; 3], [f64; 3]) -> Rgb) -> Result<()> {
    let mut out = Vec::with_capacity(FILE_BYTES);
    for d in [90i32, 90, 180] {
        out.extend_from_slice(&d.to_le_bytes());
    }
    let mut table = vec![-1.0f64; 3 * N];
    for i_th in 0..RES_TH {
        for i_td in 0..RES_TD {
            for i_pd in 0..RES_PD {
                let (th, td, pd) = cell_angles(i_th, i_td, i_pd);
                let (wi, wo) = half_diff(th, td, pd);
                if wi[2] <= HORIZON_EPS || wo[2] <= HORIZON_EPS {
                    continue;
                }
                let v = brdf(wi, wo);
                let idx = i_pd + RES_PD * (i_td + RES_TD * i_th);
                for c in 0..3 {
                    table[idx + c * N] = v[c] / SCALE[c];
                }
            }
        }
    }
    for v in table {
        out.extend_from_slice(&v.to_le_bytes());
    }
    crate::atomic::write_bytes(path, &out)
}
