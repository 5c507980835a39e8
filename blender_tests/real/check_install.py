"""Run inside a real Blender binary after `blender --command extension install-file --enable`:
the add-on enables, loads the native wheel (on that Blender's Python and numpy), builds a paint
material from a preset, moves a slider, and its panel's draw code runs (the texts it draws
recorded). Prints FLAKELAB_OK and a JSON line of what it saw; exits 1 on any failure
(--python-exit-code 1)."""

import json
import sys
import types

import addon_utils
import bpy

mod = addon_utils.enable("bl_ext.user_default.flakelab", default_set=True, handle_error=None)
assert mod is not None, "the installed extension did not enable"
import flakelab  # noqa: E402  (from the wheel Blender unpacked)
import numpy  # noqa: E402

from bl_ext.user_default.flakelab import panels  # noqa: E402

mesh = bpy.data.meshes.new("panel")
obj = bpy.data.objects.new("panel", mesh)
bpy.context.scene.collection.objects.link(obj)
mat = bpy.data.materials.new("Paint")
mesh.materials.append(mat)
with bpy.context.temp_override(object=obj, active_object=obj, material=mat):
    assert bpy.ops.flakelab.load_preset(preset="gold-metallic") == {"FINISHED"}
before = json.loads(mat.flakelab.paint_json)["attributes"]
mat.flakelab.glitter_spread = 9.0
after = json.loads(mat.flakelab.paint_json)["attributes"]
# 1e-9: 9.0 is exact in the float32 slider; 1e-6: the hue kept to float32 (as in test_material).
assert abs(after["glitter_spread"] - 9.0) < 1e-9 and abs(after["shade_hue"] - before["shade_hue"]) < 1e-6
node_types = sorted({n.bl_idname for n in mat.node_tree.nodes})


class Layout:
    """Stands in for the panel's layout: records every text the panel shows, and has only the
    calls a panel makes (any other is an AttributeError, so the script fails)."""

    texts = []
    alert = enabled = False

    def label(self, text="", icon="NONE"):
        Layout.texts.append(text)

    def box(self):
        return self

    def row(self, align=False):
        return self

    column = row

    def split(self, factor=0.0, align=False):
        return self

    def progress(self, text="", factor=0.0, type="BAR"):
        Layout.texts.append(text)

    def operator(self, *args, **kwargs):
        return types.SimpleNamespace()

    def panel(self, idname, default_closed=False):
        return self, self  # every section unfolded: all its text recorded

    def prop(self, *args, **kwargs):
        pass

    operator_menu_enum = prop_search = template_icon = prop


class Holder:
    layout = Layout()


class Ctx:
    material = mat
    scene = bpy.context.scene
    region = preferences = None


panels.FLAKELAB_PT_paint.draw(Holder(), Ctx)
print("FLAKELAB_OK " + json.dumps({
    "blender": bpy.app.version_string, "python": sys.version.split()[0], "numpy": numpy.__version__,
    "flakelab": flakelab.__version__, "nodes": node_types, "labels": Layout.texts,
}))
