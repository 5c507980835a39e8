//! The measurement CSV (README "Measurement CSV"): its reader, with file:line errors, and its
//! writer.

use super::*;
use crate::error::short_num;

/// Parses the CSV formats of README "Measurement CSV". `name` is used in error messages.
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
            let v: f64 = s
                .parse()
                .map_err(|_| Error::parse(name, Location::Line(ln), format!("column {}: not a number: '{}'", cols[col], excerpt(s))))?;
            if !v.is_finite() {
                return Err(Error::parse(
                    name,
                    Location::Line(ln),
                    format!("column {}: value is {}, not a finite number", cols[col], excerpt(s)),
                ));
            }
            vals[k] = v;
        }
        let value = Rgb([vals[ngeo], vals[ngeo + 1], vals[ngeo + 2]]);
        for (c, ch) in ["r", "g", "b"].iter().enumerate() {
            if value[c] < 0.0 {
                return Err(Error::parse(name, Location::Line(ln), format!("column {ch}: negative BRDF value {}", short_num(value[c]))));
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
        let why = if dropped > 0 {
            format!("no valid data rows ({dropped} dropped below the horizon)")
        } else {
            "no data rows after the header".to_string()
        };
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
            return Err(Error::parse(
                name,
                Location::Line(line),
                format!("missing column '{missing}' for the {} geometry ({})", k.name(), w.join(",")),
            ));
        }
        if let Some(extra) = cols.iter().find(|c| !w.contains(&c.as_str())) {
            return Err(Error::parse(
                name,
                Location::Line(line),
                format!("unknown column '{}' (expected {})", excerpt(extra), w.join(",")),
            ));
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
    let bad = |col: &str, v: f64, range: &str| {
        Err(Error::parse(name, Location::Line(ln), format!("{col} = {} is outside {range}", short_num(v))))
    };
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
    crate::atomic::write_bytes(path, &out)
}
