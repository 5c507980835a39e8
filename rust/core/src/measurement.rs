//! Measured BRDFs: the CSV formats of DESIGN.md Sect. 8 and the MERL isotropic binary table.
//! Every problem is reported with the file, the line (or byte offset) and the reason; nothing is
//! silently dropped unless the caller asked for invalid geometry to be dropped.

use crate::error::{excerpt, Error, Location, Result};
use crate::geometry::{half_diff, specular_centred, spherical, HORIZON_EPS};
use crate::rgb::Rgb;
use sha2::{Digest, Sha256};
use std::collections::HashMap;
use std::f64::consts::{FRAC_PI_2, PI};
use std::io::Write;

/// Which coordinates a measurement's rows are written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GeometryKind {
    /// `sigma_deg,theta_deg,phi_deg` (specular-centred, [Ershov2004] Fig. 3).
    SpecularCentred,
    /// `theta_i_deg,phi_i_deg,theta_o_deg,phi_o_deg`.
    Spherical,
    /// `theta_h_deg,theta_d_deg,phi_d_deg` (Rusinkiewicz half/difference; MERL tables).
    HalfDiff,
}

impl GeometryKind {
    pub fn columns(self) -> &'static [&'static str] {
        match self {
            GeometryKind::SpecularCentred => &["sigma_deg", "theta_deg", "phi_deg"],
            GeometryKind::Spherical => &["theta_i_deg", "phi_i_deg", "theta_o_deg", "phi_o_deg"],
            GeometryKind::HalfDiff => &["theta_h_deg", "theta_d_deg", "phi_d_deg"],
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            GeometryKind::SpecularCentred => "specular-centred",
            GeometryKind::Spherical => "spherical",
            GeometryKind::HalfDiff => "half-difference",
        }
    }
}

/// One measured value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub wi: [f64; 3],
    pub wo: [f64; 3],
    /// BRDF in 1/sr, linear RGB.
    pub value: Rgb,
    /// The geometry columns as read (degrees; unused trailing entries are 0).
    pub coords: [f64; 4],
    /// 1-based line in a CSV file, or the table index in a MERL file.
    pub origin: usize,
}

impl Sample {
    /// Polar angle of the incidence direction, degrees (the grouping key of per-geometry errors).
    pub fn incidence_deg(&self) -> f64 {
        self.wi[2].clamp(-1.0, 1.0).acos().to_degrees()
    }
}

#[derive(Debug, Clone)]
pub struct Measurement {
    pub kind: GeometryKind,
    pub samples: Vec<Sample>,
    /// The file it came from (as given), and the SHA-256 of its bytes.
    pub source: String,
    pub sha256: String,
    /// Rows dropped because their geometry was invalid (only with `drop_invalid`).
    pub dropped_invalid: usize,
    /// Valid samples in the whole input before any subsampling (MERL).
    pub total_valid: usize,
}

#[derive(Debug, Clone, Copy, Default)]
pub struct ReadOptions {
    /// Drop rows whose geometry is invalid (below the horizon) instead of rejecting the file.
    pub drop_invalid: bool,
    /// MERL only: keep every `merl_stride`-th θd and φd index (all θh); 0 picks the default.
    pub merl_stride: usize,
}

/// Reads a measurement file: a MERL binary table (recognised by its header) or a CSV. A binary
/// file is judged by its header and length before it is read: a MERL header of other dimensions
/// is reported as such, and a MERL table of the wrong length, however large, is never loaded.
pub fn read_measurement(path: &str, opts: ReadOptions) -> Result<Measurement> {
    let (len, head) = peek(path)?;
    if let Some(err) = merl::wrong_header(&head, path) {
        return Err(err);
    }
    if merl::looks_like_merl(&head) {
        merl::check_len(len, path)?;
    }
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
    if merl::looks_like_merl(&bytes) {
        let table = merl::MerlTable::from_bytes(&bytes, path)?;
        let sha = sha256_hex(&bytes);
        drop(bytes);
        let stride = if opts.merl_stride == 0 { merl::DEFAULT_STRIDE } else { opts.merl_stride };
        let mut m = table.to_measurement(stride);
        m.source = path.to_string();
        m.sha256 = sha;
        return Ok(m);
    }
    let text = match std::str::from_utf8(&bytes) {
        Ok(t) if !t.contains('\0') => t,
        Ok(t) => {
            let at = t.find('\0').unwrap_or(0) as u64;
            return Err(Error::parse(path, Location::Byte(at), "not a text file (NUL byte); expected a CSV or a MERL .binary table"));
        }
        Err(e) => {
            return Err(Error::parse(
                path,
                Location::Byte(e.valid_up_to() as u64),
                "not a text file (invalid UTF-8); expected a CSV or a MERL .binary table",
            ))
        }
    };
    let mut m = parse_csv(text, path, opts)?;
    m.sha256 = sha256_hex(&bytes);
    Ok(m)
}

