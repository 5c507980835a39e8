//! The lights of the core's pass ([`super`]): Cycles' area, point and sun lights and the
//! environment's directions, their unshadowed irradiance in closed form, and their shadows as a
//! ratio over stratified shadow rays (the formulas are in the module above's documentation).

use serde::Deserialize;
use std::f64::consts::PI;

/// A light as the tracer needs it: where, how large and how strong (Blender's power, colour
/// included).
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Source {
    /// Centre, the two full edge vectors (world), the unit emission direction, ellipse or not.
    Area {
        position: [f64; 3],
        u: [f64; 3],
        v: [f64; 3],
        normal: [f64; 3],
        ellipse: bool,
        strength: [f64; 3],
    },
    Point {
        position: [f64; 3],
        radius: f64,
        strength: [f64; 3],
    },
    /// Unit vector towards the sun, full angular diameter (radians), irradiance at normal incidence.
    Sun {
        direction: [f64; 3],
        angle: f64,
        strength: [f64; 3],
    },
}

pub(super) type V3 = [f64; 3];

pub(super) fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
pub(super) fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
pub(super) fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
pub(super) fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
pub(super) fn cross(a: V3, b: V3) -> V3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
pub(super) fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}
pub(super) fn unit(a: V3) -> V3 {
    scale(a, 1.0 / norm(a))
}
pub(super) fn f32s(a: V3) -> [f32; 3] {
    [a[0] as f32, a[1] as f32, a[2] as f32]
}
pub(super) fn f64s(a: [f32; 3]) -> V3 {
    [a[0] as f64, a[1] as f64, a[2] as f64]
}

/// Two unit vectors completing `n` to an orthonormal frame [Duff2017].
pub(super) fn basis(n: V3) -> (V3, V3) {
    let s = if n[2] >= 0.0 { 1.0 } else { -1.0 };
    let a = -1.0 / (s + n[2]);
    let b = n[0] * n[1] * a;
    ([1.0 + s * n[0] * n[0] * a, s * b, -s * n[0]], [b, s + n[1] * n[1] * a, -n[1]])
}

/// Vertices of the disk or ellipse outline: a 32-gon with the ellipse's area.
const ELLIPSE_SIDES: usize = 32;

/// A light, prepared: its outline (area lights), radiance or intensity, and how to sample it.
pub(super) enum Prepared {
    Area {
        centre: V3,
        u: V3,
        v: V3,
        normal: V3,
        ellipse: bool,
        outline: Vec<V3>,
        radiance: V3,
    },
    Point {
        position: V3,
        radius: f64,
        intensity: V3,
    },
    /// `cap`: an 8 × 8 grid of the cap's directions, for its integral where it straddles a horizon.
    Sun {
        direction: V3,
        half_angle: f64,
        strength: V3,
        frame: (V3, V3),
        cap: Vec<V3>,
    },
}

impl Prepared {
    pub(super) fn new(s: &Source) -> Prepared {
        match s {
            Source::Area { position, u, v, normal, ellipse, strength } => {
                let area = norm(*u) * norm(*v) * if *ellipse { PI / 4.0 } else { 1.0 };
                let outline = if *ellipse {
                    // A regular n-gon inscribed in the unit circle has area n/2 sin(2π/n).
                    let grow = (PI / (ELLIPSE_SIDES as f64 / 2.0 * (2.0 * PI / ELLIPSE_SIDES as f64).sin())).sqrt();
                    (0..ELLIPSE_SIDES)
                        .map(|k| {
                            let a = 2.0 * PI * k as f64 / ELLIPSE_SIDES as f64;
                            add(*position, add(scale(*u, 0.5 * grow * a.cos()), scale(*v, 0.5 * grow * a.sin())))
                        })
                        .collect()
                } else {
                    [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)]
                        .iter()
                        .map(|&(a, b)| add(*position, add(scale(*u, a), scale(*v, b))))
                        .collect()
                };
                let radiance = if area > 0.0 { scale(*strength, 1.0 / (PI * area)) } else { [0.0; 3] };
                Prepared::Area { centre: *position, u: *u, v: *v, normal: unit(*normal), ellipse: *ellipse, outline, radiance }
            }
            Source::Point { position, radius, strength } => {
                Prepared::Point { position: *position, radius: *radius, intensity: scale(*strength, 1.0 / (4.0 * PI)) }
            }
            Source::Sun { direction, angle, strength } => {
                let d = unit(*direction);
                let (frame, half_angle) = (basis(d), 0.5 * angle);
                let k = CAP_GRID;
                let cap = (0..k * k)
                    .map(|i| {
                        cone_direction(d, frame, half_angle.cos(), ((i / k) as f64 + 0.5) / k as f64, ((i % k) as f64 + 0.5) / k as f64)
                    })
                    .collect();
                Prepared::Sun { direction: d, half_angle, strength: *strength, frame, cap }
            }
        }
    }
}

