"""The Flakelab panel in Material Properties. Drawing only: every number shown comes from the
paint stored on the material or from the core."""

import math

import bpy

from . import native, operators, paint as paint_ops, preview, properties


def _draw_environment(layout, context):
    env = context.scene.flakelab_environment
    box = layout.box()
    row = box.row(align=True)
    row.prop(env, "environment", text="Environment")
    if env.environment == "FILE":
        box.prop(env, "file")
    row = box.row(align=True)
    row.prop(env, "auto_strength", toggle=True)
    sub = row.row(align=True)
    sub.enabled = not env.auto_strength
    sub.prop(env, "strength")
    row.prop(env, "rotation")
    box.prop(env, "studio_lights")
    box.operator("flakelab.set_environment", icon="WORLD")


def _draw_views(layout, context):
    views = context.scene.flakelab_views
    box = layout.box()
    box.operator("flakelab.add_studio", icon="SCENE_DATA")
    box.prop(views, "directory")
    row = box.row(align=True)
    row.prop(views, "size", text="")
    row.prop(views, "samples")
    box.operator("flakelab.render_views", icon="RENDER_STILL")


def _rgb(v):
    return "  ".join(f"{x:.3f}" for x in v)


#: Blender's material Surface panels (Cycles, EEVEE): the Flakelab panel opens inside the one of
#: the scene's engine, right under the material's one node, instead of below Volume, Displacement
#: and Settings (a panel of its own cannot be ordered above Blender's).
SURFACE_PARENTS = ("CYCLES_MATERIAL_PT_surface", "EEVEE_MATERIAL_PT_surface")


class FLAKELAB_PT_paint(bpy.types.Panel):
    """The panel on its own, for an engine without one of the Surface panels above."""

    bl_idname = "FLAKELAB_PT_paint"
    bl_label = "Flakelab Paint"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "material"
    #: The engines whose Surface panel holds the panel (set at registration).
    nested_engines = frozenset()

    @classmethod
    def poll(cls, context):
        return context.material is not None and getattr(context, "engine", "") not in FLAKELAB_PT_paint.nested_engines

    def draw(self, context):
        layout = self.layout
        if native.core is None:
            box = layout.box()
            box.alert = True
            box.label(text="Flakelab is not available", icon="ERROR")
            for line in _wrap(native.LOAD_ERROR, 60):
                box.label(text=line)
            return
        state = context.material.flakelab
        row = layout.row(align=True)
        row.operator("flakelab.fit_measurement", icon="IMPORT")
        row.operator_menu_enum("flakelab.load_preset", "preset", text="Preset", icon="PRESET")
        if not state.paint_json:
            _draw_last_error(layout, context, state)
            layout.label(text="No paint yet: import a measurement or start from a preset.")
            return
        try:
            st = paint_ops.state_of(context.material)
        except native.core.FlakelabError as err:
            box = layout.box()
            box.alert = True
            box.label(text="The stored paint is invalid; nothing was changed:", icon="ERROR")
            for line in _wrap(str(err), _chars(context, 60)):
                box.label(text=line)
            return
        paint = st.paint
        layout.operator("flakelab.match_readings", icon="EYEDROPPER")
        layout.label(text=f"Paint: {paint['name']}" + (f"  (from {state.source})" if state.source else ""))
        body = _section(layout, "flakelab_appearance", "Appearance", "SHADING_RENDERED")
        if body:
            _draw_sliders(body, context, state, st)
        # Below the sliders: a message that comes and goes moves nothing under the mouse.
        _draw_last_error(body or layout, context, state)
        body = _section(layout, "flakelab_readings", "Readings", "COLOR")
        if body:
            _draw_readings(body, state, st.readings)
        f = paint.get("fit")
        if f:
            body = _section(layout, "flakelab_fit", f"Fit: {native.core.fit_judgement(f['log_rms'])}", "GRAPH", closed=True)
            if body:
                _draw_fit(body, f, operators.plot_source(context.material) is not None)
        body = _section(layout, "flakelab_composition", "Composition", "EXPERIMENTAL", closed=True)
        if body:
            _draw_composition(body, context, paint)
        body = _section(layout, "flakelab_views", "Studio and Views", "SCENE_DATA", closed=True)
        if body:
            _draw_environment(body, context)
            _draw_views(body, context)
        body = _section(layout, "flakelab_preview", "Exact Preview", "IMAGE_DATA")
        if body:
            _draw_preview(body, context)


def _draw_last_error(layout, context, state):
    """Why the last action was not done (the paint kept as it was), while it is the last word."""
    if not state.last_error:
        return
    box = layout.box()
    box.alert = True
    box.label(text="Not done; the paint was kept as it was:", icon="ERROR")
    for line in _wrap(state.last_error, _chars(context, 60)):
        box.label(text=line)


