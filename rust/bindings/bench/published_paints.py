"""BRDFs of real paints published by others as parameter tables, and the paper's grid.

Used by the scipy benchmark (fit_vs_scipy.py) and by the preset generator
(rust/core/presets/make_presets.py). Numbers copied verbatim; provenance and caveats in
real_paints_sources.md.
- [Gunther2005] multi-lobe Cook–Torrance fits of 8 car paints, as LuxRender's `carpaint` material
  ships them (LuxRender/Lux materials/carpaint.h), in LuxRender's Cook–Torrance form:
  f = Kd/π + Σ Ks_i D_i G F_i / (π cos θi cos θo), Blinn D with exponent e = 2π/m² − 1,
  V-groove G, Schlick F with F0 = R_i.
- [Low2012] ABC fits of MERL metallic and pearl paints (jdupuy/dj_brdf, dj_brdf.h, abc::s_data,
  commit 242e9bad1dfe10af8edb63242156500bc3268ecc):
  f = kD/π + F(cos θd; η) A/(1 + B(1 − n·h))^C G / (π cos θi cos θo).
"""

import math

import numpy as np

PI = math.pi

GUNTHER = {  # name: Kd, Ks1, Ks2, Ks3, (R1, R2, R3), (M1, M2, M3)
    "ford-f8": ((0.0012, 0.0015, 0.0018), (0.0049, 0.0076, 0.0120), (0.0100, 0.0130, 0.0180), (0.0070, 0.0065, 0.0077), (0.15, 0.087, 0.9), (0.32, 0.11, 0.013)),
    "polaris-silber": ((0.055, 0.063, 0.071), (0.065, 0.082, 0.088), (0.11, 0.11, 0.13), (0.008, 0.013, 0.015), (1.0, 0.92, 0.9), (0.38, 0.17, 0.013)),
    "opel-titan": ((0.011, 0.013, 0.015), (0.057, 0.066, 0.078), (0.11, 0.12, 0.13), (0.0095, 0.014, 0.016), (0.85, 0.86, 0.9), (0.38, 0.17, 0.014)),
    "bmw339": ((0.012, 0.015, 0.016), (0.062, 0.076, 0.080), (0.11, 0.12, 0.12), (0.0083, 0.015, 0.016), (0.92, 0.87, 0.9), (0.39, 0.17, 0.013)),
    "2k-acrylack": ((0.42, 0.32, 0.10), (0.0, 0.0, 0.0), (0.028, 0.026, 0.006), (0.017, 0.0075, 0.0041), (1.0, 0.9, 0.17), (0.88, 0.80, 0.015)),
    "white": ((0.61, 0.63, 0.55), (2.6e-06, 0.00031, 3.1e-08), (0.013, 0.011, 0.0083), (0.049, 0.042, 0.037), (0.049, 0.45, 0.17), (1.0, 0.15, 0.015)),
    "blue": ((0.0079, 0.023, 0.10), (0.0011, 0.0015, 0.0019), (0.025, 0.030, 0.043), (0.059, 0.074, 0.082), (1.0, 0.094, 0.17), (0.15, 0.043, 0.020)),
    "blue-matte": ((0.0099, 0.036, 0.12), (0.0032, 0.0045, 0.0059), (0.18, 0.23, 0.28), (0.040, 0.049, 0.051), (1.0, 0.046, 0.17), (0.16, 0.075, 0.034)),
}

LOW_ABC = {  # name: kD, A, B, C, eta
    "merl-blue-metallic-paint": ((0.003770, 0.001030, 0.009177), (0.495104, 0.469843, 1.097868), 48.572060, 1.702520, 9.024582),
    "merl-gold-metallic-paint": ((0.009164, 0.005649, 0.000424), (1.685630, 1.147257, 0.418757), 53.738525, 1.511730, 9.031934),
    "merl-green-metallic-paint": ((0.0, 0.027206, 0.035274), (0.983370, 1.731232, 1.827718), 43.999603, 2.172307, 3.235001),
    "merl-silver-metallic-paint": ((0.000342, 0.000025, 0.002221), (2.419921, 2.373467, 2.319122), 58.200935, 1.718832, 9.073233),
    "merl-silver-metallic-paint2": ((0.036282, 0.048095, 0.055908), (1.964917, 1.771562, 1.583858), 84.018394, 1.141540, 8.961876),
    "merl-pearl-paint": ((0.181452, 0.162150, 0.136895), (0.843725, 0.714731, 0.493903), 30.882542, 1.941556, 9.303603),
    "merl-red-metallic-paint": ((0.0, 0.0, 0.0), (2077.145508, 423.511139, 278.621643), 161943.781250, 1.015078, 2.346517),
}

