"""Operators: import a measurement and fit it. The numbers come from the core; this file only
moves them between files, the core and the material."""

import json
import os
import tempfile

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


def views_folder(directory):
    """The folder the predefined views go to, made if missing: `directory` (// for next to the
    .blend), or by default flakelab_views next to the .blend, in the home folder while the file
    is unsaved. An OSError naming the full path where it cannot be made or written."""
    if not directory:
        directory = "//flakelab_views" if bpy.data.filepath else os.path.join(os.path.expanduser("~"), "flakelab_views")
    elif directory.startswith("//") and not bpy.data.filepath:
        raise OSError(f"the output folder {directory} is relative to the .blend, and this file is not saved yet: save it, or pick a folder")
    path = os.path.abspath(bpy.path.abspath(directory))
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as err:
        raise OSError(f"cannot make the output folder {path}: {err.strerror or err}") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise OSError(f"cannot write into the output folder {path}: permission denied")
    return path


class FLAKELAB_OT_add_studio(bpy.types.Operator):
    """Add the Flakelab Studio: a scene of its own with a car-like body and a sphere in this paint,
    the predefined cameras, lights and environment, and switch to it. Your scenes, objects and
    settings are not touched; switch back with the scene selector at the top"""

    bl_idname = "flakelab.add_studio"
    bl_label = "Add Flakelab Studio"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return _has_paint(context)

    def execute(self, context):
        settings = context.scene.flakelab_environment
        try:
            sc, _parts = default_scene.studio(context.material)
            if sc != context.scene:
                # The panel there shows what it shows here: the environment and the views' settings.
                for group in ("flakelab_environment", "flakelab_views"):
                    for key in getattr(context.scene, group).bl_rna.properties.keys():
                        if key != "rna_type":
                            setattr(getattr(sc, group), key, getattr(getattr(context.scene, group), key))
            default_scene.set_environment(sc, *settings.chosen())
        except ValueError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        if context.window is not None and context.window.scene != sc:
            context.window.scene = sc
        self.report({"INFO"}, f"Flakelab Studio: the scene '{sc.name}' with {context.material.name} on the body and the sphere")
        return {"FINISHED"}


class FLAKELAB_OT_render_views(bpy.types.Operator):
    """Render the predefined views with Cycles from the Flakelab Studio (a scene of its own, made
    if missing), or the cameras of a collection of yours: one image per view and a contact
    sheet, shown in the Image Editor. Your scene's settings are left as they were. Esc cancels
    between views"""

    bl_idname = "flakelab.render_views"
    bl_label = "Render Predefined Views"

    directory: bpy.props.StringProperty(name="Output folder", subtype="DIR_PATH", default="",
                                        description="Empty: the panel's output folder")
    collection: bpy.props.StringProperty(name="Cameras of collection", description="Empty: the Flakelab Studio's cameras")
    size: bpy.props.StringProperty(name="Size", default="", description="WIDTHxHEIGHT; empty: the panel's size")
    samples: bpy.props.IntProperty(name="Samples", default=0, min=0, description="0: the panel's samples")

    _timer = None

    @classmethod
    def poll(cls, context):
        return _has_paint(context)

    def _plan(self, context):
        views = context.scene.flakelab_views
        self.out = views_folder(self.directory or views.directory)
        w, h = batch._size(self.size or views.size)
        samples = self.samples or views.samples
        if self.collection:
            coll = bpy.data.collections.get(self.collection)
            if coll is None:
                raise ValueError(f"no collection named '{self.collection}'")
            cams = sorted((o for o in coll.all_objects if o.type == "CAMERA"), key=lambda o: o.name)
            if not cams:
                raise ValueError(f"collection '{self.collection}' has no cameras")
            self.cameras = [(c.name, c) for c in cams]
            self.scene = context.scene
        else:
            # The studio is lit by the environment chosen in the panel of the scene it is pressed in.
            env = context.scene.flakelab_environment.chosen()
            self.scene, found = default_scene.studio(context.material)
            default_scene.set_environment(self.scene, *env)
            self.cameras = list(found["cameras"].items())
        # Every setting changed is put back when the views are done, cancelled or failed.
        self.saved = default_scene.configure_render(self.scene, w, h, samples, sparkle=context.material.flakelab.sparkle)
        self.saved.remember(self.scene, "camera")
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
        self.scene.camera = cam
        path = self.files[self.k]
        try:
            batch.render_still(self.scene, path)
        except (RuntimeError, OSError) as err:
            self.failed = f"view {self.k + 1} ({path}): {err}"
            return
        self.paths.append(path)
        self.k += 1

    def _finish(self, context, cancelled=False):
        self.saved.restore()
        sheet = None
        if self.paths:
            sheet = batch.contact_sheet(self.paths, native.names.inside(self.out, "contact_sheet.png"))
        context.window_manager.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        failed = getattr(self, "failed", None)
        msg = f"Rendered {len(self.paths)} of {len(self.cameras)} views to {self.out}" + (" (cancelled)" if cancelled else "")
        msg += f"; contact sheet {sheet}" if sheet else ""
        msg += "".join(f"; {n}" for n in self.notes)
        msg += f"; stopped at {failed}" if failed else ""
        if sheet:
            img = bpy.data.images.load(sheet, check_existing=True)
            img.reload()
            preview.open_in_image_editor(context, img)
        self.report({"ERROR" if failed else "WARNING" if cancelled else "INFO"}, msg)
        return {"CANCELLED"} if cancelled or failed else {"FINISHED"}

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
        while self.k < len(self.cameras) and not getattr(self, "failed", None):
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
            if self.k >= len(self.cameras) or getattr(self, "failed", None):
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
                self.report({"ERROR"}, "the scene has no camera to preview; add one, or press Add Flakelab Studio and preview there")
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


