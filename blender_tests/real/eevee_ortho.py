"""Run inside the real Blender binary (a window under Xvfb, Mesa's software OpenGL), the extension
installed: a flat patch of a preset's paint under one sun, rendered by EEVEE through an
orthographic and a long-lens perspective camera looking from the same direction, beside the
model's π·BRDF there. Prints one `EEVEE_ORTHO {json}` line, saves the orthographic render of a
sphere as the PNG named after `--`, then quits Blender. (EEVEE's Geometry → Incoming is wrong
under an orthographic camera, so its closures read the view from the camera: README "The paint
material".)"""

import json
import math
import os
import sys
import tempfile
import traceback

import addon_utils
import bmesh
import bpy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import eevee_sweep  # beside this script, in the chroot's /tmp too
from eevee_sweep import look_at


def render_pixel(scene, path):
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(path, check_existing=False)
    w, h = img.size
    px = list(img.pixels[:])
    bpy.data.images.remove(img)
    k = 4 * ((h // 2) * w + w // 2)  # the centre pixel: the wanted direction
    return px[k:k + 3]


def main(shot, preset):
    addon_utils.enable("bl_ext.user_default.flakelab", default_set=True, handle_error=None)
    import flakelab  # the wheel the extension bundles
    from bl_ext.user_default.flakelab import material

    native = flakelab._native
    scene, mat, cam, sun, patch = eevee_sweep.patch_scene(resolution=5)
    paint = native.preset(preset)
    material.apply(mat, flakelab.PaintState.of_text(paint))
    s, v = math.radians(30.0), math.radians(-10.0)
    wi, wo = (-math.sin(s), 0.0, math.cos(s)), (math.sin(v), 0.0, math.cos(v))
    sun.location = wi
    look_at(sun, (0, 0, 0))
    cam.location = tuple(10 * c for c in wo)
    look_at(cam, (0, 0, 0))
    path = os.path.join(tempfile.mkdtemp(prefix="flakelab_eevee_"), "r.exr")
    seen = {}
    for kind in ("ORTHO", "PERSP"):
        cam.data.type = kind
        cam.data.ortho_scale = 0.5
        cam.data.lens = 400.0
        seen[kind.lower()] = [c / wi[2] for c in render_pixel(scene, path)]
    _, model = native.material_eval(paint, [wi], [wo])
    print("EEVEE_ORTHO " + json.dumps({"preset": preset, "engine": scene.render.engine, "wi": wi, "wo": wo, "model": model[0], **seen}), flush=True)
    # What a user sees: a sphere of the paint in an orthographic front view.
    bpy.data.objects.remove(patch)
    sphere = bpy.data.meshes.new("ball")
    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=48, v_segments=24, radius=1.0)
    for f in bm.faces:
        f.smooth = True
    bm.to_mesh(sphere)
    bm.free()
    sphere.materials.append(mat)
    scene.collection.objects.link(bpy.data.objects.new("ball", sphere))
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = 2.4
    cam.location = (0.0, -10.0, 0.0)
    look_at(cam, (0, 0, 0))
    sun.location = (-3.0, -5.0, 4.0)
    look_at(sun, (0, 0, 0))
    sun.data.energy = 3.0
    scene.render.resolution_x = scene.render.resolution_y = 160
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_depth = "8"
    scene.render.filepath = shot
    bpy.ops.render.render(write_still=True)


def run():
    args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    try:
        main(args[0], args[1] if len(args) > 1 else "silver-metallic")
    except Exception:
        traceback.print_exc()
        print("EEVEE_ORTHO_FAILED", flush=True)
    bpy.ops.wm.quit_blender()


# In a window, run after the UI is up (a render needs the window's GL context).
bpy.app.timers.register(run, first_interval=1.0)
