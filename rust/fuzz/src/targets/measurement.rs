//! The measurement targets: CSV (every geometry) and MERL binary.

use super::*;

// ---------------------------------------------------------------- measurement CSV

/// What any accepted measurement must satisfy: samples, each with unit directions above the
/// horizon and a finite non-negative value.
pub(super) fn check_measurement(m: &Measurement) {
    assert!(!m.samples.is_empty() || m.kind == flakelab_core::measurement::GeometryKind::HalfDiff, "an accepted CSV without samples");
    for s in &m.samples {
        for d in [s.wi, s.wo] {
            let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            assert!((n - 1.0).abs() < 1e-9, "sample at {}: a direction of length {n}", s.origin);
            assert!(d[2] > 0.0, "sample at {}: a direction below the horizon ({d:?})", s.origin);
        }
        assert!(s.value.0.iter().all(|v| v.is_finite() && *v >= 0.0), "sample at {}: value {:?}", s.origin, s.value.0);
    }
}

pub(super) fn run_csv(input: &[u8]) -> Outcome {
    let mut out = Outcome::default();
    let text = String::from_utf8_lossy(input);
    for drop_invalid in [false, true] {
        if let Some(m) = out.add(parse_csv(&text, "fuzz.csv", ReadOptions { drop_invalid, merl_stride: 0 })) {
            check_measurement(&m);
        }
    }
    let path = write_scratch("csv", "csv", input);
    if let Some(m) = out.add(read_measurement(&path, ReadOptions::default())) {
        check_measurement(&m);
    }
    out
}

pub(super) fn csv_seeds() -> Vec<Vec<u8>> {
    let mut seeds = Vec::new();
    // The writer's own output, specular-centred, on the paper's grid.
    let m = flakelab_core::synth::paper_grid_measurement(&flakelab_core::synth::sample_paint(), 0.02, 7);
    let path = scratch("csv-seed", "csv");
    let p = path.to_string_lossy().to_string();
    let values: Vec<Rgb> = m.samples.iter().map(|s| s.value).collect();
    let mut small = m.clone();
    small.samples.truncate(12);
    write_csv(&p, &small, &values, "seed: the paper's grid\nsecond comment line").expect("the seed CSV is written");
    seeds.push(std::fs::read(&p).expect("the seed CSV is read"));
    std::fs::remove_file(&p).ok();
    // Spherical, and with a row below the horizon (for drop_invalid).
    seeds.push(b"theta_i_deg,phi_i_deg,theta_o_deg,phi_o_deg,r,g,b\n30,0,30,180,0.1,0.2,0.3\n45,0,10,90,1e-3,2e-3,3e-3\n60,0,60,0,5,6,7\n0,0,89.5,180,0.01,0.01,0.01\n".to_vec());
    // Half-difference (MERL's coordinates).
    seeds.push(
        b"theta_h_deg,theta_d_deg,phi_d_deg,r,g,b\n0,0,0,1,2,3\n10,20,90,0.1,0.2,0.3\n45,45,180,0.01,0.02,0.03\n80,80,359,0,0,0\n".to_vec(),
    );
    // Reordered, upper-case, CRLF, comments and blank lines, a dropped row.
    seeds.push(
        b"# exported by a device\r\n\r\nR,G,B,PHI_DEG,THETA_DEG,SIGMA_DEG\r\n1,2,3,0,0,30\r\n# mid comment\r\n0.5,0.5,0.5,90,20,45\r\n1,1,1,0,175,60\r\n"
            .to_vec(),
    );
    seeds.push(b"sigma_deg , theta_deg , phi_deg , r , g , b\n  30 , 0 , 0 , 1e-1 , 2E-1 , +3e-1  \n30,0,90,0.1,0.2,0.3\n".to_vec());
    // A repeat of one geometry, within noise and in conflict.
    seeds.push(b"sigma_deg,theta_deg,phi_deg,r,g,b\n30,0,0,1,2,3\n30,0,90,1.02,2,3\n30,0,0,5,2,3\n".to_vec());
    seeds
}

// ---------------------------------------------------------------- MERL binary

/// Inputs that start with this stand for a full-size table (33 MB, too large to mutate): the
/// table the harness makes (a smooth pattern with unmeasured cells), then `stride: u8`,
/// `length change: i8` and patches of (`cell: u32` mod 3·N, `bits: u64`) applied to it.
pub const MERL_FULL: &[u8] = b"FLAKELAB-FUZZ-MERL-FULL\n";

pub(super) fn merl_header(d: [i32; 3]) -> Vec<u8> {
    d.iter().flat_map(|x| x.to_le_bytes()).collect()
}

