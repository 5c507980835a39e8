//! Measured BRDFs: the CSV formats of README "Measurement CSV" and the MERL isotropic binary table.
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

/// The directions of a row's geometry columns (degrees).
pub fn directions(kind: GeometryKind, c: &[f64; 4]) -> ([f64; 3], [f64; 3]) {
    match kind {
        GeometryKind::SpecularCentred => specular_centred(c[0], c[1], c[2]),
        GeometryKind::Spherical => spherical(c[0], c[1], c[2], c[3]),
        GeometryKind::HalfDiff => half_diff(c[0].to_radians(), c[1].to_radians(), c[2].to_radians()),
    }
}

mod csv;
pub mod merl;

pub use csv::{parse_csv, write_csv};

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

    #[test]
    fn out_of_range_numbers_are_written_short() {
        // Found by the fuzzer (rust/fuzz/seeds/csv): `{}` writes 1e308 with 309 digits.
        let h = "sigma_deg,theta_deg,phi_deg,r,g,b\n";
        for (row, want) in [
            ("1.7976931348623157e308,0,0,1,2,3", "m.csv:2: sigma_deg = 1.7976931348623157e308 is outside [0, 90]"),
            ("30,0,-1e300,1,2,3", "m.csv:2: phi_deg = -1e300 is outside [-360, 360]"),
            ("30,0,0,1,-1e300,3", "m.csv:2: column g: negative BRDF value -1e300"),
        ] {
            let err = parse(&format!("{h}{row}\n")).unwrap_err().to_string();
            assert_eq!(err, want);
        }
        let err = parse("theta_h_deg,theta_d_deg,phi_d_deg,r,g,b\n0,0,1e-300,1,2,3\n0,0,-1e-300,1,2,3\n").unwrap_err().to_string();
        assert_eq!(err, "m.csv:3: phi_d_deg = -1e-300 is outside [0, 360]");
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
