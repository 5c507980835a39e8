"""Benchmark: render time per predefined view at 640×480 with the Flakelab
material, and the same scene with a plain Principled BSDF (coated metallic) at the same settings;
the ratio is the cost of our material (aim ≤ 1.3).
Run: .venv/bin/python blender_tests/bench_render.py [SAMPLES [PRESET]]   (make bench runs it; PRESET default
silver-metallic, whose gloss lobe is mirror-centred at 10 of the 32 view angles; blue-metallic at 31)"""

import os
import sys
import tempfile
import time

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="flakelab_bench_"))
import bpy
import addon_utils

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main(samples, preset_name):
    prefs = bpy.context.preferences.extensions
    prefs.repos.new(name="flakelab_src", module="flakelab_src", custom_directory=os.path.join(ROOT, "addon"), source="USER")
    addon_utils.enable("bl_ext.flakelab_src.flakelab", default_set=True)
    import flakelab
    from bl_ext.flakelab_src.flakelab import paint as paint_ops
    from bl_ext.flakelab_src.flakelab import scene as default_scene

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    ours = bpy.data.materials.new("Flakelab")
    built = default_scene.build(scene, ours)
    paint_ops.set_paint_text(ours, flakelab._native.preset(preset_name))
    plain = bpy.data.materials.new("Principled")
    if bpy.app.version < (5, 0, 0):
        plain.use_nodes = True
    bsdf = next(n for n in plain.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    ins = {s.identifier: s for s in bsdf.inputs}
    ins["Base Color"].default_value = (0.5, 0.52, 0.55, 1)
    ins["Metallic"].default_value = 0.5
    ins["Roughness"].default_value = 0.3
    ins["Coat Weight"].default_value = 1.0
    ins["Coat Roughness"].default_value = 0.05
    default_scene.configure_render(scene, 640, 480, samples)
    out = tempfile.mkdtemp()
    print(f"Blender {bpy.app.version_string}, Cycles CPU, 640×480, {samples} samples, denoising {scene.cycles.use_denoising}")
    totals = {"flakelab": 0.0, "principled": 0.0}
    for view, cam in built["cameras"].items():
        scene.camera = cam
        row = []
        for label, mat in (("flakelab", ours), ("principled", plain)):
            for o in built["paint"]:
                o.data.materials[0] = mat
            scene.render.filepath = os.path.join(out, f"{view}_{label}.png")
            t0 = time.perf_counter()
            bpy.ops.render.render(write_still=True)
            s = time.perf_counter() - t0
            totals[label] += s
            row.append(s)
        print(f"  {view:<14} flakelab {row[0]:6.2f} s   principled {row[1]:6.2f} s   ratio {row[0] / row[1]:.2f}")
    print(f"  all views      flakelab {totals['flakelab']:6.2f} s   principled {totals['principled']:6.2f} s   ratio {totals['flakelab'] / totals['principled']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1]) if len(sys.argv) > 1 else 32, sys.argv[2] if len(sys.argv) > 2 else "silver-metallic"))
