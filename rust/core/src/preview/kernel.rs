//! The kernel: Eq. 1 × irradiance summed over the lights, eight pixels at a time, with sparkle.

use super::*;

/// What a frame's kernel needs from the paint.
#[derive(Clone, Copy)]
pub(super) struct FrameConsts {
    pub(super) w2: f32,
    /// Per flake population: δ_k, 1/(2π Z(δ_k)), R_k,c and its mean share m_k (`flakes.rs`).
    pub(super) lobes: [FlakeConsts; MAX_LOBES],
    pub(super) populations: usize,
    pub(super) a: [f32; 3],
    /// Visible flakes per mm² (0: no sparkle).
    pub(super) density: f32,
}

#[derive(Clone, Copy, Default)]
pub(super) struct FlakeConsts {
    pub(super) delta: f32,
    pub(super) norm: f32,
    pub(super) r: [f32; 3],
    pub(super) share: f32,
}

impl FrameConsts {
    pub(super) fn new(p: &Effective, density: Option<f64>) -> FrameConsts {
        let mut lobes = [FlakeConsts::default(); MAX_LOBES];
        // (No `populations()`: a frame allocates nothing.)
        for (l, lobe) in lobes.iter_mut().zip(p.flakes.lobes()) {
            let (d, s) = (p.delta * lobe.scale, lobe.share);
            let r = Rgb([0, 1, 2].map(|c| s[c] * p.r_eff[c]));
            *l = FlakeConsts {
                delta: d as f32,
                norm: (1.0 / (2.0 * PI * flake_norm(d))) as f32,
                r: r.0.map(|v| v as f32),
                share: ((s[0] + s[1] + s[2]) / 3.0) as f32,
            };
        }
        FrameConsts {
            w2: (p.w * p.w) as f32,
            lobes,
            populations: p.flakes.len(),
            a: p.a_eff.0.map(|v| v as f32),
            density: density.unwrap_or(0.0).max(0.0) as f32,
        }
    }
}

/// λ above which K/λ is drawn from the normal approximation 1 + z/√λ.
pub(super) const POISSON_NORMAL: f32 = 24.0;

/// The kernel: Eq. 1 × irradiance summed over the lights, eight pixels at a time.
pub(super) fn shade_blocks(
    c: &FrameConsts,
    blocks: &[Block],
    sparkles: &[SparkleBlock],
    shade: &[[[f32; LANES]; 3]],
    out: &mut [[[f32; LANES]; 3]],
    nl: usize,
) {
    let v = f32x8::from;
    let s = f32x8::splat;
    let w2 = s(c.w2);
    let inv_2pi = s((0.5 / PI) as f32);
    let lobes = &c.lobes[..c.populations];
    let a = c.a.map(s);
    let density = s(c.density);
    let sparkle = c.density > 0.0;
    for (b, o) in out.iter_mut().enumerate() {
        let mut acc = [0, 1, 2].map(|ch| v(shade[b][ch]) * a[ch]);
        for (j, blk) in blocks[b * nl..(b + 1) * nl].iter().enumerate() {
            // Gloss, widened by the light's spread (deviation 1): r_η · exp((cos Θ − 1)/w_e²)/(2π w_e²).
            let we2 = w2 + v(blk.gloss_a2);
            let inv_we2 = f32x8::ONE / we2; // a division: recip() is a 12-bit estimate
            let gloss = v(blk.r_gloss) * (v(blk.cs1) * inv_we2).exp() * inv_2pi * inv_we2;
            // Flakes: f · Σ_k R_k exp((cos β − 1)/δ_k,e)/(2π δ_k,e Z(δ_k)), each population's
            // lobe widened by the light's spread alike.
            let mut flake = [f32x8::ZERO; 3];
            let mut density_of_normals = f32x8::ZERO;
            for l in lobes {
                let de = s(l.delta) + v(blk.flake_a2);
                let inv_de = f32x8::ONE / de;
                let pe = (v(blk.cb1) * inv_de).exp() * s(l.norm) * inv_de;
                for ch in 0..3 {
                    flake[ch] += pe * s(l.r[ch]);
                }
                density_of_normals += pe * s(l.share);
            }
            let mut fv = v(blk.f);
            if sparkle {
                // The glints of all populations together: a sum of Poisson counts is Poisson.
                let sp = &sparkles[b * nl + j];
                fv *= sparkle_factor(density * v(sp.sparkle) * density_of_normals, v(sp.z), v(sp.u));
            }
            let e = blk.e.map(v);
            for ch in 0..3 {
                acc[ch] += e[ch] * (gloss + fv * flake[ch]);
            }
        }
        *o = acc.map(|x| x.to_array());
    }
}

/// K/λ with K ~ Poisson(λ) at the fixed quantile u (its normal deviate z for large λ).
#[inline]
pub(super) fn sparkle_factor(lambda: f32x8, z: f32x8, u: f32x8) -> f32x8 {
    let big = lambda.cmp_gt(f32x8::from(POISSON_NORMAL));
    let normal = (f32x8::ONE + z / lambda.max(f32x8::from(1e-6)).sqrt()).max(f32x8::ZERO);
    if big.all() {
        return normal;
    }
    // Inverse CDF by counting: K = #{k ≥ 0 : u > F(k)}, F the Poisson CDF, k up to 64.
    let mut pk = (-lambda.min(f32x8::from(POISSON_NORMAL))).exp();
    let mut cdf = pk;
    let mut k = f32x8::ZERO;
    for j in 1..64 {
        let more = u.cmp_gt(cdf);
        if !more.any() {
            break;
        }
        k += more.blend(f32x8::ONE, f32x8::ZERO);
        pk *= lambda * f32x8::from(1.0 / j as f32);
        cdf += pk;
    }
    let small = k / lambda.max(f32x8::from(1e-12));
    big.blend(normal, small)
}
