"""The default fit (flake populations, η within the binder limits 1.40–1.60) against the fit
before populations (one Gaussian lobe, η searched over 1.2–2.2 where it bought part of the flake
lobe's shape), on BRDFs of real paints published by others as parameter tables (see
published_paints.py and real_paints_sources.md), sampled on the paper's grid (Sect. 8.1) and on a gonio-photometer's sampling (published_paints.gonio:
2 000 random pairs up to 70° and 700 in the plane of incidence, few near the mirror direction).

Prints per paint: the RMS log error of both fits and their ratio, η, the number of flake
populations and their spreads, the total flake reflectance (max over channels), the flakes' kind
and whether a composition exists; then the checks: every paint has a composition and η in
1.40–1.60; new error ≤ 1.2× the old; on the bright Günther metallics (Polaris Silber, Opel Titan,
BMW 339) ≤ 0.7× the old. Exit status 1 if a check fails.
Run: .venv/bin/python rust/bindings/bench/real_paints.py
"""

import os
import sys

import numpy as np

import flakelab

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from published_paints import GUNTHER, LOW_ABC, gonio, grid, sample

BRIGHT = ("polaris-silber", "opel-titan", "bmw339")


def table(label, wi, wo):
    """Fits every published paint at directions wi, wo both ways; prints the table and returns
    the failed checks."""
    native = flakelab._native
    print(f"{label}:")
    print(f"{'paint':<30} {'old':>7} {'new':>7} {'ratio':>6} {'η old':>6} {'η':>6}  {'pops':<22} {'R_eff':>6}  kind         composition")
    failures = []
    for name in list(GUNTHER) + list(LOW_ABC):
        y = np.ascontiguousarray(sample(name, wi, wo), dtype=np.float64)
        old = native.fit_samples(wi.ravel().copy(), wo.ravel().copy(), y.ravel().copy(), flakes="single", eta_range=(1.2, 2.2), name=name)
        new = native.fit_samples(wi.ravel().copy(), wo.ravel().copy(), y.ravel().copy(), name=name)
        e_old, e_new = old["fit"]["log_rms"], new["fit"]["log_rms"]
        eff, comp = new["effective"], new.get("composition")
        pops = new["fit"].get("populations") or [{"spread_deg": eff["delta"] ** 0.5 * 57.29577951308232, "r_eff": eff["r_eff"]}]
        spreads = ", ".join(f"{p['spread_deg']:.1f}°" for p in pops)
        r_total = max(eff["r_eff"])
        kind = comp["flake_kind"] if comp else "-"
        print(
            f"{name:<30} {e_old:7.4f} {e_new:7.4f} {e_new / e_old:6.3f} {old['effective']['eta']:6.3f} {eff['eta']:6.3f}  "
            f"{len(pops)}: {spreads:<19} {r_total:6.3f}  {kind:<12} {'yes' if comp else 'NO: ' + new.get('composition_error', '')}"
        )
        if comp is None:
            failures.append(f"{label}, {name}: no composition ({new.get('composition_error')})")
        if not 1.40 - 1e-9 <= eff["eta"] <= 1.60 + 1e-9:
            failures.append(f"{label}, {name}: η {eff['eta']:.3f} outside 1.40–1.60")
        bound = 0.7 if name in BRIGHT else 1.2
        if e_new > bound * e_old:
            failures.append(f"{label}, {name}: error {e_new:.4f} > {bound}× the old {e_old:.4f}")
    print()
    return failures


def main():
    rows = grid()
    wi = np.array([r[3] for r in rows])
    wo = np.array([r[4] for r in rows])
    failures = table(f"the paper's grid ({len(rows)} directions)", wi, wo)
    gi, go = gonio()
    failures += table(f"a gonio-photometer's sampling ({len(gi)} pairs)", gi, go)
    if failures:
        print("FAILED:\n  " + "\n  ".join(failures))
        return 1
    print("all checks passed: every paint has a composition, η within 1.40–1.60, error ≤ 1.2× the old (≤ 0.7× on the bright metallics)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
