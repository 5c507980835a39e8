//! The shadows' remaining noise, filtered. A light's unshadowed share at a paint pixel comes from
//! a few stratified shadow rays (exact in full light and full shadow); where a surface sees the
//! light only in part — an environment region straddling the floor's horizon, a penumbra — the
//! share is a coarse estimate that changes from pixel to pixel as grain. Each share is replaced
//! by its mean weighted by a Gaussian and by each neighbour's unshadowed light (σ = 1.5 pixels, 7 taps along the rows, then the columns) over the neighbours on the
//! same surface: pixels whose normal is within 18° of the pixel's and whose point lies within
//! 1.5 footprints × the window's radius of the pixel's tangent plane (a cross-bilateral filter,
//! as a shadow denoiser does). The unshadowed irradiance stays the pixel's own, so shading
//! detail is untouched; a hard shadow's edge becomes a ramp of a few pixels. The backdrop is
//! filtered alike, its lights' shares together (its share of their summed luminance).
//! Named deviation from a Cycles pass, whose shadows converge with samples instead.

use super::lights::{dot, f64s, norm, sub, V3};
use super::rows_in_parallel;
use crate::preview::gbuffer::Camera;
use crate::rgb::Rgb;

/// Half the window's side, in pixels.
const RADIUS: isize = 3;
/// The spatial weight's σ, in pixels.
const SIGMA: f64 = 1.5;
/// Normals at least this close (cos 18°) are the same surface.
const COS_SAME: f64 = 0.95;

/// A pixel's surface point and normal, where it has one.
pub(super) type Surfel = Option<([f32; 3], [f32; 3])>;

/// Filters the share of each pixel's each light in place (`points`: each pixel's surface point, rows of
/// `w` pixels; `lit`: per pixel and light, the unshadowed irradiance and the share not shadowed,
/// `nl` lights a pixel). Separable: along the rows, then along the columns (2 × 7 taps instead of
/// 49), each tap tested against the pixel's own surface.
pub(super) fn shares(points: &[Surfel], lit: &mut [([f32; 3], f32)], w: usize, h: usize, nl: usize, camera: &Camera, threads: usize) {
    if nl == 0 || w == 0 || h == 0 {
        return;
    }
    // Each tap weighs its share by its unshadowed light l (luminance): the filtered share is
    // Σ w l V / Σ w l, so the light a neighbourhood receives is kept where V and l go together
    // (towards a light's terminator). The two passes carry numerator and denominator.
    let lum = |e: [f32; 3]| Rgb(f64s(e)).luminance() as f32;
    let src: Vec<(f32, f32)> = lit.iter().map(|&(e0, v)| (lum(e0).max(0.0) * v, lum(e0).max(0.0))).collect();
    // A pixel's width on the surface: the camera's pixel angle × the point's distance (the
    // footprint the sparkle uses, `prepare.rs`), or the pixel's width in orthographic views.
    let footprint = |p: V3| if camera.ortho { camera.pixel_scale } else { camera.pixel_scale * norm(sub(p, camera.position)) };
    let weights: Vec<f32> = (-RADIUS..=RADIUS).map(|d| (-((d * d) as f64) / (2.0 * SIGMA * SIGMA)).exp() as f32).collect();
    let pass = |src: &[(f32, f32)], out: &mut [(f32, f32)], (sx, sy): (isize, isize)| {
        rows_in_parallel(threads, out.chunks_mut(w * nl).collect(), |y, row: &mut &mut [(f32, f32)]| {
            for x in 0..w {
                let Some((p, n)) = points[y * w + x] else { continue };
                let (pp, np) = (f64s(p), f64s(n));
                let reach = 1.5 * footprint(pp) * RADIUS as f64;
                let acc = &mut row[x * nl..(x + 1) * nl];
                acc.fill((0.0, 0.0));
                for t in -RADIUS..=RADIUS {
                    let (xx, yy) = (x as isize + t * sx, y as isize + t * sy);
                    if xx < 0 || yy < 0 || xx >= w as isize || yy >= h as isize {
                        continue;
                    }
                    let j = yy as usize * w + xx as usize;
                    let Some((q, nq)) = points[j] else { continue };
                    let d = sub(f64s(q), pp);
                    if dot(np, f64s(nq)) < COS_SAME || dot(d, np).abs() > reach || norm(d) > 2.0 * reach {
                        continue;
                    }
                    let wt = weights[(t + RADIUS) as usize];
                    for (a, &(num, den)) in acc.iter_mut().zip(&src[j * nl..(j + 1) * nl]) {
                        a.0 += wt * num;
                        a.1 += wt * den;
                    }
                }
            }
        });
    };
    let mut src = src;
    let mut along_rows = vec![(0.0f32, 0.0f32); src.len()];
    pass(&src, &mut along_rows, (1, 0));
    pass(&along_rows, &mut src, (0, 1));
    for (&(num, den), l) in src.iter().zip(lit.iter_mut()) {
        if lum(l.0) > 0.0 && den > 0.0 {
            l.1 = (num / den).clamp(0.0, 1.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> Camera {
        Camera { position: [0.0, 0.0, 10.0], forward: [0.0, 0.0, -1.0], ortho: true, pixel_scale: 0.1 }
    }

    fn plane(w: usize, h: usize, tilt: impl Fn(usize) -> [f32; 3]) -> Vec<Surfel> {
        (0..w * h).map(|i| Some(([(i % w) as f32 * 0.1, (i / w) as f32 * -0.1, 0.0], tilt(i % w)))).collect()
    }

    #[test]
    fn grain_is_averaged_a_constant_share_kept_and_another_surface_left_out() {
        let (w, h) = (20, 12);
        // Left half faces up, right half is a wall (normal along x): two surfaces.
        let pixels = plane(w, h, |x| if x < 10 { [0.0, 0.0, 1.0] } else { [1.0, 0.0, 0.0] });
        // Light 0: grain (0 and 1 in a checkerboard) on the floor, 0.3 on the wall.
        // Light 1: every pixel 0.7. Light 2: no light at all (share ignored).
        let lit: Vec<([f32; 3], f32)> = (0..w * h)
            .flat_map(|i| {
                let (x, y) = (i % w, i / w);
                let grain = if x < 10 { ((x + y) % 2) as f32 } else { 0.3 };
                [([1.0; 3], grain), ([2.0; 3], 0.7), ([0.0; 3], 0.0)]
            })
            .collect();
        let mut v = lit.clone();
        shares(&pixels, &mut v, w, h, 3, &camera(), 2);
        let at = |x: usize, y: usize, k: usize| v[(y * w + x) * 3 + k].1;
        // Inside the floor, far from its border with the wall, the checkerboard's mean.
        assert!((at(4, 6, 0) - 0.5).abs() < 0.05, "{}", at(4, 6, 0));
        // The wall's share is its own: the floor beside it is another surface.
        assert!((at(11, 6, 0) - 0.3).abs() < 1e-6, "{}", at(11, 6, 0));
        assert!((0..w * h).all(|i| (v[i * 3 + 1].1 - 0.7).abs() < 1e-6));
        assert!((0..w * h).all(|i| v[i * 3 + 2].1 == 0.0));
    }
}
