//! The environment's reflection at a paint point (`envgloss.rs`, README "Exact preview"): the
//! world along the mirror direction of the view and the share of each lobe that the scene leaves
//! open.

use super::*;

impl Scene<'_> {
    /// The world along the mirror direction of the view at `pt`, per width, times the share of
    /// the lobe that nothing in the scene hides: one ray along the mirror direction for the
    /// narrow widths, and for the wider ones 8 rays spread as the lobe's kernel about it, their
    /// visibility weighed by the world's radiance there (the floor's edge in a flake lobe's
    /// reflection is as soft as the lobe). Rays below the shading normal's horizon do not count:
    /// the lobes' albedo (`envgloss::Albedo`) already leaves that part out.
    pub(super) fn mirror_radiance(&self, pt: &Point, pre: &Prefiltered, rng: &mut SplitMix64) -> [[f32; 3]; WIDTHS.len()] {
        let f = &self.setup.frame;
        let wo = if f.ortho { scale(unit(f.forward), -1.0) } else { unit(sub(f.origin, pt.p)) };
        let c = dot(pt.n, wo);
        let m = unit(sub(scale(pt.n, 2.0 * c), wo));
        if c <= 0.0 {
            return [[0.0; 3]; WIDTHS.len()];
        }
        let origin = add(pt.p, scale(pt.ng, self.offset));
        let open = |d: V3| dot(d, pt.ng) > 0.0 && !self.bvh.occluded(f32s(origin), f32s(d), 0.0, f32::MAX);
        let v_mirror = if open(m) { 1.0 } else { 0.0 };
        // Towards the normal from m (|t| = sin ϑ).
        let t = sub(scale(m, c), pt.n);
        let t = scale(t, -1.0);
        let sin_v = norm(t);
        let turn = rng.uniform() * 2.0 * PI;
        let moments = super::super::envgloss::LobeMoments::shared();
        std::array::from_fn(|k| {
            // The lobe weighs the light by cos σ as well, cut at the horizon: the product's mean
            // direction (from m towards the normal) and its width (`envgloss::LobeMoments`).
            let (bend, w) = moments.at(c, WIDTHS[k]);
            let bend = if sin_v > 1e-9 { bend.min(c.clamp(-1.0, 1.0).acos()) } else { 0.0 };
            let mk = if bend > 0.0 { unit(add(scale(m, bend.cos()), scale(t, bend.sin() / sin_v))) } else { m };
            let v = if w <= 0.03 {
                v_mirror
            } else {
                // A frame about mk.
                let t0 = if mk[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
                let e1 = unit(sub(scale(mk, dot(t0, mk)), t0));
                let e2 = cross(mk, e1);
                let (mut num, mut den) = (0.0, 0.0);
                for j in 0..8 {
                    // Θ ~ Rayleigh(w) by strata of its CDF, φ by the golden angle.
                    let th = (w * (-2.0 * (1.0 - (j as f64 + 0.5) / 8.0).ln()).sqrt()).min(PI);
                    let ph = turn + 2.399_963 * j as f64;
                    let d = unit(add(scale(mk, th.cos()), scale(add(scale(e1, ph.cos()), scale(e2, ph.sin())), th.sin())));
                    if dot(d, pt.n) <= 0.0 {
                        continue;
                    }
                    let y = Rgb(pre.lookup_width(w, d)).luminance().max(1e-12);
                    den += y;
                    if open(d) {
                        num += y;
                    }
                }
                if den > 0.0 {
                    num / den
                } else {
                    v_mirror
                }
            };
            f32s(scale(pre.lookup_width(w, mk), v))
        })
    }
}