def plot_source(mat):
    """The measurement file the material's paint was fitted to, where it still exists (its fit
    plot needs the measured samples), else None."""
    src = mat.flakelab.source
    return src if src and not src.startswith("preset:") and os.path.isfile(src) else None


class FLAKELAB_OT_show_plot(bpy.types.Operator):
    """Show a plot of the paint in the Image Editor: its multi-angle readings (L* against the
    aspecular angle, each reading in its colour), or its fit (polar plots of the measurement
    against the paint, one per incidence)"""

    bl_idname = "flakelab.show_plot"
    bl_label = "Show Plot"

    which: bpy.props.EnumProperty(name="Plot", items=[
        ("READINGS", "Readings", "L* against the aspecular angle, with the flop strip"),
        ("FIT", "Fit", "The measurement against the fitted paint, in the plane of incidence"),
    ], default="READINGS")

    @classmethod
    def poll(cls, context):
        return _has_paint(context)

    def execute(self, context):
        mat = context.material
        folder = os.path.join(bpy.app.tempdir or tempfile.gettempdir(), "flakelab_plots")
        os.makedirs(folder, exist_ok=True)
        stem = native.names.safe_name(mat.name)
        path = native.names.inside(folder, f"{stem}_{self.which.lower()}.png")
        try:
            if self.which == "FIT":
                source = plot_source(mat)
                if source is None:
                    raise ValueError(f"no measurement to plot the fit against: the paint came from {mat.flakelab.source or 'nowhere'}, "
                                     "which is no longer a file")
                native.core._native.write_polar_plot(mat.flakelab.paint_json, source, path, drop_invalid=True)
            else:
                native.core._native.write_flop_plot(mat.flakelab.paint_json, path)
        except (native.core.FlakelabError, ValueError, OSError) as err:
            self.report({"ERROR"}, f"plot: {err}")
            return {"CANCELLED"}
        img = bpy.data.images.load(path, check_existing=True)
        img.reload()
        if not preview.open_in_image_editor(context, img):
            self.report({"INFO"}, f"plot written to {path} (open an Image Editor to see it)")
        return {"FINISHED"}


class FLAKELAB_OT_set_environment(bpy.types.Operator):
    """Light the Flakelab Studio by the environment chosen in the panel (the dim sky, one of
    Blender's bundled studio HDRIs, or your own .exr/.hdr), at its strength and rotation"""

    bl_idname = "flakelab.set_environment"
    bl_label = "Set Environment"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        # The Flakelab Studio's environment (made with the active paint where missing): the
        # user's own world is never replaced.
        try:
            sc = bpy.data.scenes.get(default_scene.STUDIO)
            if sc is None or default_scene.parts(sc) is None:
                sc, _parts = default_scene.studio(context.material)
            default_scene.set_environment(sc, *context.scene.flakelab_environment.chosen())
        except ValueError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        return {"FINISHED"}


classes = (FLAKELAB_OT_show_plot, FLAKELAB_OT_add_studio, FLAKELAB_OT_set_environment, FLAKELAB_OT_match_readings, FLAKELAB_OT_fit_measurement, FLAKELAB_OT_load_preset, FLAKELAB_OT_apply_material, FLAKELAB_OT_render_views, FLAKELAB_OT_preview)


def register():
    for c in classes:
        bpy.utils.register_class(c)


def unregister():
    for c in reversed(classes):
        bpy.utils.unregister_class(c)
