"""Which gloss lobe lets a physical clear coat (η within the binder limits 1.40–1.60) fit the
published paints better: the model's mirror-centred lobe (Eq. 1), a microfacet lobe over the half
vector (an exponential D normalised as ∫ D cos θh dω = 1, divided by 4 cos σ cos ϑ, with or
without a Smith shadowing term), or a hazy coat (the Fresnel reflection split between a sharp and
a wide mirror-centred lobe, share and width free).

An independent scipy fit, not the core's: for each η on a grid of 5 and each gloss width on a log
grid, the model is linear in a_eff and in the reflectances of fixed exponential flake lobes (12
log-spaced spreads 0.2°–25°, or 10 from the manufacturing limit 1° up), solved per channel by
non-negative least squares under relative weights; the best cell is then polished by scipy
`least_squares` on the log error over η, w (and the haze) and every lobe weight. Prints the RMS
log error and η per paint and form (README "The fit": the real-paints table and its known limit).

Run: .venv/bin/python rust/bindings/bench/gloss_forms.py [PAINT …]   (needs scipy: make bench)
"""

import math
import os
import sys

import numpy as np
from scipy.optimize import least_squares, nnls

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from published_paints import GUNTHER, LOW_ABC, fresnel, grid, sample

PI = math.pi
ROWS = grid()
WI = np.array([r[3] for r in ROWS])
WO = np.array([r[4] for r in ROWS])
ETAS = (1.40, 1.45, 1.50, 1.55, 1.60)
HAZES = tuple((h, wh) for h in (0.1, 0.3, 0.5, 0.7, 0.9) for wh in (0.02, 0.04, 0.08, 0.15, 0.3))


def geometry(eta):
    """Per direction pair: cos Θ, r_η(θd), t_η, f = t_η/(4η² cos σ̄ cos ϑ̄), cos β, and the
    half vector's polar cosine with the polar cosines of wi and wo (README "The model")."""
    cos_spec = -WI[:, 0] * WO[:, 0] - WI[:, 1] * WO[:, 1] + WI[:, 2] * WO[:, 2]
    cos_d = np.sqrt(np.clip(0.5 * (1 + np.sum(WI * WO, 1)), 0, 1))
    r_gloss, _ = fresnel(cos_d, eta)
    r_s, cs_in = fresnel(WI[:, 2], eta)
    r_t, ct_in = fresnel(WO[:, 2], eta)
    t_eta = (1 - r_s) * (1 - r_t)
    tx, ty, hz = WI[:, 0] + WO[:, 0], WI[:, 1] + WO[:, 1], cs_in + ct_in
    h = WI + WO
    h = h / np.linalg.norm(h, axis=1, keepdims=True)
    return {"cos_spec": cos_spec, "r_gloss": r_gloss, "t": t_eta, "f": t_eta * 0.25 / eta**2 / (cs_in * ct_in),
            "cos_beta": hz / np.sqrt((tx * tx + ty * ty) / eta**2 + hz * hz), "nh": h[:, 2], "ci": WI[:, 2], "co": WO[:, 2]}


def lobe(c, d):
    """The exponential flake lobe of disalignment d, normalised over the hemisphere (Eq. 13)."""
    return np.exp((c - 1) / d) / (2 * PI * d * (1 - np.exp(-1 / d)))


def mirror(g, w):
    return np.exp((g["cos_spec"] - 1) / w**2) / (2 * PI * w**2)


def smith(c, alpha):
    """Beckmann's Smith Λ in Walter et al.'s rational form."""
    c = np.clip(c, 1e-6, 1)
    x = c / (alpha * np.maximum(np.sqrt(1 - c * c), 1e-9))
    return np.where(x < 1.6, (1 - 1.259 * x + 0.396 * x * x) / (3.535 * x + 2.181 * x * x), 0.0)