def _section(layout, idname, title, icon, closed=False):
    """A section that folds (Blender's layout panels, 4.1+): its body, or None while folded."""
    header, body = layout.panel(idname, default_closed=closed)
    header.label(text=title, icon=icon)
    return body


def _pct(v):
    return " ".join(f"{100 * x:.1f}" for x in v) + " %"


def _draw_readings(layout, state, readings):
    """The flop strip: a swatch per aspecular angle of the multi-angle readings, with its L*."""
    angles = readings["multi_angle"][: properties.FLOP_SWATCHES]
    strip = layout.row(align=True)
    for k, _ in enumerate(angles):
        strip.prop(state, f"flop_{k}", text="")
    labels = layout.row(align=True)
    for a in angles:
        labels.label(text=f"{a['aspecular_deg']:g}°")
    _draw_lstar_plot(layout, angles)
    layout.label(text=f"Flop index {readings['flop_index']:.1f} (0 solid colour … 15+ strong metallic flop)")
    layout.label(text="Gloss " + ", ".join(f"{g['incidence_deg']:g}°: {g['gloss_units']:.0f} GU" for g in readings["gloss"]))
    layout.operator("flakelab.show_plot", text="Show L* Plot", icon="IMAGE").which = "READINGS"


def lstar_scale(angles):
    """The L* axis of the panel's plot: 0 to 100, or further in steps of 20 for a metallic whose
    near-specular L* passes 100 (its reflectance factor above 1)."""
    top = max((a["lab"]["l"] for a in angles), default=0.0)
    return 100.0 if top <= 100.0 else 20.0 * math.ceil(top / 20.0)


def _draw_lstar_plot(layout, angles):
    """The small L*-against-angle plot: a bar per aspecular angle, its length L* on one axis."""
    top = lstar_scale(angles)
    layout.label(text=f"L* against the aspecular angle (bars 0 – {top:.0f})")
    plot = layout.column(align=True)
    for a in angles:
        row = plot.row(align=True)
        split = row.split(factor=0.18, align=True)
        split.label(text=f"{a['aspecular_deg']:g}°")
        lstar = a["lab"]["l"]
        split.progress(factor=max(0.0, min(1.0, lstar / top)), type="BAR", text=f"L* {lstar:.0f}")


def _draw_fit(layout, f, source_exists=False):
    worst = max(f["per_geometry"], key=lambda g: g["log_rms"], default=None)
    where = f", worst at {worst['incidence_deg']:g}° incidence" if worst else ""
    layout.label(text=f"RMS log error {f['log_rms']:.3f}{where}; {f['samples']} samples")
    layout.label(text="(excellent < 0.10, good < 0.25, fair < 0.45, else poor)")
    for pop in f.get("populations", []):
        layout.label(text=f"  flakes oriented within {pop['spread_deg']:.2f}° ± {pop['spread_deg_se']:.2f}°, reflecting {_pct(pop['r_eff'])}")
    for g in f["per_geometry"]:
        layout.label(text=f"  incidence {g['incidence_deg']:g}°: {g['log_rms']:.3f}")
    for w in f.get("warnings", []):
        layout.label(text=w, icon="INFO")
    row = layout.row()
    row.enabled = source_exists
    row.operator("flakelab.show_plot", text="Show Fit Plot" if source_exists else "Show Fit Plot (the measurement file is gone)",
                 icon="IMAGE").which = "FIT"


def _draw_composition(layout, context, paint):
    """The paint maker's terms first (binder, flakes, base coat); the model's effective
    parameters folded below them."""
    c = paint.get("composition")
    if c:
        diameter = 2.0 * (c["flake_area"] / 3.141592653589793) ** 0.5
        kind = {"opaque": "opaque (aluminium-like)", "translucent": "translucent (pearl, mica)"}.get(c.get("flake_kind"), c.get("flake_kind"))
        populations = len(c.get("flakes") or [None])
        layout.label(text=f"Clear binder: refractive index {c['eta']:.2f}")
        layout.label(text=f"Flakes: {kind}, {diameter:.0f} µm across, {c['flake_density']:.3g} per mm³")
        layout.label(text=f"  reflecting {_pct(c['flake_reflectance'])} (R G B); {populations} orientation grade{'s' if populations > 1 else ''}")
        layout.label(text=f"Base coat (pigment): reflects {_pct(c['substrate_albedo'])} (R G B)")
        layout.label(text=f"Film: {c['thickness']:.0f} µm flake layer")
    else:
        layout.label(text="No composition: this paint cannot be made inside the manufacturing limits", icon="INFO")
    header, body = layout.panel("flakelab_effective", default_closed=True)
    header.label(text="Model parameters")
    if body:
        e = paint["effective"]
        body.label(text=f"shade albedo a_eff {_rgb(e['a_eff'])}")
        body.label(text=f"flake reflectance R_eff {_rgb(e['r_eff'])}")
        body.label(text=f"binder η {e['eta']:.3f}, gloss width w {e['w']:.4f} rad, flake spread δ {e['delta']:.5f} rad²")


