"""Operators: import a measurement and fit it. The numbers come from the core; this file only
moves them between files, the core and the material."""

import json
import os

import bpy
from bpy_extras.io_utils import ImportHelper

from . import batch, material, native, paint as paint_ops, preview, scene as default_scene


def _has_paint(context):
    """The poll of the operators that need a paint on the active material."""
    return native.core is not None and context.material is not None and bool(context.material.flakelab.paint_json)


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
            st = native.core.PaintState.of_fit(self.filepath)
        except native.core.FlakelabError as err:
            mat.flakelab.last_error = str(err)
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        paint_ops.set_paint(mat, st, source=self.filepath)
        e = st.paint["fit"]
        self.report({"INFO"}, f"Fitted {e['samples']} samples: {native.core.fit_judgement(e['log_rms'])} (RMS log error {e['log_rms']:.3f})")
        return {"FINISHED"}


class FLAKELAB_OT_match_readings(bpy.types.Operator, ImportHelper):
    """Match the active material's paint to a target's multi-angle readings (CxF3 or CSV from a
    spectrophotometer, or a paint file): the nearest paint inside the manufacturing limits,
    starting from the current one"""

    bl_idname = "flakelab.match_readings"
    bl_label = "Match Readings…"
    bl_options = {"REGISTER", "UNDO"}

    filter_glob: bpy.props.StringProperty(default="*.cxf;*.csv;*.json", options={"HIDDEN"})

    @classmethod
    def poll(cls, context):
        return _has_paint(context)

    def execute(self, context):
        mat = context.material
        try:
            text, report = native.core._native.match_readings_file(self.filepath, mat.flakelab.paint_json, f"the material {mat.name}")
        except native.core.FlakelabError as err:
            mat.flakelab.last_error = str(err)
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        paint_ops.set_paint_text(mat, text, source=self.filepath)
        r = json.loads(report)
        limits = f"; limits: {'; '.join(r['limits'])}" if r["limits"] else ""
        self.report({"INFO"}, f"Matched {os.path.basename(self.filepath)}: ΔE00 mean {r['mean_delta_e00']:.2f}, max {r['max_delta_e00']:.2f}{limits}")
        return {"FINISHED"}


#: The built-in presets as enum items, read from the core once (they are compiled into it).
PRESET_ITEMS = [(n, n.replace("-", " ").title(), f"Preset {n}") for n in (native.core.preset_names() if native.core is not None else [])]


class FLAKELAB_OT_load_preset(bpy.types.Operator):
    """Start the active material from a built-in preset (a fitted real paint)"""

    bl_idname = "flakelab.load_preset"
    bl_label = "Start from Preset"
    bl_options = {"REGISTER", "UNDO"}

    preset: bpy.props.EnumProperty(name="Preset", items=PRESET_ITEMS or [("", "(no presets)", "")])

    @classmethod
    def poll(cls, context):
        return native.core is not None and context.material is not None

    def execute(self, context):
        try:
            st = native.core.PaintState.of_preset(self.preset)
        except native.core.FlakelabError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        paint_ops.set_paint(context.material, st, source=f"preset:{self.preset}")
        return {"FINISHED"}


class FLAKELAB_OT_apply_material(bpy.types.Operator):
    """Rebuild the paint's node tree on the active material (after it was edited by hand)"""

    bl_idname = "flakelab.apply_material"
    bl_label = "Rebuild Material"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return _has_paint(context)

    def execute(self, context):
        mat = context.material
        try:
            st = paint_ops.state_of(mat)
        except native.core.FlakelabError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        mat["flakelab_material"] = 0
        material.apply(mat, st)
        return {"FINISHED"}


