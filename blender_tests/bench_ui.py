"""Benchmark: slider change → paint and material updated, and the panel's
draw, in real Blender (the bpy module). Prints medians over repeated moves.
Run: .venv/bin/python blender_tests/bench_ui.py   (make bench runs it)"""

import os
import statistics
import sys
import tempfile
import time

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="flakelab_bench_"))
import bpy
import addon_utils

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class StubLayout:
    """Records what the panel draws (Blender's own UI drawing is not part of this number)."""

    def __init__(self):
        self.calls = 0
        self.alert = False

    def __getattr__(self, name):
        def call(*args, **kwargs):
            self.calls += 1
            return self

        return call

    def panel(self, idname, default_closed=False):
        self.calls += 1
        return self, self


def main():
    prefs = bpy.context.preferences.extensions
    prefs.repos.new(name="flakelab_src", module="flakelab_src", custom_directory=os.path.join(ROOT, "addon"), source="USER")
    addon_utils.enable("bl_ext.flakelab_src.flakelab", default_set=True)
    import flakelab
    from bl_ext.flakelab_src.flakelab import paint as paint_ops
    from bl_ext.flakelab_src.flakelab import panels

    bpy.ops.wm.read_homefile(use_empty=True)
    mesh = bpy.data.meshes.new("panel")
    obj = bpy.data.objects.new("panel", mesh)
    bpy.context.scene.collection.objects.link(obj)
    mat = bpy.data.materials.new("Paint")
    mesh.materials.append(mat)
    print(f"Blender {bpy.app.version_string}; medians over 40 moves each")
    # Two presets, and Polaris Silber as the default fit finds it (a sharp flake population: the
    # material's fourth lobe, README "The paint material").
    with open(os.path.join(ROOT, "blender_tests", "data", "polaris-silber-fit.json")) as f:
        paints = [(p, flakelab._native.preset(p)) for p in ("silver-metallic", "white-pearl")] + [("polaris-fit", f.read())]
    for preset, text in paints:
        paint_ops.set_paint_text(mat, text)
        for name in ("glitter_spread", "shade_hue", "glitter_intensity", "sparkle_size"):
            x = getattr(mat.flakelab, name)
            times, core_times = [], []
            for k in range(40):
                t0 = time.perf_counter()
                setattr(mat.flakelab, name, x * (1.02 if k % 2 else 0.98))
                times.append(time.perf_counter() - t0)
                core_times.append(paint_ops.last_move_seconds)
            print(f"  {preset:<16} slider {name:<18} → paint + material updated: {statistics.median(times) * 1e3:6.2f} ms")
        state = mat.flakelab

        class Ctx:
            material = mat
            scene = bpy.context.scene

        class Holder:
            layout = None

        p = Holder()
        draws = []
        for _ in range(40):
            p.layout = StubLayout()
            t0 = time.perf_counter()
            panels.FLAKELAB_PT_paint.draw(p, Ctx)
            draws.append(time.perf_counter() - t0)
        print(f"  {preset:<16} panel draw (the add-on's Python; {p.layout.calls} layout calls): {statistics.median(draws) * 1e3:6.2f} ms")
        assert state.paint_json
    return 0


if __name__ == "__main__":
    sys.exit(main())