/// Lambert's formula: the irradiance per unit radiance at `p` (normal `n`) of the polygon
/// `outline`, clipped to the half-space above the surface.
pub(super) fn polygon_irradiance(outline: &[V3], p: V3, n: V3) -> f64 {
    let mut clipped: Vec<V3> = Vec::with_capacity(outline.len() + 2);
    let k = outline.len();
    for i in 0..k {
        let (a, b) = (sub(outline[i], p), sub(outline[(i + 1) % k], p));
        let (da, db) = (dot(a, n), dot(b, n));
        if da >= 0.0 {
            clipped.push(a);
        }
        if (da >= 0.0) != (db >= 0.0) {
            let t = da / (da - db);
            clipped.push(add(a, scale(sub(b, a), t)));
        }
    }
    let m = clipped.len();
    if m < 3 {
        return 0.0;
    }
    let mut sum = 0.0;
    for i in 0..m {
        let (a, b) = (clipped[i], clipped[(i + 1) % m]);
        let c = cross(a, b);
        let lc = norm(c);
        if lc <= 0.0 {
            continue;
        }
        let gamma = (dot(a, b) / (norm(a) * norm(b))).clamp(-1.0, 1.0).acos();
        sum += gamma * dot(n, c) / lc;
    }
    0.5 * sum.abs()
}

/// The cap's grid of directions per axis (`cap_irradiance`).
const CAP_GRID: usize = 8;

/// The unshadowed irradiance (per unit strength) of a sun's cap of half-angle `alpha` about `d`
/// on a surface of normal `n`: cos θ where the cap clears the horizon, else its integral over
/// the cap's grid of directions `cap`.
pub(super) fn cap_irradiance(d: V3, cap: &[V3], alpha: f64, n: V3) -> f64 {
    let c = dot(d, n);
    if alpha <= 0.0 || c >= alpha.sin() {
        return c.max(0.0);
    }
    let sum: f64 = cap.iter().map(|w| dot(*w, n).max(0.0)).sum();
    // Mean cos over the cap, times its solid angle 2π(1 − cos α), over the cap's π sin²α.
    sum / cap.len() as f64 * 2.0 * (1.0 - alpha.cos()) / (alpha.sin() * alpha.sin())
}

/// A direction uniform in solid angle within the cone of `cos_a` about `d` for (s, t) ∈ [0, 1)².
pub(super) fn cone_direction(d: V3, (b1, b2): (V3, V3), cos_a: f64, s: f64, t: f64) -> V3 {
    let ct = 1.0 - s * (1.0 - cos_a);
    let st = (1.0 - ct * ct).max(0.0).sqrt();
    let phi = 2.0 * PI * t;
    add(scale(d, ct), add(scale(b1, st * phi.cos()), scale(b2, st * phi.sin())))
}

/// Shirley–Chiu's concentric map of the unit square onto the unit disk.
pub(super) fn concentric(s: f64, t: f64) -> (f64, f64) {
    let (a, b) = (2.0 * s - 1.0, 2.0 * t - 1.0);
    if a == 0.0 && b == 0.0 {
        return (0.0, 0.0);
    }
    let (r, phi) = if a * a > b * b { (a, PI / 4.0 * (b / a)) } else { (b, PI / 2.0 - PI / 4.0 * (a / b)) };
    (r * phi.cos(), r * phi.sin())
}

/// The visible share Σ wⱼVⱼ / Σ wⱼ of `n` shadow rays, `sample(j)` giving ray j's weight,
/// direction and length (None: no weight). The `first` rays are traced first, and where they
/// all agree — every one lit, or every one shadowed — that is the share: a pixel in full light
/// or full shadow costs four rays, not sixteen, and only penumbrae are sampled fully.
fn visible_share(
    n: usize,
    first: &[usize],
    origin: V3,
    sample: impl Fn(usize) -> Option<(f64, V3, f64)>,
    visible: &impl Fn(V3, V3, f64) -> bool,
) -> f64 {
    // (Σ w, Σ w V, rays lit, rays with weight)
    let mut acc = (0.0, 0.0, 0usize, 0usize);
    let trace = |acc: &mut (f64, f64, usize, usize), j: usize| {
        if let Some((w, d, dist)) = sample(j) {
            if w > 0.0 {
                acc.0 += w;
                acc.3 += 1;
                if visible(origin, d, dist) {
                    acc.1 += w;
                    acc.2 += 1;
                }
            }
        }
    };
    let early = first.len() < n;
    if early {
        first.iter().for_each(|&j| trace(&mut acc, j));
    }
    if !early || acc.3 == 0 || (acc.2 != 0 && acc.2 != acc.3) {
        (0..n).filter(|j| !early || !first.contains(j)).for_each(|j| trace(&mut acc, j));
    }
    if acc.0 > 0.0 {
        acc.1 / acc.0
    } else {
        0.0
    }
}

