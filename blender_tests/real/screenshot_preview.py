"""Run in a real Blender with a window (Xvfb): the default scene with a blue metallic paint, the
exact preview of the three-quarter view built by the panel's operator (the G-buffer pass runs
here, in Blender's own process), then one slider move re-shading it; the big area shows the
Image Editor with "Flakelab Preview", the Properties editor the panel's Exact Preview box.
ImageMagick's `import` grabs the screen to the path given after `--`; Blender quits. A line
FLAKELAB_PREVIEW {json} reports what happened."""

import json
import subprocess
import sys

import addon_utils
import bpy

OUT = sys.argv[sys.argv.index("--") + 1]
bpy.context.preferences.view.show_splash = False
addon_utils.enable("bl_ext.user_default.flakelab", default_set=True, handle_error=None)
from bl_ext.user_default.flakelab import paint as paint_ops  # noqa: E402
from bl_ext.user_default.flakelab import preview  # noqa: E402
from bl_ext.user_default.flakelab import scene as default_scene  # noqa: E402
import flakelab  # noqa: E402

scene = bpy.context.scene
for name in ("Cube",):  # the factory scene's cube would stand in the view
    if name in bpy.data.objects:
        bpy.data.objects.remove(bpy.data.objects[name], do_unlink=True)
scene.render.resolution_x, scene.render.resolution_y = 640, 480
mat = bpy.data.materials.new("Blue Paint")
built = default_scene.build(scene, mat)
paint_ops.set_paint_text(mat, flakelab._native.preset("blue-metallic"), source="preset:blue-metallic")
body = built["paint"][0]
for o in bpy.context.view_layer.objects:
    o.select_set(False)
body.select_set(True)
bpy.context.view_layer.objects.active = body
scene.flakelab_preview.camera = built["cameras"]["three_quarter"]
scene.flakelab_preview.percent = 60
report = {}


def areas():
    win = bpy.context.window_manager.windows[0]
    return win, sorted(win.screen.areas, key=lambda a: a.width * a.height, reverse=True)


def setup():
    win, a = areas()
    a[0].type = "IMAGE_EDITOR"  # the 3D viewport of the default layout
    for ar in a:
        if ar.type == "PROPERTIES":
            ar.spaces.active.context = "MATERIAL"
    return None


def run_preview():
    win, a = areas()
    props = next(ar for ar in a if ar.type == "PROPERTIES")
    with bpy.context.temp_override(window=win, screen=win.screen, area=props, material=mat):
        report["operator"] = list(bpy.ops.flakelab.preview())
    report["status"] = preview.state.status
    img = bpy.data.images.get(preview.IMAGE)
    report["image"] = list(img.size) if img else None
    report["shown"] = any(ar.type == "IMAGE_EDITOR" and ar.spaces.active.image == img for ar in a)
    return None


def move_slider():
    before = list(bpy.data.images[preview.IMAGE].pixels[:])
    mat.flakelab.shade_hue = (mat.flakelab.shade_hue + 150.0) % 360.0
    after = list(bpy.data.images[preview.IMAGE].pixels[:])
    report["slider_changed_preview"] = before != after
    report["slider_shade_ms"] = 1e3 * preview.state.shade_seconds
    win, a = areas()
    props = next(ar for ar in a if ar.type == "PROPERTIES")
    region = next(r for r in props.regions if r.type == "WINDOW")
    with bpy.context.temp_override(window=win, screen=win.screen, area=props, region=region):
        for _ in range(40):
            bpy.ops.view2d.scroll_down(deltay=100)
    for ar in a:
        if ar.type == "IMAGE_EDITOR":
            ed_region = next(r for r in ar.regions if r.type == "WINDOW")
            with bpy.context.temp_override(window=win, screen=win.screen, area=ar, region=ed_region):
                bpy.ops.image.view_all(fit_view=True)
        ar.tag_redraw()
    win.cursor_warp(win.width - 5, 3)
    return None


state = {"frames": 0}


def shoot():
    state["frames"] += 1
    if state["frames"] < 4:
        for a in areas()[1]:
            a.tag_redraw()
        return 2.0
    print("FLAKELAB_PREVIEW " + json.dumps(report), flush=True)
    subprocess.run(["import", "-window", "root", OUT], check=False)
    bpy.ops.wm.quit_blender()
    return None


bpy.app.timers.register(setup, first_interval=1.0)
bpy.app.timers.register(run_preview, first_interval=2.0)
bpy.app.timers.register(move_slider, first_interval=3.0)
bpy.app.timers.register(shoot, first_interval=4.0)
