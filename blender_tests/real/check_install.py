"""Run inside a real Blender binary after `blender --command extension install-file --enable`:
the add-on enables, loads the native wheel (on that Blender's Python and numpy), builds a paint
material from a preset, moves a slider, and its panel's draw code runs. Prints FLAKELAB_OK and a
JSON line of what it saw; exits 1 on any failure (--python-exit-code 1)."""

import json
import sys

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
assert abs(after["glitter_spread"] - 9.0) < 1e-9 and abs(after["shade_hue"] - before["shade_hue"]) < 1e-6
types = sorted({n.bl_idname for n in mat.node_tree.nodes})


class Layout:
    calls = 0
    alert = False

    def panel(self, idname, default_closed=False):
        Layout.calls += 1
        return self, self

    def __getattr__(self, name):
        def call(*a, **k):
            Layout.calls += 1
            return self

        return call


class Holder:
    layout = Layout()


class Ctx:
    material = mat
    scene = bpy.context.scene


panels.FLAKELAB_PT_paint.draw(Holder(), Ctx)
print("FLAKELAB_OK " + json.dumps({
    "blender": bpy.app.version_string, "python": sys.version.split()[0], "numpy": numpy.__version__,
    "flakelab": flakelab.__version__, "nodes": types, "panel_layout_calls": Layout.calls,
}))