/// The file's length and its first (up to) `merl::HEADER_BYTES` bytes.
fn peek(path: &str) -> Result<(u64, Vec<u8>)> {
    use std::io::Read;
    let f = std::fs::File::open(path).map_err(|e| Error::io(path, &e))?;
    let len = f.metadata().map_err(|e| Error::io(path, &e))?.len();
    let mut head = Vec::with_capacity(merl::HEADER_BYTES);
    f.take(merl::HEADER_BYTES as u64).read_to_end(&mut head).map_err(|e| Error::io(path, &e))?;
    Ok((len, head))
}

/// Samples from directions and values given in memory, validated like a file's rows (the
/// "line" of an error is the 1-based index).
pub fn samples_from_directions(wi: &[[f64; 3]], wo: &[[f64; 3]], values: &[[f64; 3]]) -> Result<Vec<Sample>> {
    let name = "in-memory samples";
    let mut out = Vec::with_capacity(wi.len());
    for (k, ((a, b), v)) in wi.iter().zip(wo).zip(values).enumerate() {
        let at = Location::Line(k + 1);
        if a.iter().chain(b).chain(v).any(|x| !x.is_finite()) {
            return Err(Error::parse(name, at, "not a finite number"));
        }
        if v.iter().any(|&x| x < 0.0) {
            return Err(Error::parse(name, at, "negative BRDF value"));
        }
        let unit = |d: &[f64; 3]| ((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) - 1.0).abs() < 1e-6;
        if !unit(a) || !unit(b) {
            return Err(Error::parse(name, at, "directions must be unit vectors"));
        }
        if a[2] <= HORIZON_EPS || b[2] <= HORIZON_EPS {
            return Err(Error::parse(name, at, "a direction is at or below the horizon"));
        }
        out.push(Sample { wi: *a, wo: *b, value: Rgb(*v), coords: [0.0; 4], origin: k + 1 });
    }
    Ok(out)
}

pub fn sha256_hex(bytes: &[u8]) -> String {
    let d = Sha256::digest(bytes);
    d.iter().map(|b| format!("{b:02x}")).collect()
}

