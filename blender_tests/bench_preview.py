"""Benchmark: the exact preview in real Blender (the bpy module) on the
default scene's four views at 640×480 — the one-time pass per view (traced by the core; then
loaded and the first frame shown), a frame of the core (the
scene's rig: 3 area lights + 16 environment directions; and the 3 area lights alone), memory
per loaded view and per cached file, and a slider move → paint, material and preview image
updated, end to end. Prints medians. The core's own criterion bench (`cargo bench --bench
preview`) times the worst case, every pixel paint.
Run: .venv/bin/python blender_tests/bench_preview.py   (make bench runs it)"""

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
    from bl_ext.flakelab_src.flakelab import paint as paint_ops, preview, scene as default_scene

    tmp = tempfile.mkdtemp(prefix="flakelab_bench_preview_")
    preview.cache_dir = lambda: tmp
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 640, 480
    mat = bpy.data.materials.new("Paint")
    built = default_scene.build(scene, mat)
    paint_ops.set_paint_text(mat, flakelab._native.preset("blue-metallic"))
    text = mat.flakelab.paint_json
    print(f"Blender {bpy.app.version_string}, {os.cpu_count()} cores; 640×480; medians over 30 frames")
    for view, cam in built["cameras"].items():
        t0 = time.perf_counter()
        _, summary = preview.render_pass(scene, cam, mat, view, (640, 480))
        t_pass = time.perf_counter() - t0
        t0 = time.perf_counter()
        preview.refresh(bpy.context, mat, cam, 100)
        t_show = time.perf_counter() - t0
        pv = preview.state.loaded[preview.cache_path(view)]
        frames = {}
        for sparkle in (False, True):
            ts = []
            for k in range(30):
                t = time.perf_counter()
                pv.shade_linear(text, sparkle=sparkle)
                ts.append(time.perf_counter() - t)
            frames[sparkle] = statistics.median(ts)
        t = time.perf_counter()
        flakelab._native.Preview(preview.cache_path(view))
        t_load = time.perf_counter() - t
        size = os.path.getsize(preview.cache_path(view))
        print(f"  {view:<14} pass {t_pass:5.1f} s ({summary['tracer']}), loaded and shown {t_show:4.1f} s, {pv.paint_pixels:6d} paint px, 19 lights: frame {frames[False] * 1e3:5.1f} ms "
              f"(sparkle {frames[True] * 1e3:5.1f} ms); loaded {pv.memory_bytes / 1e6:5.1f} MB, file {size / 1e6:5.1f} MB, read {t_load * 1e3:4.0f} ms")
    # A slider move, end to end: design move + material + preview image, in the view shown last.
    for view in ("three_quarter", "close_up"):
        preview.refresh(bpy.context, mat, built["cameras"][view], 100)
        for name in ("shade_hue", "glitter_spread", "gloss_spread"):
            x = getattr(mat.flakelab, name)
            times = []
            for k in range(20):
                t0 = time.perf_counter()
                setattr(mat.flakelab, name, x * (1.02 if k % 2 else 0.98))
                times.append(time.perf_counter() - t0)
            print(f"  slider {name:<15} in {view:<14} → paint, material and preview image updated: {statistics.median(times) * 1e3:5.1f} ms "
                  f"(preview shading {preview.state.shade_seconds * 1e3:4.1f} ms, image {1e3 * (preview.state.total_seconds - preview.state.shade_seconds):4.1f} ms)")
    # The rig without the environment: 3 area lights + the sky switched off.
    bg = next(n for n in scene.world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
    bg.inputs[0].default_value = (0, 0, 0, 1)
    preview.state.dirty = True
    preview.refresh(bpy.context, mat, built["cameras"]["three_quarter"], 100)
    pv = preview.state.loaded[preview.cache_path("three_quarter")]
    ts = []
    for k in range(30):
        t = time.perf_counter()
        pv.shade_linear(text)
        ts.append(time.perf_counter() - t)
    print(f"  three_quarter with the 3 area lights only: frame {statistics.median(ts) * 1e3:5.2f} ms ({pv.paint_pixels} paint px)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