def _draw_sliders(layout, context, state, st):
    """The appearance sliders, each with its feasible range now and the limit that binds there
    (the last move's, from the paint's state)."""
    ranges = st.ranges
    bound = {m["attribute"]: m["binding"] for m in (st.report or {}).get("moves", []) if m.get("binding")}
    box = layout
    box.prop(state, "sparkle")
    swatch = {names[0]: prop for prop, names in paint_ops.COLOURS.items()}
    stopped = []
    for a in properties.SLIDERS:
        name = a["name"]
        if name in swatch:
            box.prop(state, swatch[name])
        col = box.column(align=True)
        row = col.row(align=True)
        if name in bound:
            row.alert = True
        row.prop(state, name)
        r = ranges.get(name)
        if r:
            unit = properties.UNITS.get(name, "")
            unit = unit if unit in ("", "°") else " " + unit
            # One line under every slider, stopped or not (the reason goes below the sliders), so
            # that a stop that comes or goes moves no row under the mouse.
            col.label(text=f"feasible {r['lo']:.4g} – {r['hi']:.4g}{unit}", icon="ERROR" if name in bound else "NONE")
        if name in bound:
            b = bound[name]
            stopped.append((a["label"], b.get("words") or f"the {b['side']} limit of {b['parameter']} ({b['limit']:g})"))
    if stopped:
        box = layout.box()
        box.alert = True
        for label, words in stopped:
            for k, line in enumerate(_wrap(f"{label} stopped: {words}", _chars(context, 60))):
                box.label(text=line, icon="ERROR" if k == 0 else "BLANK1")


def _draw_preview(layout, context):
    """The exact preview: the view, its size, the button, its state and its image."""
    settings = context.scene.flakelab_preview
    box = layout
    box.label(text="The model itself, shaded in milliseconds per slider move")
    box.prop(settings, "camera", text="View", icon="CAMERA_DATA")
    box.prop(settings, "percent")
    row = box.row(align=True)
    row.operator("flakelab.preview", icon="SHADING_RENDERED")
    row.operator("flakelab.preview", text="Rebuild Pass", icon="FILE_REFRESH").rebuild = True
    if preview.state.status:
        for line in _wrap(preview.state.status, _chars(context, 40)):
            box.label(text=line)
    img = bpy.data.images.get(preview.IMAGE)
    if img is not None and preview.state.material == context.material.name and img.preview is not None:
        box.template_icon(icon_value=img.preview.icon_id, scale=10.0)


def _chars(context, default):
    """How many characters of label text fit across the panel (Blender clips a longer label)."""
    region = getattr(context, "region", None)
    width = getattr(region, "width", 0) or 0
    if width <= 0:
        return default
    scale = context.preferences.system.ui_scale if getattr(context, "preferences", None) else 1.0
    # ~6.5 px per character of the UI font at scale 1 (measured on a screenshot), less the box's margins.
    return max(16, int(width / (6.5 * scale)) - 4)


def _wrap(text, width):
    words, line, out = text.split(), "", []
    for w in words:
        if len(line) + len(w) + 1 > width and line:
            out.append(line)
            line = w
        else:
            line = f"{line} {w}".strip()
    return out + ([line] if line else [])


def _nested(parent):
    """The panel inside Blender's Surface panel `parent`, shown for that panel's engines."""
    engines = frozenset(getattr(getattr(bpy.types, parent), "COMPAT_ENGINES", ()))

    def poll(cls, context):
        return context.material is not None and getattr(context, "engine", "") in cls.engines

    name = f"FLAKELAB_PT_paint_in_{parent.split('_')[0].lower()}"
    return type(name, (FLAKELAB_PT_paint,), {"bl_idname": name, "bl_parent_id": parent, "surface_parent": parent, "engines": engines,
                                          "poll": classmethod(poll)})


classes = [FLAKELAB_PT_paint]


def register():
    nested = [_nested(p) for p in SURFACE_PARENTS if hasattr(bpy.types, p)]
    FLAKELAB_PT_paint.nested_engines = frozenset().union(*(c.engines for c in nested))
    classes[1:] = nested
    for c in classes:
        bpy.utils.register_class(c)


def unregister():
    for c in reversed(classes):
        bpy.utils.unregister_class(c)
    del classes[1:]
    FLAKELAB_PT_paint.nested_engines = frozenset()