/// Parses the CSV formats of DESIGN.md Sect. 8. `name` is used in error messages.
pub fn parse_csv(text: &str, name: &str, opts: ReadOptions) -> Result<Measurement> {
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim()));
    let (header_line, header) = loop {
        match lines.next() {
            None => return Err(Error::parse(name, Location::File, "empty file: no header line")),
            Some((_, l)) if l.is_empty() || l.starts_with('#') => continue,
            Some(h) => break h,
        }
    };
    let cols: Vec<String> = header.split(',').map(|c| c.trim().to_ascii_lowercase()).collect();
    let (kind, index) = match_header(&cols, name, header_line)?;
    let ncols = cols.len();
    let ngeo = kind.columns().len();
    let mut samples = Vec::new();
    let mut dropped = 0usize;
    let mut seen: HashMap<[i64; 6], usize> = HashMap::new();
    let mut vals = [0.0f64; 7];
    for (ln, line) in lines {
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != ncols {
            return Err(Error::parse(name, Location::Line(ln), format!("expected {ncols} values, found {}", fields.len())));
        }
        for (k, &col) in index.iter().enumerate() {
            let s = fields[col];
            let v: f64 = s.parse().map_err(|_| {
                Error::parse(name, Location::Line(ln), format!("column {}: not a number: '{}'", cols[col], excerpt(s)))
            })?;
            if !v.is_finite() {
                return Err(Error::parse(name, Location::Line(ln), format!("column {}: value is {}, not a finite number", cols[col], excerpt(s))));
            }
            vals[k] = v;
        }
        let value = Rgb([vals[ngeo], vals[ngeo + 1], vals[ngeo + 2]]);
        for (c, ch) in ["r", "g", "b"].iter().enumerate() {
            if value[c] < 0.0 {
                return Err(Error::parse(name, Location::Line(ln), format!("column {ch}: negative BRDF value {}", value[c])));
            }
        }
        let mut coords = [0.0; 4];
        coords[..ngeo].copy_from_slice(&vals[..ngeo]);
        check_angles(kind, &coords, name, ln)?;
        let (wi, wo) = directions(kind, &coords);
        if wi[2] <= HORIZON_EPS || wo[2] <= HORIZON_EPS {
            if opts.drop_invalid {
                dropped += 1;
                continue;
            }
            let which = if wi[2] <= HORIZON_EPS { "the light direction" } else { "the view direction" };
            return Err(Error::parse(
                name,
                Location::Line(ln),
                format!("{which} is at or below the horizon (use --drop-invalid to skip such rows of a full device grid)"),
            ));
        }
        let key = direction_key(wi, wo);
        if let Some(&j) = seen.get(&key) {
            let prev: &Sample = &samples[j];
            if conflicting(prev.value, value) {
                return Err(Error::parse(
                    name,
                    Location::Line(ln),
                    format!("repeats the geometry of line {} with a conflicting value ({:?} vs {:?})", prev.origin, value.0, prev.value.0),
                ));
            }
        } else {
            seen.insert(key, samples.len());
        }
        samples.push(Sample { wi, wo, value, coords, origin: ln });
    }
    if samples.is_empty() {
        let why = if dropped > 0 { format!("no valid data rows ({dropped} dropped below the horizon)") } else { "no data rows after the header".to_string() };
        return Err(Error::parse(name, Location::File, why));
    }
    let total_valid = samples.len();
    Ok(Measurement { kind, samples, source: name.to_string(), sha256: String::new(), dropped_invalid: dropped, total_valid })
}

fn match_header(cols: &[String], name: &str, line: usize) -> Result<(GeometryKind, Vec<usize>)> {
    let kinds = [GeometryKind::SpecularCentred, GeometryKind::Spherical, GeometryKind::HalfDiff];
    let want = |k: GeometryKind| k.columns().iter().copied().chain(["r", "g", "b"]).collect::<Vec<_>>();
    let mut seen = std::collections::HashSet::new();
    for c in cols {
        if !seen.insert(c) {
            return Err(Error::parse(name, Location::Line(line), format!("column '{}' appears twice in the header", excerpt(c))));
        }
    }
    // The geometry is named by its first angle column.
    for k in kinds {
        let w = want(k);
        if !cols.iter().any(|c| c == w[0]) {
            continue;
        }
        if let Some(missing) = w.iter().find(|c| !cols.iter().any(|x| x == *c)) {
            return Err(Error::parse(name, Location::Line(line), format!("missing column '{missing}' for the {} geometry ({})", k.name(), w.join(","))));
        }
        if let Some(extra) = cols.iter().find(|c| !w.contains(&c.as_str())) {
            return Err(Error::parse(name, Location::Line(line), format!("unknown column '{}' (expected {})", excerpt(extra), w.join(","))));
        }
        let index = w.iter().map(|c| cols.iter().position(|x| x == c).unwrap_or(0)).collect();
        return Ok((k, index));
    }
    Err(Error::parse(
        name,
        Location::Line(line),
        format!(
            "unknown header '{}': expected sigma_deg,theta_deg,phi_deg,r,g,b or theta_i_deg,phi_i_deg,theta_o_deg,phi_o_deg,r,g,b",
            excerpt(&cols.join(","))
        ),
    ))
}