SIGMA = [0.0, 10.0, 20.0, 30.0, 45.0, 60.0, 90.0]
PHI = [0.0, 45.0, 90.0, 135.0, 180.0]
THETA = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 15, 20, 25, 30, 35, 40, 45, 50, 55, 60, 65, 70, 75, 80, 85, 90, 180]


def grid():
    """Valid directions of the paper's grid (README "The model, and where it deviates from the paper": conventions)."""
    rows = []
    for s in SIGMA:
        for p in PHI:
            for t in THETA:
                ss, cs = math.sin(math.radians(s)), math.cos(math.radians(s))
                st, ct = math.sin(math.radians(t)), math.cos(math.radians(t))
                sp, cp = math.sin(math.radians(p)), math.cos(math.radians(p))
                wi = (ss, 0.0, cs)
                wo = (-ct * ss + st * cp * cs, st * sp, ct * cs + st * cp * ss)
                if wi[2] > 1e-9 and wo[2] > 1e-9:
                    rows.append((s, t, p, wi, wo))
    return rows


def fresnel(c, eta):
    c = np.clip(c, 0.0, 1.0)
    s2 = (1.0 - c * c) / (eta * eta)
    ct = np.sqrt(np.maximum(1.0 - s2, 0.0))
    rs = (c - eta * ct) / (c + eta * ct)
    rp = (eta * c - ct) / (eta * c + ct)
    return 0.5 * (rs * rs + rp * rp), ct


def halfvec(wi, wo):
    h = wi + wo
    return h / np.linalg.norm(h, axis=1, keepdims=True)


def cook_torrance_gunther(wi, wo, kd, ks, r0, m):
    h = halfvec(wi, wo)
    nh, ni, no, oh = h[:, 2], wi[:, 2], wo[:, 2], np.sum(wo * h, axis=1)
    ih = np.sum(wi * h, axis=1)
    g = np.minimum(1.0, np.minimum(2 * nh * no / oh, 2 * nh * ni / oh))
    f = np.tile(np.array(kd) / PI, (len(wi), 1))
    for lobe in range(3):
        e = 2 * PI / m[lobe] ** 2 - 1
        d = (e + 2) / (2 * PI) * nh**e
        fr = r0[lobe] + (1 - r0[lobe]) * (1 - ih) ** 5
        spec = d * g * fr / (PI * ni * no)
        f += np.outer(spec, ks[lobe])
    return f


def abc_low(wi, wo, kd, a, b, c, eta):
    h = halfvec(wi, wo)
    nh, ni, no = h[:, 2], wi[:, 2], wo[:, 2]
    ih, oh = np.sum(wi * h, axis=1), np.sum(wo * h, axis=1)
    g = np.minimum(np.minimum(1.0, 2 * nh * ni / ih), np.minimum(1.0, 2 * nh * no / oh))
    fr, _ = fresnel(ih, eta)
    d = 1.0 / (1.0 + b * (1.0 - nh)) ** c
    spec = fr * d * g / (PI * ni * no)
    return np.tile(np.array(kd) / PI, (len(wi), 1)) + np.outer(spec, a)




def gonio(n_random=2000, n_plane=700, max_deg=70.0, seed=1):
    """A gonio-photometer's sampling rather than a grid about the mirror direction: `n_random`
    pairs of directions uniform in solid angle up to `max_deg` from the normal, and `n_plane`
    pairs in the plane of incidence (light 0–max_deg, viewer ±max_deg), at random (seeded).
    Returns (wi, wo), n×3 arrays. Few samples fall near a sharp lobe's peak (about 1 % within
    1.2° of the mirror direction), as on a real instrument's measurement."""
    rng = np.random.default_rng(seed)

    def dirs(n):
        c = 1.0 - rng.uniform(0.0, 1.0 - math.cos(math.radians(max_deg)), n)
        ph = rng.uniform(0.0, 2.0 * PI, n)
        s = np.sqrt(1.0 - c * c)
        return np.stack([s * np.cos(ph), s * np.sin(ph), c], 1)

    wi, wo = dirs(n_random), dirs(n_random)
    ti = np.radians(rng.uniform(0.0, max_deg, n_plane))
    to = np.radians(rng.uniform(-max_deg, max_deg, n_plane))
    zero = np.zeros(n_plane)
    wi = np.vstack([wi, np.stack([np.sin(ti), zero, np.cos(ti)], 1)])
    wo = np.vstack([wo, np.stack([np.sin(to), zero, np.cos(to)], 1)])
    return np.ascontiguousarray(wi), np.ascontiguousarray(wo)


def sample(name, wi, wo):
    """The published BRDF of paint `name` at directions wi, wo (n×3 arrays), n×3 RGB (1/sr)."""
    if name in GUNTHER:
        v = GUNTHER[name]
        return cook_torrance_gunther(wi, wo, v[0], v[1:4], v[4], v[5])
    return abc_low(wi, wo, *LOW_ABC[name])
