"""Run in a real Blender with a window (Xvfb, 1600 × 1200): the default scene with a paint material
from the silver preset, the Properties editor on the Material tab filling the window with the
Flakelab panel open; after Blender has drawn, ImageMagick's `import` grabs the screen to the path
given after `--`, and Blender quits. (Blender's own screenshot operator gives black images under
Xvfb.) `-- OUT` shows a glitter move stopped at its limit; `-- OUT pick` (Blender started with
--enable-event-simulate) opens the colour picker by a simulated click on the shade swatch, picks
a colour in its wheel, photographs the picker open and prints `FLAKELAB_PICK {json}`: the shade's
attributes and colour before and after the pick."""

import json
import subprocess
import sys

import addon_utils
import bpy

ARGS = sys.argv[sys.argv.index("--") + 1:]
OUT, PICK = ARGS[0], ARGS[1:] == ["pick"]
bpy.context.preferences.view.show_splash = False
# The whole panel in one picture (it opens at the top, inside Surface, and is taller than the
# window at scale 1): Blender's own UI scale, not a resized image.
bpy.context.preferences.view.ui_scale = 0.62
addon_utils.enable("bl_ext.user_default.flakelab", default_set=True, handle_error=None)
from bl_ext.user_default.flakelab import paint as paint_ops  # noqa: E402
from bl_ext.user_default.flakelab import scene as default_scene  # noqa: E402
import flakelab  # noqa: E402

mat = bpy.data.materials.new("Silver Paint")
built = default_scene.build(bpy.context.scene, mat)
paint_ops.set_paint_text(mat, flakelab._native.preset("silver-metallic"), source="preset:silver-metallic")
if not PICK:
    mat.flakelab.glitter_intensity = 0.99  # a move that stops at a limit, so the panel shows one
body = built["paint"][0]
for o in bpy.context.view_layer.objects:
    o.select_set(False)
body.select_set(True)
bpy.context.view_layer.objects.active = body
state = {"frames": 0}


def setup():
    win = bpy.context.window_manager.windows[0]
    areas = sorted(win.screen.areas, key=lambda a: a.width * a.height, reverse=True)
    big = areas[0]  # the 3D viewport of the default layout
    big.type = "PROPERTIES"
    return None


def material_tab():
    """The Material tab in every Properties editor; tried again until Blender offers it (a
    Properties editor made from another area lists its tabs only after it has been drawn)."""
    done = True
    for a in bpy.context.window_manager.windows[0].screen.areas:
        if a.type == "PROPERTIES":
            try:
                a.spaces.active.context = "MATERIAL"
            except TypeError:
                done = False
            done &= a.spaces.active.context == "MATERIAL"
            a.tag_redraw()
    state["tabs"] = done
    return None if done else 0.5


def shade(m):
    a = json.loads(m.flakelab.paint_json)["attributes"]
    return {"hue": a["shade_hue"], "saturation": a["shade_saturation"], "lightness": a["shade_lightness"],
            "glitter_intensity": a["glitter_intensity"], "colour": list(m.flakelab.shade_colour)}


# Window pixels (origin bottom left) of the shade swatch at Blender's UI scale 0.62 on the
# factory layout, and of a point in the picker's wheel right of its centre, where the popup opens.
SWATCH = (400, 1200 - 336)
WHEEL = (86 + 30, 1200 - 178)


def click(win, at):
    win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=at[0], y=at[1])
    win.event_simulate(type="LEFTMOUSE", value="PRESS", x=at[0], y=at[1])
    win.event_simulate(type="LEFTMOUSE", value="RELEASE", x=at[0], y=at[1])


def shoot():
    state["frames"] += 1
    win = bpy.context.window_manager.windows[0]
    if state["frames"] < 4 or (not state.get("tabs") and state["frames"] < 12):
        for a in win.screen.areas:
            a.tag_redraw()
        return 2.0
    if PICK and "before" not in state:
        state["before"] = shade(mat)
        click(win, SWATCH)
        return 2.0
    if PICK and "after" not in state:
        click(win, WHEEL)
        state["after"] = shade(mat)
        return 2.0
    subprocess.run(["import", "-window", "root", OUT], check=False)
    if PICK:
        state["after"] = shade(mat)
        print("FLAKELAB_PICK " + json.dumps({"before": state["before"], "after": state["after"]}), flush=True)
    bpy.ops.wm.quit_blender()
    return None


bpy.app.timers.register(setup, first_interval=1.0)
bpy.app.timers.register(material_tab, first_interval=2.0)


def scroll_to_panel():
    """Scrolls the big Properties editor down the Flakelab panel (inside Surface, at the top) to
    its sliders and the stopped move's message."""
    win = bpy.context.window_manager.windows[0]
    big = max((a for a in win.screen.areas if a.type == "PROPERTIES"), key=lambda a: a.width * a.height)
    region = next(r for r in big.regions if r.type == "WINDOW")
    with bpy.context.temp_override(window=win, screen=win.screen, area=big, region=region):
        for _ in range(6):
            bpy.ops.view2d.scroll_down(deltay=100)
    if not PICK:
        win.cursor_warp(win.width - 5, 3)  # off the controls: no tooltip in the picture
    big.tag_redraw()
    return None


if not PICK:  # the clicks aim at fixed pixels: nothing may scroll under them
    bpy.app.timers.register(scroll_to_panel, first_interval=3.0)
bpy.app.timers.register(shoot, first_interval=5.0)