fn check_angles(kind: GeometryKind, c: &[f64; 4], name: &str, ln: usize) -> Result<()> {
    let bad = |col: &str, v: f64, range: &str| Err(Error::parse(name, Location::Line(ln), format!("{col} = {v} is outside {range}")));
    match kind {
        GeometryKind::SpecularCentred => {
            if !(0.0..=90.0).contains(&c[0]) {
                return bad("sigma_deg", c[0], "[0, 90]");
            }
            if !(0.0..=180.0).contains(&c[1]) {
                return bad("theta_deg", c[1], "[0, 180]");
            }
            if !(-360.0..=360.0).contains(&c[2]) {
                return bad("phi_deg", c[2], "[-360, 360]");
            }
        }
        GeometryKind::Spherical => {
            for (k, col) in [(0, "theta_i_deg"), (2, "theta_o_deg")] {
                if !(0.0..=90.0).contains(&c[k]) {
                    return bad(col, c[k], "[0, 90]");
                }
            }
            for (k, col) in [(1, "phi_i_deg"), (3, "phi_o_deg")] {
                if !(-360.0..=360.0).contains(&c[k]) {
                    return bad(col, c[k], "[-360, 360]");
                }
            }
        }
        GeometryKind::HalfDiff => {
            for (k, col, hi) in [(0, "theta_h_deg", 90.0), (1, "theta_d_deg", 90.0), (2, "phi_d_deg", 360.0)] {
                if !(0.0..=hi).contains(&c[k]) {
                    return bad(col, c[k], &format!("[0, {hi}]"));
                }
            }
        }
    }
    Ok(())
}

/// The directions of a row's geometry columns (degrees).
pub fn directions(kind: GeometryKind, c: &[f64; 4]) -> ([f64; 3], [f64; 3]) {
    match kind {
        GeometryKind::SpecularCentred => specular_centred(c[0], c[1], c[2]),
        GeometryKind::Spherical => spherical(c[0], c[1], c[2], c[3]),
        GeometryKind::HalfDiff => half_diff(c[0].to_radians(), c[1].to_radians(), c[2].to_radians()),
    }
}

fn direction_key(wi: [f64; 3], wo: [f64; 3]) -> [i64; 6] {
    let q = |v: f64| (v * 1e8).round() as i64;
    [q(wi[0]), q(wi[1]), q(wi[2]), q(wo[0]), q(wo[1]), q(wo[2])]
}

/// Two readings of one geometry conflict when they differ by more than a factor 1.5 (and by more
/// than 1e-6 /sr): far beyond the few-percent noise of a BRDF instrument.
fn conflicting(a: Rgb, b: Rgb) -> bool {
    (0..3).any(|c| {
        let (x, y) = (a[c], b[c]);
        (x - y).abs() > 1e-6 && x.max(y) > 1.5 * x.min(y)
    })
}

/// Writes `values` at the geometry of `m`'s samples, as a CSV in the same columns and order.
/// Writes to a temporary file next to `path` and renames it, so a failure leaves no partial file.
pub fn write_csv(path: &str, m: &Measurement, values: &[Rgb], comment: &str) -> Result<()> {
    let mut out = Vec::with_capacity(64 * values.len() + 256);
    for l in comment.lines() {
        writeln!(out, "# {l}").ok();
    }
    let cols = m.kind.columns();
    writeln!(out, "{},r,g,b", cols.join(",")).ok();
    for (s, v) in m.samples.iter().zip(values) {
        for c in &s.coords[..cols.len()] {
            write!(out, "{c},").ok();
        }
        writeln!(out, "{:e},{:e},{:e}", v[0], v[1], v[2]).ok();
    }
    write_atomic(path, &out)
}

/// Writes `bytes` to `path` through a temporary sibling file and a rename.
pub fn write_atomic(path: &str, bytes: &[u8]) -> Result<()> {
    let p = std::path::Path::new(path);
    let dir = p.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(std::path::Path::new("."));
    if !dir.is_dir() {
        return Err(Error::Io { path: path.to_string(), reason: format!("folder {} does not exist", dir.display()) });
    }
    let tmp = dir.join(format!(".{}.partial", p.file_name().and_then(|n| n.to_str()).unwrap_or("out")));
    let tmps = tmp.to_string_lossy().to_string();
    std::fs::write(&tmp, bytes).map_err(|e| Error::io(&tmps, &e))?;
    std::fs::rename(&tmp, p).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, &e)
    })
}