def gloss(g, form, w, haze=None):
    if form == "mirror":
        return g["r_gloss"] * mirror(g, w)
    if form == "haze":
        share, wide = haze
        return g["r_gloss"] * ((1 - share) * mirror(g, w) + share * mirror(g, wide))
    a = w * w
    d = np.exp((g["nh"] - 1) / a) / (2 * PI * (a - a * a * (1 - np.exp(-1 / a))))
    shadow = 1.0
    if form == "microfacet+smith":
        alpha = math.sqrt(2) * w
        shadow = 1 / (1 + smith(g["ci"], alpha) + smith(g["co"], alpha))
    return g["r_gloss"] * d * shadow / (4 * g["ci"] * g["co"])


def basis(g, deltas):
    return np.column_stack([g["t"] / PI] + [g["f"] * lobe(g["cos_beta"], d) for d in deltas])


def fit(y, form, spreads_deg):
    deltas = np.radians(spreads_deg) ** 2
    eps = 1e-6 * y.max()
    hazes = HAZES if form == "haze" else (None,)
    widths = np.geomspace(0.004, 0.2 if form == "haze" else 0.5, 12 if form == "haze" else 30)
    best = None
    for eta in ETAS:
        g = geometry(eta)
        a = basis(g, deltas)
        for w in widths:
            for haze in hazes:
                if haze is not None and haze[1] <= w:
                    continue
                gl = gloss(g, form, w, haze)
                loss, weights = 0.0, []
                for c in range(3):
                    rel = 1 / (y[:, c] + eps)
                    x, _ = nnls(a * rel[:, None], (y[:, c] - gl) * rel)
                    loss += np.sum((np.log(gl + a @ x + eps) - np.log(y[:, c] + eps)) ** 2)
                    weights.append(x)
                if best is None or loss < best[0]:
                    best = (loss, eta, w, haze, np.array(weights))
    _, eta, w, haze, weights = best
    nonlinear = [eta, math.log(w)] + ([haze[0], math.log(haze[1])] if haze else [])
    n = len(nonlinear)
    lo = np.array([1.40, math.log(1e-4)] + ([0.0, math.log(1e-3)] if haze else []) + [0.0] * weights.size)
    hi = np.array([1.60, 0.0] + ([1.0, 0.0] if haze else []) + [np.inf] * weights.size)

    def residual(p):
        g = geometry(p[0])
        gl = gloss(g, form, math.exp(p[1]), (p[2], math.exp(p[3])) if haze else None)
        m = gl[:, None] + basis(g, deltas) @ p[n:].reshape(3, -1).T
        return (np.log(np.maximum(m, 1e-300) + eps) - np.log(y + eps)).ravel()

    p0 = np.clip(np.concatenate([nonlinear, weights.ravel()]), lo + 1e-12, hi - 1e-12)
    r = least_squares(residual, p0, bounds=(lo, hi), method="trf", max_nfev=300)
    return math.sqrt(np.mean(r.fun**2)), r.x[0]


def main():
    names = sys.argv[1:] or list(GUNTHER) + list(LOW_ABC)
    free, limited = np.geomspace(0.2, 25, 12), np.geomspace(1.0, 25, 10)
    forms = (("mirror", free, "mirror, flakes ≥ 0.2°"), ("mirror", limited, "mirror, ≥ 1°"), ("haze", limited, "haze, ≥ 1°"),
             ("microfacet", limited, "microfacet, ≥ 1°"), ("microfacet+smith", limited, "microfacet + Smith, ≥ 1°"))
    print(f"{'paint':<30}" + "".join(f"{label:>28}" for _, _, label in forms))
    for name in names:
        y = sample(name, WI, WO)
        cells = []
        for form, spreads, _ in forms:
            rms, eta = fit(y, form, spreads)
            cells.append(f"{rms:.3f} (η {eta:.2f})")
        print(f"{name:<30}" + "".join(f"{c:>28}" for c in cells), flush=True)


if __name__ == "__main__":
    main()
