"""The default fit against scipy `least_squares` fits of the same model (a_eff per channel, η
within the binder limits 1.40–1.60, w, and as many flake populations as the default fit found, each
with ln δ and R per channel) from random starts, on BRDFs of real car paints published by others
as parameter tables, sampled on the paper's grid (Sect. 8.1).

Sources (numbers copied verbatim; provenance and caveats in real_paints_sources.md):
- [Gunther2005] multi-lobe Cook–Torrance fits of 8 car paints, as LuxRender's `carpaint` material
  ships them (LuxRender/Lux materials/carpaint.h).
- [Low2012] ABC fits of MERL metallic and pearl paints (jdupuy/dj_brdf, abc::s_data).

Prints per paint: the populations, RMS log error of ours and of scipy's best start, the time of
ours (the fastest of batches of 10, run between scipy's runs) and of one scipy start (the median
over the starts, each the fastest of 3 runs), and the speed ratio. scipy is a benchmark dependency
only (`make bench` installs it). Arguments: the names of paints to run (default: all).
Run: .venv/bin/python rust/bindings/bench/fit_vs_scipy.py [PAINT ...]
"""

import math
import os
import sys
import tempfile
import time

import numpy as np
from scipy.optimize import least_squares

import flakelab

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from published_paints import GUNTHER, LOW_ABC, PI, abc_low, cook_torrance_gunther, fresnel, grid