/// The MERL isotropic BRDF table [Matusik2003]: a header of three little-endian i32 (90, 90,
/// 180), then 3·90·90·180 little-endian f64, red table first, then green, then blue. Values are
/// scaled by 1/1500, 1.15/1500, 1.66/1500 per channel; negative entries mark cells that were not
/// measured. Index = φd + 180 (θd + 90 θh), with θh stored as √(θh/(π/2))·90 (denser near the
/// specular peak), θd as θd/(π/2)·90 and φd as φd/π·180 (φd in [0, π) by reciprocity).
pub mod merl {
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
            return Err(Error::parse(name, Location::Byte(len.min(FILE_BYTES as u64)), format!("MERL table {what}: {len} bytes, expected {FILE_BYTES}")));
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
                return Err(Error::parse(name, Location::Byte(0), format!("not a MERL table: {} bytes, shorter than its {HEADER_BYTES}-byte header", b.len())));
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
        write_atomic(path, &out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(t: &str) -> Result<Measurement> {
        parse_csv(t, "m.csv", ReadOptions::default())
    }

    #[test]
    fn both_geometries_parse() {
        let m = parse("# comment\nsigma_deg,theta_deg,phi_deg,r,g,b\n30,0,0,1,2,3\n30,5,90,0.1,0.2,0.3\n").unwrap();
        assert_eq!(m.kind, GeometryKind::SpecularCentred);
        assert_eq!(m.samples.len(), 2);
        assert_eq!(m.samples[1].origin, 4);
        let m = parse("theta_i_deg,phi_i_deg,theta_o_deg,phi_o_deg,r,g,b\n30,0,30,180,1,2,3\n").unwrap();
        let s = &m.samples[0];
        assert!((s.wo[0] + s.wi[0]).abs() < 1e-12, "φo = φi + 180 is the mirror side");
        // Columns in another order are matched by name.
        let m = parse("r,g,b,phi_deg,theta_deg,sigma_deg\n1,2,3,0,0,30\n").unwrap();
        assert_eq!(m.samples[0].coords[0], 30.0);
    }

    #[test]
    fn bad_rows_name_line_and_reason() {
        let h = "sigma_deg,theta_deg,phi_deg,r,g,b\n";
        let cases = [
            ("", "empty file"),
            ("# only a comment\n", "empty file"),
            (h, "no data rows"),
            ("a,b,c\n1,2,3\n", "unknown header"),
            ("sigma_deg,theta_deg,r,g,b\n", "missing column 'phi_deg'"),
            ("sigma_deg,theta_deg,phi_deg,r,g,b,x\n", "unknown column 'x'"),
            (&format!("{h}30,0,0,1,x,3\n"), "m.csv:2: column g: not a number: 'x'"),
            (&format!("{h}30,0,0,1,NaN,3\n"), "m.csv:2: column g: value is NaN"),
            (&format!("{h}30,0,0,1,inf,3\n"), "not a finite number"),
            (&format!("{h}30,0,0,1,-2,3\n"), "m.csv:2: column g: negative BRDF value"),
            (&format!("{h}30,0,0,1,2\n"), "expected 6 values, found 5"),
            (&format!("{h}95,0,0,1,2,3\n"), "sigma_deg = 95 is outside [0, 90]"),
            (&format!("{h}30,180,0,1,2,3\n"), "below the horizon"),
            (&format!("{h}30,0,0,1,2,3\n30,0,90,1,20,3\n"), "m.csv:3: repeats the geometry of line 2"),
        ];
        for (text, want) in cases {
            let err = parse(text).unwrap_err().to_string();
            assert!(err.contains(want), "{text:?}: got '{err}', want '{want}'");
        }
    }

    #[test]
    fn messages_quote_a_short_escaped_excerpt() {
        let h = "sigma_deg,theta_deg,phi_deg,r,g,b\n";
        let digits = "9".repeat(10_000_000);
        let nine40 = "9".repeat(40);
        let cases = [
            (format!("{digits}\n30,0,0,1,2,3\n"), format!("unknown header '{nine40}…'")),
            (format!("{h}{digits},0,0,1,2,3\n"), format!("column sigma_deg: value is {nine40}…, not a finite number")),
            (format!("{h}30,0,0,1,x{digits},3\n"), format!("column g: not a number: 'x{}…'", "9".repeat(39))),
            (format!("{h}30,0,0,1,\u{1b}[2J\0,3\n"), "column g: not a number: '\\u{1b}[2J\\0'".to_string()),
            (format!("sigma_deg,theta_deg,phi_deg,r,g,b,{digits}\n"), format!("unknown column '{nine40}…'")),
            (format!("{digits},{digits}\n"), format!("column '{nine40}…' appears twice")),
        ];
        for (text, want) in cases {
            let err = parse(&text).unwrap_err().to_string();
            assert!(err.contains(&want), "got '{}', want '{want}'", &err[..err.len().min(300)]);
            assert!(err.len() < 300, "a {}-byte message", err.len());
        }
    }

    fn temp_file(name: &str, bytes: &[u8]) -> String {
        let p = std::env::temp_dir().join(format!("flakelab-measurement-{}-{name}", std::process::id()));
        std::fs::write(&p, bytes).unwrap();
        p.to_string_lossy().to_string()
    }

    fn header(d: [i32; 3]) -> Vec<u8> {
        d.iter().flat_map(|x| x.to_le_bytes()).collect()
    }

    #[test]
    fn a_merl_header_of_other_dimensions_is_named() {
        for (d, want) in [
            ([90, 90, 400], "MERL header says 90 × 90 × 400 bins (3240000 cells); a MERL table has 90 × 90 × 180"),
            ([90, 90, i32::MAX], "MERL header says 90 × 90 × 2147483647 bins (17394617540700 cells)"),
            ([i32::MAX, i32::MAX, 1 << 24], "MERL header says 2147483647 × 2147483647 × 16777216 bins"),
        ] {
            let mut bytes = header(d);
            bytes.extend_from_slice(&[0u8; 64]);
            let path = temp_file(&format!("{}.binary", d[2]), &bytes);
            let err = read_measurement(&path, ReadOptions::default()).unwrap_err().to_string();
            std::fs::remove_file(&path).ok();
            assert!(err.contains(want) && err.contains("at byte 0"), "{err}");
            assert!(!err.contains("UTF-8"), "{err}");
            // The table reader says the same.
            let err = merl::MerlTable::from_bytes(&bytes, "t.binary").err().map(|e| e.to_string()).unwrap_or_default();
            assert!(err.contains(want), "{err}");
        }
        // Binary junk that reads as no dimensions stays "not a text file"; a CSV stays a CSV.
        let path = temp_file("junk.csv", b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe");
        let err = read_measurement(&path, ReadOptions::default()).unwrap_err().to_string();
        std::fs::remove_file(&path).ok();
        assert!(err.contains("not a text file"), "{err}");
        let path = temp_file("nul.csv", b"sigma_deg,theta_deg,phi_deg,r,g,b\n30,0,0,1,\x002,3\n");
        let err = read_measurement(&path, ReadOptions::default()).unwrap_err().to_string();
        std::fs::remove_file(&path).ok();
        assert!(err.contains("not a text file (NUL byte)"), "{err}");
    }

    #[test]
    fn a_merl_table_of_the_wrong_length_is_refused_by_its_length() {
        // A sparse file far larger than a table: refused by the length the file system reports.
        let path = temp_file("long.binary", &header([90, 90, 180]));
        let f = std::fs::OpenOptions::new().write(true).open(&path).unwrap();
        f.set_len(1 << 32).unwrap();
        drop(f);
        let t0 = std::time::Instant::now();
        let err = read_measurement(&path, ReadOptions::default()).unwrap_err().to_string();
        std::fs::remove_file(&path).ok();
        assert!(err.contains(&format!("MERL table has trailing bytes: {} bytes, expected {}", 1u64 << 32, merl::FILE_BYTES)), "{err}");
        assert!(err.contains(&format!("at byte {}", merl::FILE_BYTES)), "{err}");
        assert!(t0.elapsed().as_secs_f64() < 0.5, "the file was read: {:?}", t0.elapsed());
    }

    #[test]
    fn repeated_geometry_within_noise_is_kept() {
        let m = parse("sigma_deg,theta_deg,phi_deg,r,g,b\n30,0,0,1,2,3\n30,0,90,1.02,2,3\n").unwrap();
        assert_eq!(m.samples.len(), 2);
    }

    #[test]
    fn drop_invalid_counts_what_it_drops() {
        let t = "sigma_deg,theta_deg,phi_deg,r,g,b\n30,0,0,1,2,3\n30,180,0,1,2,3\n90,0,0,1,2,3\n";
        let m = parse_csv(t, "m.csv", ReadOptions { drop_invalid: true, merl_stride: 0 }).unwrap();
        assert_eq!((m.samples.len(), m.dropped_invalid), (1, 2));
    }
}
