//! Blender's "Standard" view transform for the sRGB display: linear Rec.709 → the piecewise sRGB
//! encoding (IEC 61966-2-1; OpenColorIO's ExponentWithLinear, γ 2.4, offset 0.055, which is how
//! Blender's configuration defines it), then 8 bits rounded half up as Blender stores a byte image
//! (`unit_float_to_uchar_clamp`, no dither).

use std::sync::OnceLock;

/// The sRGB encoding of a linear value in [0, 1].
pub fn srgb_encode(x: f64) -> f64 {
    if x <= 0.0031308 {
        12.92 * x.max(0.0)
    } else {
        1.055 * x.min(1.0).powf(1.0 / 2.4) - 0.055
    }
}

/// Its inverse (the sRGB decoding).
pub fn srgb_decode(v: f64) -> f64 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

/// The 8-bit code of a linear value, computed directly (the definition the table reproduces).
pub fn encode_u8_exact(x: f32) -> u8 {
    let x = x as f64;
    if !(x > 0.0) {
        return 0;
    }
    let v = srgb_encode(x.min(1.0));
    (255.0 * v + 0.5).floor().min(255.0) as u8
}

/// The encoding as a table on the float's bits: each bucket (2⁻¹¹ relative width) crosses at most
/// one code threshold, so a code and a threshold per bucket give the exact result in O(1).
pub struct Standard {
    code: Vec<u8>,
    threshold: Vec<f32>,
}

const LO_BITS: u32 = 0x3880_0000; // 2⁻¹⁴: below it every code is 0
const HI_BITS: u32 = 0x3F80_0000; // 1.0
const SHIFT: u32 = 12;

pub fn standard() -> &'static Standard {
    static T: OnceLock<Standard> = OnceLock::new();
    T.get_or_init(|| {
        // t[k]: the smallest linear value with code ≥ k.
        let t: Vec<f64> = (0..=256)
            .map(|k| {
                if k == 0 {
                    0.0
                } else if k == 256 {
                    f64::INFINITY
                } else {
                    srgb_decode((k as f64 - 0.5) / 255.0)
                }
            })
            .collect();
        let n = ((HI_BITS - LO_BITS) >> SHIFT) as usize;
        let mut code = Vec::with_capacity(n);
        let mut threshold = Vec::with_capacity(n);
        for b in 0..n {
            let x0 = f32::from_bits(LO_BITS + ((b as u32) << SHIFT));
            let c = encode_u8_exact(x0);
            code.push(c);
            // The next threshold as the smallest f32 at which the exact code changes.
            let mut th = t[c as usize + 1] as f32;
            while th > x0 && encode_u8_exact(f32::from_bits(th.to_bits() - 1)) > c {
                th = f32::from_bits(th.to_bits() - 1);
            }
            while th.is_finite() && encode_u8_exact(th) == c {
                th = f32::from_bits(th.to_bits() + 1);
            }
            threshold.push(th);
        }
        Standard { code, threshold }
    })
}

impl Standard {
    #[inline]
    pub fn encode(&self, x: f32) -> u8 {
        let bits = x.to_bits();
        if !(x > 0.0) || bits < LO_BITS {
            return 0; // negative, NaN, or below 2⁻¹⁴ (code 0)
        }
        if bits >= HI_BITS {
            return 255;
        }
        let b = ((bits - LO_BITS) >> SHIFT) as usize;
        self.code[b] + (x >= self.threshold[b]) as u8
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_equals_the_definition_on_every_threshold_and_a_dense_sweep() {
        let s = standard();
        for k in 1..256 {
            let t = srgb_decode((k as f64 - 0.5) / 255.0) as f32;
            for x in [t, f32::from_bits(t.to_bits() - 1), f32::from_bits(t.to_bits() + 1)] {
                assert_eq!(s.encode(x), encode_u8_exact(x), "x = {x:e}");
            }
        }
        let mut x = 1e-6f32;
        while x < 2.0 {
            assert_eq!(s.encode(x), encode_u8_exact(x), "x = {x:e}");
            x *= 1.0001;
        }
        assert_eq!(s.encode(f32::NAN), 0);
        assert_eq!(s.encode(-1.0), 0);
        assert_eq!(s.encode(0.18), 118); // mid grey: 255·(1.055·0.18^(1/2.4) − 0.055) = 117.98
    }

    #[test]
    fn encoding_is_the_srgb_standard() {
        // IEC 61966-2-1 reference points.
        assert!((srgb_encode(0.0031308) - 0.04045).abs() < 1e-5);
        assert!((srgb_encode(1.0) - 1.0).abs() < 1e-12);
        assert!((srgb_decode(srgb_encode(0.5)) - 0.5).abs() < 1e-12);
    }
}
