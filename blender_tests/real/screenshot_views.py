"""Run in a real Blender with a window (Xvfb), on the factory startup file (the Cube, a light, a
camera): a paint on the Cube, then the panel's Render Predefined Views at a small size. The
views come from the Flakelab Studio, a scene of its own; the window keeps the user's scene and
gains an Image Editor (split off its largest area, not a new window) showing the contact sheet.
ImageMagick's `import` grabs the screen to the path given after `--`; Blender quits. A line
FLAKELAB_VIEWS {json} reports what happened."""

import json
import os
import subprocess
import sys

import addon_utils
import bpy

OUT = sys.argv[sys.argv.index("--") + 1]
VIEWS = os.path.join(os.path.dirname(OUT), "flakelab_views_shot")
bpy.context.preferences.view.show_splash = False
addon_utils.enable("bl_ext.user_default.flakelab", default_set=True, handle_error=None)
import flakelab  # noqa: E402
from bl_ext.user_default.flakelab import paint as paint_ops  # noqa: E402

scene = bpy.context.scene
cube = bpy.data.objects["Cube"]
mat = bpy.data.materials.new("Blue Paint")
cube.data.materials.clear()
cube.data.materials.append(mat)
paint_ops.set_paint_text(mat, flakelab._native.preset("blue-metallic"), source="preset:blue-metallic")
bpy.context.view_layer.objects.active = cube
cube.select_set(True)
scene.flakelab_views.directory = VIEWS
scene.flakelab_views.size = "320x240"
scene.flakelab_views.samples = 8
report = {"objects_before": sorted(o.name for o in scene.objects), "engine_before": scene.render.engine,
          "resolution_before": [scene.render.resolution_x, scene.render.resolution_y]}


def render():
    win = bpy.context.window_manager.windows[0]
    props = next(a for a in win.screen.areas if a.type == "PROPERTIES")
    props.spaces.active.context = "MATERIAL"
    with bpy.context.temp_override(window=win, screen=win.screen, area=props, material=mat, object=cube):
        report["operator"] = list(bpy.ops.flakelab.render_views("EXEC_DEFAULT"))
    report["windows"] = len(bpy.context.window_manager.windows)
    report["window_scene"] = win.scene.name
    report["scenes"] = sorted(s.name for s in bpy.data.scenes)
    report["objects_after"] = sorted(o.name for o in scene.objects)
    report["engine_after"] = scene.render.engine
    report["resolution_after"] = [scene.render.resolution_x, scene.render.resolution_y]
    report["files"] = sorted(os.listdir(VIEWS)) if os.path.isdir(VIEWS) else []
    editors = [a for a in win.screen.areas if a.type == "IMAGE_EDITOR"]
    report["image_editor"] = [a.spaces.active.image.name if a.spaces.active.image else None for a in editors]
    for a in editors:
        with bpy.context.temp_override(window=win, screen=win.screen, area=a, region=next(r for r in a.regions if r.type == "WINDOW")):
            bpy.ops.image.view_all(fit_view=True)
    return None


state = {"frames": 0}


def shoot():
    state["frames"] += 1
    if state["frames"] < 3:
        for a in bpy.context.window_manager.windows[0].screen.areas:
            a.tag_redraw()
        return 2.0
    subprocess.run(["import", "-window", "root", OUT], check=False)
    print("FLAKELAB_VIEWS " + json.dumps(report), flush=True)
    bpy.ops.wm.quit_blender()
    return None


bpy.app.timers.register(render, first_interval=2.0)
bpy.app.timers.register(shoot, first_interval=4.0)
