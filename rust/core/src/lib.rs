//! Flakelab core: the two-layer paint model of [Ershov2004] (Ershov, Ďurikovič, Kolchin,
//! Myszkowski, "Reverse engineering approach to appearance-based design of metallic and
//! pearlescent paints", The Visual Computer 20, 2004), its inverse fit, and measurement files.
//!
//! Conventions (README "The model, and where it deviates from the paper"), stated once for the whole crate:
//! - local frame: z is the paint normal; `wi` points to the light, `wo` to the viewer; both are
//!   unit vectors, and a sample is valid only when both have z > 0;
//! - angles are radians inside the core and degrees in files and the public API's names `*_deg`;
//! - colour is linear RGB with Rec.709 primaries ([`rgb::Rgb`]); BRDF values are in 1/sr, a
//!   reflectance factor is π·BRDF.
//!
//! References are cited by key; see REFERENCES.md at the repository root.

// No unsafe code, except the calls of the AVX2 loops after the CPU was checked for AVX2 (the one
// `lanes_dispatch!` macro of fit/lanes.rs: the fits' `linearise`, `grid_table`, `fitted_values`,
// and the material table fit's inner products, material/view_fit/normal.rs).
#![deny(unsafe_code)]

pub mod atomic;
pub mod colorimetry;
pub mod composition;
pub mod design;
pub mod error;
#[macro_use]
pub mod fit;
pub mod flakes;
pub mod fresnel;
pub mod geometry;
pub mod instrument;
pub mod jobs;
pub mod material;
pub mod measurement;
pub mod model;
pub mod paint;
pub mod plot;
pub mod presets;
pub mod preview;
pub mod random;
pub mod readings;
pub mod real;
pub mod rgb;
pub mod spectral;
pub mod synth;

pub use composition::{Composition, FlakeLoading};
pub use error::{Error, Location, Result};
pub use model::Effective;
pub use rgb::Rgb;

/// Version of this crate, recorded in every paint file's provenance.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
