//! The preview's definition written plainly (scalar f64), for the tests and for splitting errors.

use super::*;

/// Reference shading, scalar f64, for any BRDF `f(wi, wo)` in the pixel's local frame: the
/// preview's definition written plainly (no widening, no sparkle). The tests compare the kernel
/// with it, and it shades the G-buffer with the Cycles material's BSDF to split the errors.
pub fn shade_reference(gb: &GBuffer, f: impl Fn([f64; 3], [f64; 3]) -> Rgb) -> Vec<[f64; 3]> {
    let cam = &gb.meta.camera;
    (0..gb.meta.width * gb.meta.height)
        .map(|i| {
            if gb.mask[i] == 0.0 {
                return gb.backdrop[i].map(|v| v as f64);
            }
            let p = gb.position[i];
            let (n, _) = norm(gb.normal[i].map(|v| v as f64));
            let wo = if cam.ortho { cam.forward.map(|v| -v) } else { norm(sub(p, cam.position)).0 };
            // A local frame with z = n.
            let t = if n[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
            let (tx, _) = norm([t[0] - n[0] * dot(t, n), t[1] - n[1] * dot(t, n), t[2] - n[2] * dot(t, n)]);
            let ty = [n[1] * tx[2] - n[2] * tx[1], n[2] * tx[0] - n[0] * tx[2], n[0] * tx[1] - n[1] * tx[0]];
            let local = |d: [f64; 3]| [dot(d, tx), dot(d, ty), dot(d, n)];
            let mut acc = [0.0; 3];
            for (l, light) in gb.meta.lights.iter().enumerate() {
                let wi = match light {
                    Light::Point { position, .. } | Light::Area { position, .. } => norm(sub(p, *position)).0,
                    Light::Sun { direction, .. } => *direction,
                };
                let v = f(local(wi), local(wo));
                for c in 0..3 {
                    acc[c] += v[c] * gb.irradiance[l][i][c] as f64;
                }
            }
            acc
        })
        .collect()
}
