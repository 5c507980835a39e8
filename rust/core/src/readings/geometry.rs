//! Multi-angle measurement geometries: their instrument names, and their directions in the
//! core's frame (z = paint normal, `wi` towards the light in the x–z plane at +x, `wo` towards the
//! detector; geometry.rs).
//!
//! Conventions (ASTM E2194 § 3, ASTM E2539 § 3, and X-Rite's names for out-of-plane geometries):
//! - `illumination_deg`: the light's angle from the normal, in [0, 90);
//! - `aspecular_deg`: the detector's angle from the specular (mirror) direction. In the plane of
//!   incidence (azimuth 0) it is signed as ASTM E2194 signs it, positive from the specular
//!   direction **towards the illuminator** (through the normal): `45as15` has the detector 30°
//!   from the normal on the specular side, `45as110` 65° on the light's side, `45as-15` 60° on
//!   the specular side. This is instrument.rs's [`ASPECULAR_DEG`](crate::instrument::ASPECULAR_DEG)
//!   handling: `specular_centred(σ, |γ|, 0 if γ > 0 else 180)`.
//! - `azimuth_deg` (out of the plane, ≠ 0): the detector's rotation about the specular direction,
//!   as X-Rite's multi-angle software computes it from directions: measured from the in-plane
//!   direction **beyond** the specular one (away from the normal), positive towards +y of a
//!   right-handed frame in which the light lies at −x. In the core's frame (the light at +x, i.e.
//!   that frame turned 180° about the normal) this is [`specular_centred`]`(σ, aspecular, azimuth + 180)`.
//!   The names are therefore not continuous at azimuth 0: `45as15az0.1` lies next to `45as-15`,
//!   not `45as15` (an X-Rite out-of-plane name never has a small azimuth). The directions this
//!   gives reproduce X-Rite's own pairs: one detector reads `45as25az90` under 45° light and
//!   `15as38.3az43` under 15° light, another `45as60az125.3` and `15as46.9az104.5` (tested).
//! - a leading `r` (`r45as15`) is the reciprocal geometry: light and detector exchanged (X-Rite's
//!   reciprocal instruments); for a reciprocal BRDF it reads the same value.

use crate::error::short_num;
use crate::geometry::{specular_centred, HORIZON_EPS};
use serde::{Deserialize, Serialize};
use std::fmt;

/// One measurement geometry of a multi-angle instrument (degrees; see the module notes).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Geometry {
    pub illumination_deg: f64,
    pub aspecular_deg: f64,
    /// 0 in the plane of incidence.
    pub azimuth_deg: f64,
    /// Light and detector exchanged (`r` prefix).
    pub reciprocal: bool,
}

impl Geometry {
    /// A geometry, checked: finite angles, illumination in [0, 90), aspecular in [−180, 180],
    /// azimuth in [−360, 360], and both directions above the horizon. The error is the reason.
    pub fn new(illumination_deg: f64, aspecular_deg: f64, azimuth_deg: f64, reciprocal: bool) -> Result<Geometry, String> {
        for (what, v, lo, hi) in [
            ("illumination", illumination_deg, 0.0, 90.0),
            ("aspecular", aspecular_deg, -180.0, 180.0),
            ("azimuth", azimuth_deg, -360.0, 360.0),
        ] {
            if !v.is_finite() {
                return Err(format!("{what} angle {} is not a finite number", short_num(v)));
            }
            if !(lo..=hi).contains(&v) || (what == "illumination" && v == 90.0) {
                let close = if what == "illumination" { ")" } else { "]" };
                return Err(format!("{what} angle {} is outside [{lo}, {hi}{close}", short_num(v)));
            }
        }
        // −0 and 0 are one angle (and one name).
        let z = |v: f64| if v == 0.0 { 0.0 } else { v };
        let g =
            Geometry { illumination_deg: z(illumination_deg), aspecular_deg: z(aspecular_deg), azimuth_deg: z(azimuth_deg), reciprocal };
        let (_, wo) = g.directions_unchecked();
        if wo[2] <= HORIZON_EPS {
            return Err(format!("{g}: the detector is at or below the horizon"));
        }
        Ok(g)
    }

    /// An in-plane geometry (azimuth 0), as [`Geometry::new`].
    pub fn in_plane(illumination_deg: f64, aspecular_deg: f64) -> Result<Geometry, String> {
        Geometry::new(illumination_deg, aspecular_deg, 0.0, false)
    }

