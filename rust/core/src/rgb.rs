//! Linear RGB with Rec.709/sRGB primaries (Blender's scene-linear default). A separate type so
//! that a spectral colour can replace it later without touching the model's structure.

use serde::{Deserialize, Serialize};
use std::ops::{Add, Index, IndexMut, Mul};

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Rgb(pub [f64; 3]);

/// Luminance weights of linear Rec.709 RGB (IEC 61966-2-1, the Y row of RGB → XYZ).
pub const LUMA: [f64; 3] = [0.2126729, 0.7151522, 0.0721750];

impl Rgb {
    pub const ZERO: Rgb = Rgb([0.0; 3]);
    pub fn splat(v: f64) -> Rgb {
        Rgb([v; 3])
    }
    pub fn map(self, f: impl Fn(f64) -> f64) -> Rgb {
        Rgb([f(self.0[0]), f(self.0[1]), f(self.0[2])])
    }
    /// Luminance Y of linear Rec.709 RGB (D65): the middle row of the RGB → XYZ matrix of
    /// IEC 61966-2-1 ([`crate::instrument::rgb_to_xyz`]); the one luminance every module uses.
    pub fn luminance(self) -> f64 {
        LUMA[0] * self.0[0] + LUMA[1] * self.0[1] + LUMA[2] * self.0[2]
    }
    pub fn max_component(self) -> f64 {
        self.0[0].max(self.0[1]).max(self.0[2])
    }
    pub fn min_component(self) -> f64 {
        self.0[0].min(self.0[1]).min(self.0[2])
    }
}

impl Index<usize> for Rgb {
    type Output = f64;
    fn index(&self, c: usize) -> &f64 {
        &self.0[c]
    }
}
impl IndexMut<usize> for Rgb {
    fn index_mut(&mut self, c: usize) -> &mut f64 {
        &mut self.0[c]
    }
}
impl Add for Rgb {
    type Output = Rgb;
    fn add(self, o: Rgb) -> Rgb {
        Rgb([self.0[0] + o.0[0], self.0[1] + o.0[1], self.0[2] + o.0[2]])
    }
}
impl Mul<f64> for Rgb {
    type Output = Rgb;
    fn mul(self, s: f64) -> Rgb {
        self.map(|v| v * s)
    }
}

/// Hue (degrees, [0, 360)), saturation and lightness ([0, 1]) of an RGB triple with components in
/// [0, 1] (the HSL double hexcone). Hue is 0 where it is undefined (a grey), saturation 0 where
/// it is undefined (black or white).
pub fn rgb_to_hsl(c: Rgb) -> [f64; 3] {
    let (max, min) = (c.max_component(), c.min_component());
    let l = 0.5 * (max + min);
    let d = max - min;
    if d <= 0.0 {
        return [0.0, 0.0, l];
    }
    let s = d / (1.0 - (2.0 * l - 1.0).abs());
    let [r, g, b] = c.0;
    let h = if max == r {
        ((g - b) / d).rem_euclid(6.0)
    } else if max == g {
        (b - r) / d + 2.0
    } else {
        (r - g) / d + 4.0
    };
    [60.0 * h, s.min(1.0), l]
}

/// The inverse of [`rgb_to_hsl`].
pub fn hsl_to_rgb(hsl: [f64; 3]) -> Rgb {
    let [h, s, l] = hsl;
    let c = (1.0 - (2.0 * l - 1.0).abs()) * s;
    let hp = (h / 60.0).rem_euclid(6.0);
    let x = c * (1.0 - ((hp % 2.0) - 1.0).abs());
    let (r, g, b) = match hp as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = l - 0.5 * c;
    Rgb([r + m, g + m, b + m])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hsl_of_the_primaries_and_back() {
        let cases = [
            (Rgb([1.0, 0.0, 0.0]), [0.0, 1.0, 0.5]),
            (Rgb([0.0, 1.0, 0.0]), [120.0, 1.0, 0.5]),
            (Rgb([0.0, 0.0, 1.0]), [240.0, 1.0, 0.5]),
            (Rgb([0.5, 0.5, 0.5]), [0.0, 0.0, 0.5]),
            // CSS Color 4 example: hsl(210, 50%, 20%) = rgb(25.5, 51, 76.5)/255.
            (Rgb([0.1, 0.2, 0.3]), [210.0, 0.5, 0.2]),
        ];
        for (rgb, hsl) in cases {
            let got = rgb_to_hsl(rgb);
            for k in 0..3 {
                assert!((got[k] - hsl[k]).abs() < 1e-12, "{rgb:?}: {got:?} vs {hsl:?}");
            }
            let back = hsl_to_rgb(hsl);
            for k in 0..3 {
                assert!((back[k] - rgb[k]).abs() < 1e-12, "{hsl:?}: {back:?} vs {rgb:?}");
            }
        }
    }
}