class FLAKELAB_OT_render_views(bpy.types.Operator):
    """Render the predefined views (the default scene's cameras, or a collection's cameras in
    this scene) with Cycles: one image per view and a contact sheet. Esc cancels between views"""

    bl_idname = "flakelab.render_views"
    bl_label = "Render Predefined Views"

    directory: bpy.props.StringProperty(name="Output folder", subtype="DIR_PATH", default="//flakelab_views/")
    collection: bpy.props.StringProperty(name="Cameras of collection", description="Empty: build the default scene and use its cameras")
    size: bpy.props.StringProperty(name="Size", default="640x480")
    samples: bpy.props.IntProperty(name="Samples", default=32, min=1)

    _timer = None

    @classmethod
    def poll(cls, context):
        return _has_paint(context)

    def _plan(self, context):
        self.out = bpy.path.abspath(self.directory)
        os.makedirs(self.out, exist_ok=True)
        w, h = batch._size(self.size)
        sc = context.scene
        if self.collection:
            coll = bpy.data.collections.get(self.collection)
            if coll is None:
                raise ValueError(f"no collection named '{self.collection}'")
            cams = sorted((o for o in coll.all_objects if o.type == "CAMERA"), key=lambda o: o.name)
            if not cams:
                raise ValueError(f"collection '{self.collection}' has no cameras")
            self.cameras = [(c.name, c) for c in cams]
        else:
            built = default_scene.build(sc, context.material)
            self.cameras = list(built["cameras"].items())
            # The default scene comes with its sky: the environment chosen in the panel goes back on.
            default_scene.set_environment(sc, *sc.flakelab_environment.chosen())
        default_scene.configure_render(sc, w, h, self.samples)
        # One file per camera, named from the camera's name (flakelab.names): cameras whose
        # names make the same file get NAME-2, ...; the contact sheet's name is reserved.
        names = native.names.Names(fallback="view")
        names.take("contact_sheet")
        self.files, self.notes = [], []
        for name, _cam in self.cameras:
            stem, note = names.take(name, "camera")
            self.files.append(native.names.inside(self.out, stem + ".png"))
            if note:
                self.notes.append(note)
                print(f"Flakelab render: {note}")
        self.paths = []
        self.k = 0

    def _render_one(self, context):
        _name, cam = self.cameras[self.k]
        sc = context.scene
        sc.camera = cam
        path = self.files[self.k]
        batch.render_still(sc, path)
        self.paths.append(path)
        self.k += 1

    def _finish(self, context, cancelled=False):
        sheet = None
        if self.paths:
            sheet = batch.contact_sheet(self.paths, native.names.inside(self.out, "contact_sheet.png"))
        context.window_manager.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        msg = f"Rendered {len(self.paths)} of {len(self.cameras)} views to {self.out}" + (" (cancelled)" if cancelled else "")
        msg += f"; contact sheet {sheet}" if sheet else ""
        msg += "".join(f"; {n}" for n in self.notes)
        self.report({"WARNING" if cancelled else "INFO"}, msg)
        return {"CANCELLED"} if cancelled else {"FINISHED"}

    def _progress(self, context):
        context.window_manager.progress_update(self.k)
        if context.workspace is not None:
            context.workspace.status_text_set(f"Flakelab: rendering view {self.k + 1} of {len(self.cameras)} (Esc cancels)")

    def execute(self, context):
        try:
            self._plan(context)
        except (ValueError, OSError) as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        context.window_manager.progress_begin(0, len(self.cameras))
        while self.k < len(self.cameras):
            self._progress(context)
            self._render_one(context)
        return self._finish(context)

    def invoke(self, context, event):
        try:
            self._plan(context)
        except (ValueError, OSError) as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        wm = context.window_manager
        wm.progress_begin(0, len(self.cameras))
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC":
            context.window_manager.event_timer_remove(self._timer)
            return self._finish(context, cancelled=True)
        if event.type == "TIMER":
            if self.k >= len(self.cameras):
                context.window_manager.event_timer_remove(self._timer)
                return self._finish(context)
            self._progress(context)
            self._render_one(context)
        return {"PASS_THROUGH"}


class FLAKELAB_OT_preview(bpy.types.Operator):
    """Shade the chosen view with this paint by the exact model (the paper's fast preview) into
    the "Flakelab Preview" image; the first time a view is shown, one Cycles pass records what
    the shading needs (seconds), after that every slider move re-shades it in milliseconds"""

    bl_idname = "flakelab.preview"
    bl_label = "Exact Preview"

    rebuild: bpy.props.BoolProperty(name="Rebuild the pass", default=False, options={"SKIP_SAVE"})

    @classmethod
    def poll(cls, context):
        return _has_paint(context)

    def execute(self, context):
        settings = context.scene.flakelab_preview
        cam = settings.camera
        if cam is None or cam.type != "CAMERA" or cam.name not in context.scene.objects:
            cams = preview.cameras(context.scene)
            if not cams:
                self.report({"ERROR"}, "the scene has no camera to preview; add one or build the default scene (Render Predefined Views)")
                return {"CANCELLED"}
            cam = context.scene.camera if context.scene.camera in cams else cams[0]
        wm = context.window_manager
        wm.progress_begin(0, 2)

        def progress(text):
            wm.progress_update(1)
            if context.workspace is not None:
                context.workspace.status_text_set(f"Flakelab: {text}")

        try:
            img = preview.refresh(context, context.material, cam, settings.percent, rebuild=self.rebuild, progress=progress)
        except (native.core.FlakelabError, ValueError, RuntimeError, OSError) as err:
            self.report({"ERROR"}, f"preview: {err}")
            return {"CANCELLED"}
        finally:
            wm.progress_end()
            if context.workspace is not None:
                context.workspace.status_text_set(None)
        preview.open_in_image_editor(context, img)
        self.report({"INFO"}, f"Flakelab preview: {preview.state.status}")
        return {"FINISHED"}


class FLAKELAB_OT_set_environment(bpy.types.Operator):
    """Light the scene by the environment chosen in the panel (the dim sky, one of Blender's bundled
    studio HDRIs, or your own .exr/.hdr), at its strength and rotation"""

    bl_idname = "flakelab.set_environment"
    bl_label = "Set Environment"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        try:
            default_scene.set_environment(context.scene, *context.scene.flakelab_environment.chosen())
        except ValueError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        return {"FINISHED"}


classes = (FLAKELAB_OT_set_environment, FLAKELAB_OT_match_readings, FLAKELAB_OT_fit_measurement, FLAKELAB_OT_load_preset, FLAKELAB_OT_apply_material, FLAKELAB_OT_render_views, FLAKELAB_OT_preview)


def register():
    for c in classes:
        bpy.utils.register_class(c)


def unregister():
    for c in reversed(classes):
        bpy.utils.unregister_class(c)