    /// Parses an instrument name: `[r]<illumination>as<aspecular>[az<azimuth>]`, numbers as
    /// decimals (`45as15`, `15as-45`, `45as25az90`, `45as60az-125.3`, `r45as15`); X-Rite's
    /// spelling `45asMinus15` is read too. The error is the reason.
    pub fn parse(name: &str) -> Result<Geometry, String> {
        let bad =
            || format!("'{}' is not a geometry name (expected e.g. 45as15, 15as-45, 45as25az90, r45as15)", crate::error::excerpt(name));
        let t = name.trim();
        let (reciprocal, t) = match t.strip_prefix(['r', 'R']) {
            Some(rest) => (true, rest),
            None => (false, t),
        };
        let t = t.replace("Minus", "-").replace("minus", "-");
        let lower = t.to_ascii_lowercase();
        let (ill, rest) = lower.split_once("as").ok_or_else(bad)?;
        let (asp, az) = match rest.split_once("az") {
            Some((a, z)) => (a, Some(z)),
            None => (rest, None),
        };
        let num = |s: &str| -> Result<f64, String> {
            // Plain decimals only: no exponent, no inf/NaN spellings.
            if s.is_empty() || !s.chars().all(|c| c.is_ascii_digit() || c == '.' || c == '-' || c == '+') {
                return Err(bad());
            }
            s.parse::<f64>().map_err(|_| bad())
        };
        let azimuth = match az {
            Some(z) => num(z)?,
            None => 0.0,
        };
        Geometry::new(num(ill)?, num(asp)?, azimuth, reciprocal)
    }

    /// The instrument name ([`Geometry::parse`] reads it back to the same geometry).
    pub fn name(&self) -> String {
        self.to_string()
    }

    /// Whether the detector lies in the plane of incidence.
    pub fn is_in_plane(&self) -> bool {
        self.azimuth_deg == 0.0 || self.azimuth_deg.abs() == 180.0 || self.azimuth_deg.abs() == 360.0
    }

    /// (`wi`, `wo`): unit directions towards the light and the detector in the core's frame.
    pub fn directions(&self) -> ([f64; 3], [f64; 3]) {
        self.directions_unchecked()
    }

    fn directions_unchecked(&self) -> ([f64; 3], [f64; 3]) {
        let phi = if self.azimuth_deg == 0.0 { 0.0 } else { self.azimuth_deg + 180.0 };
        let (wi, wo) = specular_centred(self.illumination_deg, self.aspecular_deg, phi);
        if self.reciprocal {
            (wo, wi)
        } else {
            (wi, wo)
        }
    }
}

impl fmt::Display for Geometry {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let r = if self.reciprocal { "r" } else { "" };
        write!(f, "{r}{}as{}", self.illumination_deg, self.aspecular_deg)?;
        if self.azimuth_deg != 0.0 {
            write!(f, "az{}", self.azimuth_deg)?;
        }
        Ok(())
    }
}

/// A named set of geometries of an instrument or a standard, with where its list comes from.
pub struct NamedSet {
    pub name: &'static str,
    pub geometries: &'static [&'static str],
    pub source: &'static str,
}

/// The named geometry sets (`--geometries NAME`).
pub const NAMED_SETS: [NamedSet; 4] = [
    NamedSet {
        name: "e2194",
        geometries: &["45as-15", "45as15", "45as25", "45as45", "45as75", "45as110"],
        source: "ASTM E2194 (45° illumination, aspecular 15, 25, 45, 75, 110) with −15 of ASTM E2539; \
                 the angles of instrument.rs's ASPECULAR_DEG",
    },
    NamedSet {
        name: "ma-t6",
        geometries: &["45as-15", "45as15", "45as25", "45as45", "45as75", "45as110"],
        source: "X-Rite MA-T6: the six in-plane 45° geometries of the MA-TX family (X-Rite product \
                 literature; not checked against a datasheet here)",
    },
    NamedSet {
        name: "ma-t12",
        geometries: &[
            "45as-15",
            "45as15",
            "45as25",
            "45as45",
            "45as75",
            "45as110",
            "15as-15",
            "15as15",
            "15as45",
            "15as80",
            "45as25az90",
            "45as25az-90",
        ],
        source: "X-Rite MA-T12: NOT CONFIRMED against an X-Rite datasheet. The six in-plane 45° geometries, \
                 four in-plane 15° ones and the out-of-plane pair 45as25az±90 are a best guess at the twelve; \
                 every name is one X-Rite's software uses (its MA geometry list also has 15as-45 and \
                 the MA98 out-of-plane 45as60az±125.3, 15as38.3az±43, 15as46.9az±104.5)",
    },
    NamedSet {
        name: "byk-mac",
        geometries: &["45as-15", "45as15", "45as25", "45as45", "45as75", "45as110"],
        source: "BYK-mac i: colour at 45° illumination, aspecular −15, 15, 25, 45, 75, 110 (BYK-Gardner product \
                 literature); its sparkle images (15°, 45°, 75° illumination, camera at the normal) are not colour readings",
    },
];

/// The geometries of a named set (see [`NAMED_SETS`]).
pub fn named_set(name: &str) -> crate::Result<Vec<Geometry>> {
    let set = NAMED_SETS.iter().find(|s| s.name == name).ok_or_else(|| {
        let names: Vec<_> = NAMED_SETS.iter().map(|s| s.name).collect();
        crate::Error::param(
            "geometry set",
            f64::NAN,
            format!("unknown set '{}' (expected one of {})", crate::error::excerpt(name), names.join(", ")),
        )
    })?;
    set.geometries.iter().map(|g| Geometry::parse(g).map_err(|e| crate::Error::param("geometry set", f64::NAN, e))).collect()
}