/// Of a k × k grid of strata, four to trace first: one in each quadrant, row and column.
fn grid_first(k: usize) -> [usize; 4] {
    let q = |a: usize| a * k / 4;
    [q(0) + q(1) * k, q(1) + q(3) * k, q(2) + q(0) * k, q(3) + q(2) * k]
}

impl Prepared {
    /// The direction from `p` towards the light's centre.
    pub(super) fn direction(&self, p: V3) -> V3 {
        match self {
            Prepared::Area { centre, .. } => unit(sub(*centre, p)),
            Prepared::Point { position, .. } => unit(sub(*position, p)),
            Prepared::Sun { direction, .. } => *direction,
        }
    }

    /// E₀, the light's irradiance (RGB) at `p` with shading normal `ns`, unshadowed.
    pub(super) fn unshadowed(&self, p: V3, ns: V3) -> V3 {
        match self {
            Prepared::Area { centre, normal, outline, radiance, .. } => {
                if dot(sub(p, *centre), *normal) <= 0.0 {
                    return [0.0; 3];
                }
                scale(*radiance, polygon_irradiance(outline, p, ns))
            }
            Prepared::Point { position, intensity, .. } => {
                let r = sub(*position, p);
                let d = norm(r);
                let c = dot(r, ns) / d;
                if c <= 0.0 {
                    return [0.0; 3];
                }
                scale(*intensity, c / (d * d))
            }
            Prepared::Sun { direction, half_angle, strength, cap, .. } => {
                scale(*strength, cap_irradiance(*direction, cap, *half_angle, ns))
            }
        }
    }

    /// The share of E₀ that is not shadowed at `p` (shading normal `ns`): `m` shadow rays from
    /// `origin` (a square number for area and point lights) tested by `visible(origin,
    /// direction, distance)`, strata shifted by `(r1, r2)`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn share(&self, p: V3, ns: V3, origin: V3, m: usize, r1: f64, r2: f64, visible: &impl Fn(V3, V3, f64) -> bool) -> f64 {
        let k = (m as f64).sqrt().round().max(1.0) as usize;
        let strata = |i: usize| (((i % k) as f64 + r1) / k as f64, ((i / k) as f64 + r2) / k as f64);
        let first = if k >= 4 { grid_first(k) } else { [0; 4] };
        let first: &[usize] = if k >= 4 { &first } else { &[] };
        match self {
            Prepared::Area { centre, u, v, normal, ellipse, .. } => {
                let sample = |i: usize| {
                    let (s, t) = strata(i);
                    let (a, b) = if *ellipse {
                        let (x, y) = concentric(s, t);
                        (0.5 * x, 0.5 * y)
                    } else {
                        (s - 0.5, t - 0.5)
                    };
                    let r = sub(add(*centre, add(scale(*u, a), scale(*v, b))), origin);
                    let d = norm(r);
                    let w = scale(r, 1.0 / d);
                    Some((dot(w, ns).max(0.0) * (-dot(w, *normal)).max(0.0) / (d * d), w, d))
                };
                visible_share(k * k, first, origin, sample, visible)
            }
            Prepared::Point { position, radius, .. } => {
                let (b1, b2) = basis(unit(sub(*position, p)));
                let sample = |i: usize| {
                    let (s, t) = strata(i);
                    let (x, y) = concentric(s, t);
                    let rr = sub(add(*position, add(scale(b1, radius * x), scale(b2, radius * y))), origin);
                    let dd = norm(rr);
                    let w = scale(rr, 1.0 / dd);
                    Some((dot(w, ns).max(0.0), w, dd))
                };
                let n = if *radius > 0.0 { k * k } else { 1 };
                visible_share(n, if n > 1 { first } else { &[] }, origin, sample, visible)
            }
            Prepared::Sun { direction, half_angle, frame, .. } => {
                let cos_a = half_angle.cos();
                let n = if *half_angle > 0.0 { m.max(1) } else { 1 };
                let sample = |i: usize| {
                    // A 1-D stratification of the cap's rings, the azimuth by the golden ratio.
                    let s = (i as f64 + r1) / n as f64;
                    let t = (r2 + i as f64 * 0.618_033_988_749_895).fract();
                    let w = cone_direction(*direction, *frame, cos_a, s, t);
                    Some((dot(w, ns).max(0.0), w, 1e30))
                };
                let first = [0, n / 2];
                visible_share(n, if n >= 4 { &first } else { &[] }, origin, sample, visible)
            }
        }
    }
}
