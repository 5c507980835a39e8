"""Operators: import a measurement and fit it. The numbers come from the core; this file only
moves them between files, the core and the material."""

import bpy
from bpy_extras.io_utils import ImportHelper

from . import native, paint as paint_ops


class FLAKELAB_OT_fit_measurement(bpy.types.Operator, ImportHelper):
    """Fit a measured BRDF (CSV or MERL .binary) and store the paint on the active material"""

    bl_idname = "flakelab.fit_measurement"
    bl_label = "Import Measurement and Fit"
    bl_options = {"REGISTER", "UNDO"}

    filter_glob: bpy.props.StringProperty(default="*.csv;*.binary", options={"HIDDEN"})

    @classmethod
    def poll(cls, context):
        return native.core is not None and context.material is not None

    def execute(self, context):
        mat = context.material
        try:
            paint = native.core.fit(self.filepath)
        except native.core.FlakelabError as err:
            mat.flakelab.last_error = str(err)
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        paint_ops.set_paint(mat, native.core.paint_text(paint), source=self.filepath)
        e = paint["fit"]
        self.report({"INFO"}, f"Fitted {e['samples']} samples: RMS log error {e['log_rms']:.3f}")
        return {"FINISHED"}


def _preset_items(self, context):
    if native.core is None:
        return []
    return [(n, n.replace("-", " ").title(), f"Preset {n}") for n in native.core.preset_names()]


class FLAKELAB_OT_load_preset(bpy.types.Operator):
    """Start the active material from a built-in preset (a fitted real paint)"""

    bl_idname = "flakelab.load_preset"
    bl_label = "Start from Preset"
    bl_options = {"REGISTER", "UNDO"}

    preset: bpy.props.EnumProperty(name="Preset", items=_preset_items)

    @classmethod
    def poll(cls, context):
        return native.core is not None and context.material is not None

    def execute(self, context):
        try:
            text = native.core._native.preset(self.preset)
        except native.core.FlakelabError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        paint_ops.set_paint(context.material, text, source=f"preset:{self.preset}")
        return {"FINISHED"}


class FLAKELAB_OT_apply_material(bpy.types.Operator):
    """Rebuild the paint's node tree on the active material (after it was edited by hand)"""

    bl_idname = "flakelab.apply_material"
    bl_label = "Rebuild Material"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return native.core is not None and context.material is not None and bool(context.material.flakelab.paint_json)

    def execute(self, context):
        from . import material

        mat = context.material
        mat["flakelab_material"] = 0
        material.apply(mat, native.core, mat.flakelab.paint_json)
        return {"FINISHED"}


classes = (FLAKELAB_OT_fit_measurement, FLAKELAB_OT_load_preset, FLAKELAB_OT_apply_material)


def register():
    for c in classes:
        bpy.utils.register_class(c)


def unregister():
    for c in reversed(classes):
        bpy.utils.unregister_class(c)
