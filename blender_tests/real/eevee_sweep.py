"""Run inside the real Blender binary (a window under Xvfb, Mesa's software OpenGL), the extension
installed: the material's fidelity sweep of `blender_tests/test_material.py` — a flat patch under
one sun of angle 0, black world, orthographic camera, in the plane of incidence and the core's
out-of-plane set — rendered with EEVEE instead of Cycles, ΔE00 of π·BRDF against the model per
preset. Prints one `EEVEE <json>` line per preset, then quits Blender.
Arguments after `--`: the presets (default: all)."""

import json
import math
import os
import sys
import tempfile
import traceback

import addon_utils
import bpy
from mathutils import Vector

flakelab = material = native = None


def load():
    global flakelab, material, native
    addon_utils.enable("bl_ext.user_default.flakelab", default_set=True, handle_error=None)
    import flakelab as fl  # the wheel the extension bundles
    from bl_ext.user_default.flakelab import material as mt

    flakelab, material, native = fl, mt, fl._native


def look_at(obj, target):
    obj.rotation_euler = (Vector(target) - obj.location).normalized().to_track_quat("-Z", "Y").to_euler()


def in_plane():
    out = []
    for s in (0, 15, 30, 45, 60, 75):
        for g in (-15, 15, 25, 45, 75, 110):
            v = s - g
            if abs(v) < 90:
                sr, vr = math.radians(s), math.radians(v)
                out.append(((-math.sin(sr), 0.0, math.cos(sr)), (math.sin(vr), 0.0, math.cos(vr))))
    return out


def percentile(v, p):
    v = sorted(v)
    x = p * (len(v) - 1)
    i = int(x)
    return v[i] if i + 1 >= len(v) else v[i] * (1 - (x - i)) + v[i + 1] * (x - i)


def patch_scene(resolution=4):
    """An empty file holding a 100 m patch with the material "Paint", a camera and a sun of angle 0
    and strength 1, a black world, EEVEE at one sample writing float EXR: (scene, mat, cam, sun, patch)."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    engines = {e.identifier for e in bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items}
    scene.render.engine = "BLENDER_EEVEE_NEXT" if "BLENDER_EEVEE_NEXT" in engines else "BLENDER_EEVEE"
    scene.eevee.taa_render_samples = 1
    scene.render.resolution_x = scene.render.resolution_y = resolution
    scene.view_settings.view_transform = "Standard"
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    world = bpy.data.worlds.new("black")
    world.use_nodes = True
    next(n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground").inputs[0].default_value = (0, 0, 0, 1)
    scene.world = world
    mesh = bpy.data.meshes.new("patch")
    mesh.from_pydata([(-50, -50, 0), (50, -50, 0), (50, 50, 0), (-50, 50, 0)], [], [(0, 1, 2, 3)])
    obj = bpy.data.objects.new("patch", mesh)
    scene.collection.objects.link(obj)
    mat = bpy.data.materials.new("Paint")
    mesh.materials.append(mat)
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    sun.data.energy = 1.0
    sun.data.angle = 0.0
    scene.collection.objects.link(sun)
    return scene, mat, cam, sun, obj


def sweep(presets):
    scene, mat, cam, sun, _ = patch_scene()
    # Orthographic, as the Cycles sweep: the material's EEVEE output reads the view from the camera
    # (EEVEE's Geometry → Incoming is wrong under an orthographic camera). FLAKELAB_EEVEE_CAMERA=persp
    # looks through a 400 mm lens at 10 m instead (the patch's centre within 0.01° of the direction).
    if os.environ.get("FLAKELAB_EEVEE_CAMERA") == "persp":
        cam.data.lens = 400.0
    else:
        cam.data.type = "ORTHO"
        cam.data.ortho_scale = 0.5
    path = os.path.join(tempfile.mkdtemp(prefix="flakelab_eevee_"), "r.exr")
    sets = {"in plane": in_plane(), "out of plane": [tuple(map(tuple, g)) for g in native.fidelity_geometries_out_of_plane()]}
    for name in presets:
        paint = native.preset(name)
        material.apply(mat, flakelab.PaintState.of_text(paint))
        row = {"preset": name, "engine": scene.render.engine}
        for where, geo in sets.items():
            seen = []
            for wi, wo in geo:
                cam.location = tuple(10 * c for c in wo)
                look_at(cam, (0, 0, 0))
                sun.location = wi
                look_at(sun, (0, 0, 0))
                scene.render.filepath = path
                bpy.ops.render.render(write_still=True)
                img = bpy.data.images.load(path, check_existing=False)
                px = list(img.pixels[:])
                bpy.data.images.remove(img)
                seen.append([px[c] / wi[2] for c in range(3)])
            _, model = native.material_eval(paint, [g[0] for g in geo], [g[1] for g in geo])
            de = native.delta_e_brdf(seen, model)
            if os.environ.get("FLAKELAB_EEVEE_DEBUG"):
                for k in range(0, len(geo), 6):
                    print(f"EEVEE_DEBUG {where} wi {geo[k][0]} wo {geo[k][1]} eevee {seen[k]} model {model[k]}", flush=True)
            row[where] = {"median": percentile(de, 0.5), "p95": percentile(de, 0.95), "max": max(de), "n": len(de)}
        print("EEVEE " + json.dumps(row), flush=True)


def main():
    args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    try:
        load()
        sweep(args or native.preset_names())
    except Exception:
        traceback.print_exc()
        print("EEVEE_FAILED", flush=True)
    bpy.ops.wm.quit_blender()


# In a window, run after the UI is up (a render needs the window's GL context); not when another
# script imports the scene from here.
if __name__ == "__main__":
    bpy.app.timers.register(main, first_interval=1.0)
