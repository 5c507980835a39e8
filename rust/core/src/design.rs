//! Appearance design: attributes ↔ composition within manufacturing limits ([Ershov2004]
//! Sects. 4 and 7, Fig. 4).
//!
//! The designer works in appearance terms; every paint the design produces can be made, i.e. its
//! composition lies inside [`LIMITS`]. The attributes, each a formula on the composition
//! (η is the binder's and is not moved by the design):
//!
//! | attribute | formula | unit |
//! |---|---|---|
//! | `shade_hue`, `shade_saturation`, `shade_lightness` | HSL of the shade's reflectance factor at 45° illumination, normal view (aspecular 45°): s = t_η(45°, 0°) a_eff | °, 1, 1 |
//! | `gloss_spread` | w in degrees (the gloss lobe is exp((cos Θ − 1)/w²) ≈ exp(−Θ²/2w²)) | ° |
//! | `glitter_hue`, `glitter_saturation`, `glitter_intensity` | HSL of the flake layer's colour g: 2 R_eff = 1 − e^{−2τh} for translucent flakes, R_eff = r(1 − e^{−D⟨S⟩h}) for opaque ones (each in [0, 1)); its lightness is the glitter intensity | °, 1, 1 |
//! | `glitter_spread` | √δ in degrees, δ the mean disalignment of all flake populations (moving it scales every population's spread alike) | ° |
//! | `glitter_sharpness` | the mean share of the sharpest population in the flake reflectance (1 for one population) | 1 |
//! | `sparkle_density` | flakes per mm² seen along the normal, not covered by a flake above: (1 − e^{−D⟨S⟩h}) / ⟨S⟩ | mm⁻² |
//! | `sparkle_size` | flake diameter 2√(⟨S⟩/π) | µm |
//!
//! Why the glitter's lightness *is* its intensity: the BRDF sees the flakes only through
//! τh = D⟨S⟩h·r per channel (Eq. 5), three numbers; the sparkle sees D·h and ⟨S⟩. So the flakes
//! have exactly five observable degrees of freedom, and a glitter colour of three numbers, an
//! intensity, a density and a size would be six: one would always move another. Here the three
//! lobe numbers are the glitter colour (hue, saturation, intensity), and density and size are
//! the sparkle; the flake reflectance r = τh/(D⟨S⟩h) follows, and the layer thickness h (which
//! nothing observable depends on, only D·h) stays as it is unless the flake density limit needs
//! a thicker layer.
//!
//! Moving one attribute keeps every other one (to rounding): e.g. raising the glitter intensity
//! shields the substrate, so the substrate albedo a rises to keep the shade colour (Eq. 5); more,
//! smaller flakes at the same intensity lower r. A move that would leave the limits is clamped to
//! the nearest feasible value of that attribute, and the result names the limit that binds.

mod attributes;
mod limits;
mod request;
mod session;

pub use attributes::{attributes, glitter_colour, Attribute, Attributes};
pub use limits::{project, violations, Binding, Limit, LIMITS};
pub use request::{parse_set, DesignReport, SetRequest};
pub use session::{Design, Move, Range};

/// µm³ per mm³ (D per mm³, ⟨S⟩h in µm³) and µm² per mm².
const UM3_PER_MM3: f64 = 1e9;
const UM2_PER_MM2: f64 = 1e6;
