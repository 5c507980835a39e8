"""Benchmark: a paint's standard exports end to end in real Blender (the bpy module), per preset:
the fit of the OpenPBR and UsdPreviewSurface parameters (the core, both side by side, the
material table included) and the MaterialX and USD files written with their stated error
(README "Exports"; target ≤ 0.5 s a paint). Prints the median of 5 runs.
Run: .venv/bin/python blender_tests/bench_export.py   (make bench runs it)"""

import os
import statistics
import sys
import tempfile
import time

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="flakelab_bench_"))
import bpy
import addon_utils

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    prefs = bpy.context.preferences.extensions
    prefs.repos.new(name="flakelab_src", module="flakelab_src", custom_directory=os.path.join(ROOT, "addon"), source="USER")
    addon_utils.enable("bl_ext.flakelab_src.flakelab", default_set=True)
    import flakelab
    from bl_ext.flakelab_src.flakelab import exports

    out = tempfile.mkdtemp(prefix="flakelab_bench_export_")
    print(f"Blender {bpy.app.version_string}, {os.cpu_count()} cores; medians of 5")
    for name in flakelab.preset_names():
        text = flakelab._native.preset(name)
        fits, totals = [], []
        for _ in range(5):
            t0 = time.perf_counter()
            f = exports.standard_parameters(text)
            t1 = time.perf_counter()
            exports.write_materialx(text, os.path.join(out, f"{name}.mtlx"), f["openpbr"]["error"], f["openpbr"]["parameters"])
            exports.write_usd(text, os.path.join(out, f"{name}.usda"), f["usd_preview_surface"]["error"], f["usd_preview_surface"]["parameters"])
            fits.append(t1 - t0)
            totals.append(time.perf_counter() - t0)
        print(f"  {name:<20} fit {statistics.median(fits) * 1e3:5.0f} ms, export (fit + both files) {statistics.median(totals) * 1e3:5.0f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
