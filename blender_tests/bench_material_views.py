"""Measurement: the Cycles material against the model over the paint pixels of the default scene's
views — per preset and view, ΔE00 median / p95 of the material's closures (the core's reference of
them, which Cycles computes to ΔE00 < 0.03) against the model, both shading the same G-buffer of
the exact preview's pass with the same lights. Every geometry a paint pixel of a predefined view
sees counts as often as it occurs there: the out-of-plane ones included, which the fidelity
sweep of `test_material.py` samples only on a grid. Also prints at how many of the table's view
angles each preset's gloss lobe is mirror-centred and its flake lobes stretched (README "The paint
material").
Run: .venv/bin/python blender_tests/bench_material_views.py [WIDTH HEIGHT]   (default 160 × 120)"""

import math
import os
import sys
import tempfile

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="flakelab_bench_"))
import bpy
import addon_utils
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main(size):
    prefs = bpy.context.preferences.extensions
    prefs.repos.new(name="flakelab_src", module="flakelab_src", custom_directory=os.path.join(ROOT, "addon"), source="USER")
    addon_utils.enable("bl_ext.flakelab_src.flakelab", default_set=True)
    import flakelab
    from bl_ext.flakelab_src.flakelab import paint as paint_ops, preview, scene as default_scene

    native = flakelab._native
    tmp = tempfile.mkdtemp(prefix="flakelab_bench_views_")
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    mat = bpy.data.materials.new("Paint")
    built = default_scene.build(scene, mat)
    paint_ops.set_paint_text(mat, native.preset("silver-metallic"))
    w, h = size
    # One pass per view (positions, normals, lights: the paint does not enter it).
    passes = {}
    for view, cam in built["cameras"].items():
        print(f"pass {view} ({w}×{h}) …", flush=True)
        passes[view], _ = preview.render_pass(scene, cam, mat, view, size, path=os.path.join(tmp, f"{view}.exr"), samples=16, backdrop_samples=4)
    print(f"\nBlender {bpy.app.version_string}; ΔE00 material vs model over each view's paint pixels, median / p95")
    print("(the table's view angles, of 32, whose gloss lobe is mirror-centred / whose flake lobes are stretched)")
    print(f"{'preset':<20} {'lobes':<15}" + "".join(f"{v:>18}" for v in passes))
    for name in native.preset_names():
        text = native.preset(name)
        _, _, px = native.material_table(text)
        # The anisotropy row is the table's last (RGB: gloss, flake, broad): a view angle whose
        # gloss lobe has anisotropy is mirror-centred there, one whose flake lobe has stretched flakes.
        mirror = sum(px[4 * (5 * 32 + k)] != 0.0 for k in range(32))
        stretched = sum(px[4 * (5 * 32 + k) + 1] != 0.0 for k in range(32))
        shape = f"{mirror:2d} / {stretched:2d}"
        cells = []
        for view, path in passes.items():
            mask = np.frombuffer(native.Preview(path).mask(), dtype=np.float32).reshape(h, w) == 1.0
            model = np.frombuffer(native.shade_reference(path, text, "model"), dtype=np.float64).reshape(h, w, 3)
            material = np.frombuffer(native.shade_reference(path, text, "material"), dtype=np.float64).reshape(h, w, 3)
            de = np.array(native.delta_e_brdf((material[mask] / math.pi).tolist(), (model[mask] / math.pi).tolist()))
            cells.append(f"{np.median(de):7.2f} / {np.percentile(de, 95):5.2f}   ")
        print(f"{name:<20} {shape:<15}" + "".join(f"{c:>18}" for c in cells), flush=True)


if __name__ == "__main__":
    sys.exit(main((int(sys.argv[1]), int(sys.argv[2])) if len(sys.argv) > 2 else (160, 120)))
