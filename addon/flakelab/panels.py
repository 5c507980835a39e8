"""The Flakelab panel in Material Properties. Drawing only: every number shown comes from the
paint stored on the material or from the core."""

import bpy

from . import native, paint as paint_ops, preview, properties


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


class FLAKELAB_PT_paint(bpy.types.Panel):
    bl_idname = "FLAKELAB_PT_paint"
    bl_label = "Flakelab Paint"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "material"

    @classmethod
    def poll(cls, context):
        return context.material is not None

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
        if state.last_error:
            box = layout.box()
            box.alert = True
            box.label(text="Not done; the paint was kept as it was:", icon="ERROR")
            for line in _wrap(state.last_error, 60):
                box.label(text=line)
        if not state.paint_json:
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
        _draw_sliders(layout, context, state, st)
        _draw_environment(layout, context)
        _draw_views(layout, context)
        _draw_preview(layout, context)
        e = paint["effective"]
        col = layout.column(align=True)
        col.label(text=f"Paint: {paint['name']}")
        col.label(text=f"a_eff  {_rgb(e['a_eff'])}")
        col.label(text=f"R_eff  {_rgb(e['r_eff'])}")
        a = st.attributes
        spread = f"glitter spread {a['glitter_spread']:.2f}°   " if "glitter_spread" in a else ""
        col.label(text=f"{spread}η {e['eta']:.3f}   w {e['w']:.4f}")
        c = paint.get("composition")
        if c:
            box = layout.box()
            box.label(text="Composition")
            box.label(text=f"substrate albedo  {_rgb(c['substrate_albedo'])}")
            box.label(text=f"flake reflectance {_rgb(c['flake_reflectance'])}")
            box.label(text=f"{c['flake_density']:.3g} flakes/mm³, {c['flake_area']:.0f} µm², {c['thickness']:.1f} µm")
            populations = len(c.get("flakes") or [None])
            box.label(text=f"{c.get('flake_kind', 'translucent')} flakes, {populations} population{'s' if populations > 1 else ''}")
        f = paint.get("fit")
        if f:
            box = layout.box()
            worst = max(f["per_geometry"], key=lambda g: g["log_rms"], default=None)
            where = f", worst at {worst['incidence_deg']:g}° incidence" if worst else ""
            box.label(text=f"Fit: {native.core.fit_judgement(f['log_rms'])} (RMS log error {f['log_rms']:.3f}{where}), {f['samples']} samples")
            for pop in f.get("populations", []):
                box.label(text=f"  flake population {pop['spread_deg']:.2f}° ± {pop['spread_deg_se']:.2f}°, R_eff {_rgb(pop['r_eff'])}")
            for g in f["per_geometry"]:
                box.label(text=f"  incidence {g['incidence_deg']:g}°: {g['log_rms']:.3f}")
            for w in f.get("warnings", []):
                box.label(text=w, icon="INFO")
        r = st.readings
        box = layout.box()
        box.label(text=f"Readings: flop index {r['flop_index']:.2f}")
        for a in r["multi_angle"]:
            lab = a["lab"]
            box.label(text=f"  {a['aspecular_deg']:>5g}°  L* {lab['l']:.1f}  a* {lab['a']:.1f}  b* {lab['b']:.1f}")
        box.label(text="  gloss " + ", ".join(f"{g['incidence_deg']:g}°: {g['gloss_units']:.1f} GU" for g in r["gloss"]))


def _draw_sliders(layout, context, state, st):
    """The appearance sliders, each with its feasible range now and the limit that binds there
    (the last move's, from the paint's state)."""
    ranges = st.ranges
    bound = {m["attribute"]: m["binding"] for m in (st.report or {}).get("moves", []) if m.get("binding")}
    box = layout.box()
    row = box.row()
    row.label(text="Appearance", icon="SHADING_RENDERED")
    row.prop(state, "sparkle")
    for a in properties.SLIDERS:
        name = a["name"]
        col = box.column(align=True)
        row = col.row(align=True)
        if name in bound:
            row.alert = True
        row.prop(state, name)
        r = ranges.get(name)
        if r:
            unit = properties.UNITS.get(name, "")
            col.label(text=f"feasible {r['lo']:.4g} – {r['hi']:.4g}{unit}")
        if name in bound:
            b = bound[name]
            words = b.get("words") or f"the {b['side']} limit of {b['parameter']} ({b['limit']:g})"
            for k, line in enumerate(_wrap(f"Stopped: {words}", _chars(context, 60))):
                col.label(text=line, icon="ERROR" if k == 0 else "BLANK1")


def _draw_preview(layout, context):
    """The exact preview: the view, its size, the button, its state and its image."""
    settings = context.scene.flakelab_preview
    box = layout.box()
    box.label(text="Exact Preview (the model itself)", icon="IMAGE_DATA")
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


classes = (FLAKELAB_PT_paint,)


def register():
    for c in classes:
        bpy.utils.register_class(c)


def unregister():
    for c in reversed(classes):
        bpy.utils.unregister_class(c)