pub(super) fn merl_full_base() -> &'static [u8] {
    static BASE: OnceLock<Vec<u8>> = OnceLock::new();
    BASE.get_or_init(|| {
        let mut b = merl_header([90, 90, 180]);
        b.reserve(merl::FILE_BYTES);
        for i in 0..3 * merl::N {
            let v = if i % 97 == 13 { -1.0 } else { 1500.0 * (0.02 + 0.5 * ((i % 1000) as f64 / 1000.0).powi(3)) };
            b.extend_from_slice(&v.to_le_bytes());
        }
        b
    })
}

/// The bytes an input stands for (a full table for a [`MERL_FULL`] input), and the stride to use.
pub fn merl_expand(input: &[u8]) -> (std::borrow::Cow<'_, [u8]>, usize) {
    let Some(rest) = input.strip_prefix(MERL_FULL) else {
        return (std::borrow::Cow::Borrowed(input), 1 + input.last().map_or(0, |&b| b as usize % 8));
    };
    let mut b = merl_full_base().to_vec();
    let stride = rest.first().map_or(3, |&s| s as usize % 12);
    let change = rest.get(1).map_or(0, |&c| c as i8 as isize);
    for p in rest.get(2..).unwrap_or(&[]).chunks_exact(12) {
        let cell = u32::from_le_bytes([p[0], p[1], p[2], p[3]]) as usize % (3 * merl::N);
        let at = merl::HEADER_BYTES + 8 * cell;
        b[at..at + 8].copy_from_slice(&p[4..12]);
    }
    if change < 0 {
        b.truncate(b.len() - change.unsigned_abs());
    } else {
        b.extend(std::iter::repeat_n(0u8, change as usize));
    }
    (std::borrow::Cow::Owned(b), stride)
}

pub(super) fn run_merl(input: &[u8]) -> Outcome {
    let mut out = Outcome::default();
    let (bytes, stride) = merl_expand(input);
    let name = "fuzz.binary";
    if let Some(e) = merl::wrong_header(&bytes[..bytes.len().min(merl::HEADER_BYTES)], name) {
        out.messages.push(e.to_string());
    }
    if merl::looks_like_merl(&bytes) {
        out.add(merl::check_len(bytes.len() as u64, name));
    }
    if let Some(t) = out.add(merl::MerlTable::from_bytes(&bytes, name)) {
        assert_eq!(t.values.len(), 3 * merl::N, "a table of {} values", t.values.len());
        let m = t.to_measurement(stride);
        check_measurement(&m);
        assert!(m.total_valid >= m.samples.len());
    }
    // The file reader judges the header and the length before it reads (a full table is read
    // through from_bytes above; writing 33 MB per input would only time the disc).
    if !input.starts_with(MERL_FULL) {
        let path = write_scratch("merl", "binary", &bytes);
        if let Some(m) = out.add(read_measurement(&path, ReadOptions::default())) {
            check_measurement(&m);
        }
    }
    out
}

pub(super) fn merl_seeds() -> Vec<Vec<u8>> {
    let mut seeds = Vec::new();
    // The real header and the start of a table (truncated), with a NaN and an unmeasured cell.
    let mut t = merl_header([90, 90, 180]);
    for v in [0.5f64, -1.0, 1500.0, 0.0, f64::NAN, 3.0, 1e-300, 7.5] {
        t.extend_from_slice(&v.to_le_bytes());
    }
    seeds.push(t);
    seeds.push(merl_header([90, 90, 180]));
    seeds.push(merl_header([90, 90, 180])[..11].to_vec());
    // Other dimensions, large and negative claims.
    for d in [[90, 90, 400], [90, 90, i32::MAX], [i32::MAX, i32::MAX, 1 << 24], [-90, 90, 180], [0, 0, 0], [1, 1, 1]] {
        let mut h = merl_header(d);
        h.extend_from_slice(&[0u8; 24]);
        seeds.push(h);
    }
    // Full tables: as made; with a NaN, an infinity and a negative zero; truncated by 5 bytes;
    // one byte too long.
    let mut full = |stride: u8, change: i8, patches: &[(u32, f64)]| {
        let mut s = MERL_FULL.to_vec();
        s.push(stride);
        s.push(change as u8);
        for (cell, v) in patches {
            s.extend_from_slice(&cell.to_le_bytes());
            s.extend_from_slice(&v.to_le_bytes());
        }
        seeds.push(s);
    };
    full(3, 0, &[]);
    full(1, 0, &[(12345, f64::NAN), (2 * merl::N as u32 + 7, f64::INFINITY), (5, -0.0)]);
    full(0, -5, &[]);
    full(7, 1, &[(0, 1e308)]);
    seeds
}
