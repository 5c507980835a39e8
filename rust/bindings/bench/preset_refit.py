"""What refitting the presets with the default fit (flake populations, η in the binder limits)
would do: per preset, the fit's RMS log error and η, the composition's flake kind, and the table
material's ΔE00 against the model (median / p95 over the core's in-plane fidelity sweep and its
out-of-plane geometries, the ones blender_tests/test_material.py renders, through the core's
reference of Cycles' closures: `material_fidelity`), for the committed preset and for the refit.

Run: .venv/bin/python rust/bindings/bench/preset_refit.py [--write DIR]
(--write DIR also writes each refit as DIR/NAME.json, a paint file that
`cargo run --release -p flakelab-core --example material_fidelity -- --paint FILE` measures in and
out of the plane).
"""

import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "core", "presets"))

import flakelab  # noqa: E402
from flakelab import _native  # noqa: E402
from make_presets import PRESETS  # noqa: E402
from published_paints import grid, sample  # noqa: E402


def main():
    out = sys.argv[sys.argv.index("--write") + 1] if "--write" in sys.argv else None
    if out:
        os.makedirs(out, exist_ok=True)
    rows = grid()
    wi = np.ascontiguousarray([r[3] for r in rows], dtype=np.float64)
    wo = np.ascontiguousarray([r[4] for r in rows], dtype=np.float64)
    out_of_plane = _native.fidelity_geometries_out_of_plane()
    print(f"{'preset':<20} {'':>6} {'log_rms':>8} {'eta':>6} {'flakes':>12}  material ΔE00 median / p95: in plane, out of it")
    for name, (source, _title, _note) in PRESETS.items():
        vals = np.ascontiguousarray(sample(source, wi, wo), dtype=np.float64)
        refit = flakelab.paint_text(flakelab.fit_samples(wi, wo, vals, name=name))
        if out:
            with open(os.path.join(out, f"{name}.json"), "w") as f:
                f.write(refit)
        for label, text in (("now", _native.preset(name)), ("refit", refit)):
            median, p95, _ = _native.material_fidelity(text)
            table, model = _native.material_eval(text, [g[0] for g in out_of_plane], [g[1] for g in out_of_plane])
            median_out, p95_out, _ = _native.delta_e_brdf_stats(table, model)
            p = json.loads(text)
            c = p.get("composition") or {}
            print(f"{name:<20} {label:>6} {p['fit']['log_rms']:8.4f} {p['effective']['eta']:6.3f} {c.get('flake_kind', 'none'):>12}  "
                  f"{median:5.2f} / {p95:5.2f}, {median_out:5.2f} / {p95_out:5.2f}")


if __name__ == "__main__":
    main()