def flakelab_model(p, wi, wo):
    """The model of rust/core/src/model.rs (Eq. 1 with the README's deviations, P(β) a mixture of
    populations), for scipy: p = a_eff (3), η, ln w, then per population ln δ_k, R_k (3)."""
    a, eta, w = p[0:3], p[3], math.exp(p[4])
    cos_spec = -wi[:, 0] * wo[:, 0] - wi[:, 1] * wo[:, 1] + wi[:, 2] * wo[:, 2]
    cos_d = np.sqrt(np.maximum(0.5 * (1 + np.sum(wi * wo, axis=1)), 0))
    r_gloss, _ = fresnel(cos_d, eta)
    rs, cs = fresnel(wi[:, 2], eta)
    rt, ct = fresnel(wo[:, 2], eta)
    t = (1 - rs) * (1 - rt)
    hx, hy, hz = (wi[:, 0] + wo[:, 0]) / eta, (wi[:, 1] + wo[:, 1]) / eta, cs + ct
    cos_beta = hz / np.sqrt(hx * hx + hy * hy + hz * hz)
    gloss = r_gloss * np.exp((cos_spec - 1) / w**2) / (2 * PI * w**2)
    f = t / (4 * eta * eta * cs * ct)
    out = gloss[:, None] + np.outer(t / PI, a)
    for k in range((len(p) - 5) // 4):
        delta, r = math.exp(p[5 + 4 * k]), p[6 + 4 * k : 9 + 4 * k]
        pb = np.exp((cos_beta - 1) / delta) / (2 * PI * delta * -math.expm1(-1 / delta))
        out += np.outer(f * pb, r)
    return out


def bounds(k):
    """The default fit's bounds (rust/core/src/fit/mixture.rs) for k populations."""
    lo = [0, 0, 0, 1.40, math.log(1e-3)] + [-11.5, 0, 0, 0] * k
    hi = [5, 5, 5, 1.60, math.log(0.5)] + [-1.661, 0.999, 0.999, 0.999] * k
    return np.array(lo, dtype=float), np.array(hi, dtype=float)


def params_of(paint):
    """The default fit's paint as the parameter vector of `flakelab_model`, and its populations."""
    e = paint["effective"]
    pops = paint["fit"].get("populations") or [{"spread_deg": math.degrees(math.sqrt(e["delta"])), "r_eff": e["r_eff"]}]
    p = list(e["a_eff"]) + [e["eta"], math.log(e["w"])]
    for q in pops:
        p += [math.log(math.radians(q["spread_deg"]) ** 2)] + list(q["r_eff"])
    return np.array(p), len(pops)


def scipy_fit(wi, wo, y, eps, k, between, starts=8, seed=1):
    rng = np.random.default_rng(seed)
    ly = np.log(y + eps)
    lo, hi = bounds(k)

    def res(p):
        return (np.log(flakelab_model(p, wi, wo) + eps) - ly).ravel()

    results = []
    for _ in range(starts):
        # Random starts within realistic ranges (a_eff, η, w, and per population √δ, R).
        p0 = [*rng.uniform(0.01, 0.6, 3), rng.uniform(1.40, 1.60), math.log(rng.uniform(0.01, 0.15))]
        for sd in np.sort(rng.uniform(0.5, 20.0, k)):
            p0 += [math.log(math.radians(sd) ** 2), *rng.uniform(0.01, 0.3, 3)]
        p0 = np.clip(np.array(p0), lo + 1e-9, hi - 1e-9)
        # Each start timed three times, the fastest kept (a shared machine's noise only adds time).
        best = math.inf
        for _ in range(3):
            between()  # a batch of ours between scipy's runs: both timed over the same seconds
            t0 = time.perf_counter()
            sol = least_squares(res, p0, bounds=(lo, hi), method="trf", x_scale="jac", max_nfev=2000)
            best = min(best, time.perf_counter() - t0)
        results.append((sol, best))
    return results


def main():
    rows = grid()
    wi = np.array([r[3] for r in rows])
    wo = np.array([r[4] for r in rows])
    paints = {k: cook_torrance_gunther(wi, wo, *v[:1], v[1:4], v[4], v[5]) for k, v in GUNTHER.items()}
    paints.update({k: abc_low(wi, wo, *v) for k, v in LOW_ABC.items()})
    tmp = tempfile.mkdtemp(prefix="flakelab_bench_")
    # Our model in numpy must be the core's model: check at the grid for one paint.
    ref = flakelab.fit_samples(wi, wo, np.ascontiguousarray(paints["polaris-silber"]))  # three populations
    p, _ = params_of(ref)
    core = np.array(flakelab.brdf(ref, wi.tolist(), wo.tolist()))
    assert np.max(np.abs(flakelab_model(p, wi, wo) / core - 1)) < 1e-9, "numpy model differs from the core"
    chosen = sys.argv[1:] or list(paints)

    import scipy

    # scipy's time depends on NumPy's speed on small arrays (NumPy 2 is ~1.5× faster here than
    # the 1.26 that Blender 4.5's bpy pins): the versions are part of the result.
    print(f"NumPy {np.__version__}, SciPy {scipy.__version__}, Python {sys.version.split()[0]}")
    print(f"{len(rows)} samples per paint (paper grid, Sect. 8.1); RMS log error (lower is better) and time")
    print(f"{'paint':<30} {'pops':>4} {'ours':>8} {'scipy best':>10} {'ours ms':>8} {'scipy 1 start ms':>16} {'speed-up':>9}")
    worse, ratios = [], []
    for name in chosen:
        vals = paints[name]
        path = os.path.join(tmp, name + ".csv")
        with open(path, "w") as f:
            f.write(f"# {name} sampled on the paper grid\nsigma_deg,theta_deg,phi_deg,r,g,b\n")
            for (s, t, ph, _, _), v in zip(rows, vals):
                f.write(f"{s},{t},{ph},{float(v[0])!r},{float(v[1])!r},{float(v[2])!r}\n")
        ours = flakelab.fit(path)  # the file path: parse, fit, report (checked equal below)
        # Time the fit on the data in memory, as scipy's is (the arrays are passed as float64 buffers).
        wl, ol, vl = (np.ascontiguousarray(a, dtype=np.float64) for a in (wi, wo, vals))
        # The fastest batch of 10 fits, the batches run between scipy's runs (this machine's
        # speed drifts over seconds: both sides are timed in the same stretch of time).
        ours_s = [math.inf]

        def batch():
            t0 = time.perf_counter()
            for _ in range(10):
                mem = flakelab.fit_samples(wl, ol, vl)
            ours_s[0] = min(ours_s[0], (time.perf_counter() - t0) / 10)
            assert mem["effective"] == ours["effective"], "in-memory and file fits differ"

        eps = ours["fit"]["log_floor"]
        _, k = params_of(ours)
        results = scipy_fit(wi, wo, vals, eps, k, batch)
        ours_s = ours_s[0]
        best = min(results, key=lambda r: r[0].cost)[0]
        sc_rms = math.sqrt(np.mean((np.log(flakelab_model(best.x, wi, wo) + eps) - np.log(vals + eps)) ** 2))
        one = float(np.median([r[1] for r in results]))
        print(f"{name:<30} {k:>4} {ours['fit']['log_rms']:8.4f} {sc_rms:10.4f} {ours_s * 1e3:8.2f} {one * 1e3:16.1f} {one / ours_s:8.0f}×")
        ratios.append((one / ours_s, name))
        if ours["fit"]["log_rms"] > sc_rms * (1 + 1e-3):
            worse.append(name)
    print("ours at least as good as the scipy multistart (to 0.1 %) on every paint" if not worse else f"scipy better on: {worse}")
    lo, lo_name = min(ratios)
    med = float(np.median([r for r, _ in ratios]))
    print(f"speed-up over one scipy start: slowest {lo:.0f}× ({lo_name}), median {med:.0f}× (target ≥ 100×: {'met' if lo >= 100 else 'NOT met'})")
    return 0 if not worse else 1


if __name__ == "__main__":
    sys.exit(main())
