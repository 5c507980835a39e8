"""Writes the built-in presets (rust/core/presets/*.json) by fitting real paints' published BRDFs.

Each preset is a real paint's BRDF, as published by others as a parameter table
(rust/bindings/bench/published_paints.py; sources in real_paints_sources.md), sampled on the
paper's grid (Sect. 8.1), fitted by Flakelab's default fit with the binder's index held at
η = 1.40, and projected into the manufacturing limits. Why 1.40: with η free the fit runs to
η ≈ 1.20–1.25 on six of these seven paints (the red metallic: 1.39) (their peaks are brighter off the mirror direction,
relative to it, than the Fresnel factor of a real binder allows; README "Presets"), below every
clear coat's index; 1.40 is the manufacturable index nearest to it and fits better than 1.5
(and at 1.5 the pearl's fit needs a substrate albedo above 1). The file records the source, both fits' errors and every projection.

Run: .venv/bin/python rust/core/presets/make_presets.py [--check]
(--check compares with the committed files instead of writing them, numbers to 1e-6 relative;
a test runs it.)
"""

import json
import math
import os
import re
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "bindings", "bench"))

import flakelab  # noqa: E402
from flakelab import _native  # noqa: E402
from published_paints import grid, sample  # noqa: E402

ETA = 1.40

# preset name: (source paint, what a designer calls it, source note)
PRESETS = {
    "silver-metallic": ("polaris-silber", "Silver metallic", "Günther et al. 2005, 'Polaris Silber' (LuxRender carpaint table)"),
    "blue-metallic": ("merl-blue-metallic-paint", "Blue metallic", "MERL blue-metallic-paint, ABC fit of Löw et al. 2012 (dj_brdf)"),
    "red-metallic": ("merl-red-metallic-paint", "Red metallic", "MERL red-metallic-paint, ABC fit of Löw et al. 2012 (dj_brdf)"),
    "white-pearl": ("merl-pearl-paint", "White pearl", "MERL pearl-paint, ABC fit of Löw et al. 2012 (dj_brdf)"),
    "gold-metallic": ("merl-gold-metallic-paint", "Gold metallic", "MERL gold-metallic-paint, ABC fit of Löw et al. 2012 (dj_brdf)"),
    "dark-grey-metallic": ("opel-titan", "Dark grey metallic", "Günther et al. 2005, 'Opel Titan' (LuxRender carpaint table)"),
    "solid-yellow": ("2k-acrylack", "Solid yellow (non-metallic)", "Günther et al. 2005, '2K Acrylack' (LuxRender carpaint table)"),
}


def make(name):
    source, title, note = PRESETS[name]
    rows = grid()
    wi = np.ascontiguousarray([r[3] for r in rows], dtype=np.float64)
    wo = np.ascontiguousarray([r[4] for r in rows], dtype=np.float64)
    vals = np.ascontiguousarray(sample(source, wi, wo), dtype=np.float64)
    # The presets are the one-lobe fits they were made with (flake populations are the default
    # fit since; refitting the presets with them is a separate step).
    free = flakelab.fit_samples(wi, wo, vals, name=name, flakes="single", eta_range=(1.2, 2.2))
    fixed = flakelab.fit_samples(wi, wo, vals, eta=ETA, name=name, flakes="single")
    fixed["provenance"]["input"] = (
        f"preset '{title}': {note}, sampled on the paper's grid ({len(rows)} directions) and fitted with eta fixed at {ETA} "
        f"(RMS log error {fixed['fit']['log_rms']:.4f}; with eta free: {free['fit']['log_rms']:.4f} at eta {free['effective']['eta']:.4f})"
    )
    text, report = _native.design(flakelab.paint_text(fixed), [])
    paint = json.loads(text)
    # The fit report stays: it is the fit of the published paint this preset was made from.
    paint["fit"] = fixed["fit"]
    return flakelab.paint_text(paint), json.loads(report)


NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:e-?\d+)?")


def differ(a, b, path="$"):
    """The first difference between two paint files' JSON beyond the last digits of a number
    (relative 1e-6): the fit's floating-point sums may differ there between builds and CPUs."""
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return f"{path}: keys {sorted(a)} vs {sorted(b)}"
        return next((d for k in a if (d := differ(a[k], b[k], f"{path}.{k}"))), None)
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{path}: {len(a)} vs {len(b)} items"
        return next((d for k, (x, y) in enumerate(zip(a, b)) if (d := differ(x, y, f"{path}[{k}]"))), None)
    close = lambda x, y: abs(x - y) <= 1e-6 * max(abs(x), abs(y)) + 1e-12  # noqa: E731
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return None if close(a, b) else f"{path}: {a!r} vs {b!r}"
    if isinstance(a, str) and isinstance(b, str) and a != b:
        na, nb = NUMBER.findall(a), NUMBER.findall(b)
        if NUMBER.sub("#", a) == NUMBER.sub("#", b) and all(abs(float(x) - float(y)) <= 1e-4 * max(abs(float(x)), abs(float(y))) + 1e-9 for x, y in zip(na, nb)):
            return None
        return f"{path}: {a!r} vs {b!r}"
    return None if a == b else f"{path}: {a!r} vs {b!r}"


def main(argv):
    check = "--check" in argv
    stale = []
    for name in PRESETS:
        text, report = make(name)
        path = os.path.join(HERE, name + ".json")
        if check:
            with open(path, encoding="utf-8") as f:
                committed = f.read()
            if committed != text:
                # A committed flakelab.paint/1 preset is compared as this Flakelab reads it (upgraded).
                d = differ(json.loads(_native.parse_paint(committed, path)), json.loads(text))
                if d:
                    stale.append(f"{name} ({d})")
                else:
                    print(f"{name}: equal to 1e-6 (not byte-identical)")
            continue
        with open(path, "w", encoding="utf-8") as f:
            f.write(text)
        p = json.loads(text)
        e = p["effective"]
        print(f"{name:<20} log_rms {p['fit']['log_rms']:.4f}  a_eff {[round(x, 4) for x in e['a_eff']]}  R_eff {[round(x, 4) for x in e['r_eff']]}  "
              f"√δ {math.degrees(math.sqrt(e['delta'])):.2f}°  w {e['w']:.4f}  projected: {[b['parameter'] for b in report['projected']]}")
    if stale:
        print(f"presets differ from what the generator makes: {stale}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
