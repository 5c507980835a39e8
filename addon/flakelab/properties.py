"""Paint state on the material: saved in the .blend, restored on reload, undoable.

The paint file's JSON is the state; the sliders mirror its appearance attributes. Moving a slider
asks the core for the design move (`flakelab.design`): the new paint, the value actually reached
(clamped at a manufacturing limit) and every attribute's feasible range, which the panel shows.
"""

import bpy

from . import native

#: (attribute, label, soft min, soft max, step) — the attributes of rust/core/src/design.rs.
SLIDERS = (
    ("shade_hue", "Shade Hue", 0.0, 360.0, 100),
    ("shade_saturation", "Shade Saturation", 0.0, 1.0, 1),
    ("shade_lightness", "Shade Lightness", 0.0, 1.0, 1),
    ("gloss_spread", "Gloss Spread", 0.23, 20.0, 10),
    ("glitter_hue", "Glitter Hue", 0.0, 360.0, 100),
    ("glitter_saturation", "Glitter Saturation", 0.0, 1.0, 1),
    ("glitter_intensity", "Glitter Intensity", 0.0, 1.0, 1),
    ("glitter_spread", "Glitter Spread", 1.0, 25.0, 10),
    ("sparkle_density", "Sparkle Density", 0.0, 20000.0, 1000),
    ("sparkle_size", "Sparkle Size", 5.0, 60.0, 10),
    ("glitter_sharpness", "Glitter Sharpness", 0.0, 1.0, 1),
)
UNITS = {"shade_hue": "°", "glitter_hue": "°", "gloss_spread": "°", "glitter_spread": "°", "sparkle_density": "/mm²", "sparkle_size": "µm"}

# Set while the add-on writes slider values itself, so that their update callbacks do nothing.
_syncing = False


def _slider_update(name):
    def update(self, context):
        if _syncing or native.core is None or not self.paint_json:
            return
        from . import paint as paint_ops

        paint_ops.move(self.id_data, name, getattr(self, name))

    return update


def _sparkle_update(self, context):
    if native.core is None or not self.paint_json:
        return
    from . import material

    material.apply(self.id_data, native.core, self.paint_json)


def sync_sliders(state, attributes):
    """Writes the paint's attribute values into the sliders without triggering a design move."""
    global _syncing
    _syncing = True
    try:
        for name, *_ in SLIDERS:
            if name in attributes:
                setattr(state, name, attributes[name])
    finally:
        _syncing = False


def _annotations():
    ann = {
        "paint_json": bpy.props.StringProperty(name="Paint", description="The paint file (flakelab.paint/2) of this material"),
        "source": bpy.props.StringProperty(name="Source", description="The measurement or preset the paint came from"),
        "last_error": bpy.props.StringProperty(name="Last error", description="Why the last import failed (the paint was left as it was)"),
        "design_json": bpy.props.StringProperty(name="Design report", description="Feasible ranges and the last binding limit (from the core)"),
        "readings_json": bpy.props.StringProperty(name="Readings", description="Instrument readings of the paint (from the core)"),
    }
    ann["sparkle"] = bpy.props.BoolProperty(
        name="Sparkle", default=False, update=_sparkle_update,
        description="Render discrete flakes (glints) instead of their average, the flake lobe",
    )
    for name, label, lo, hi, step in SLIDERS:
        ann[name] = bpy.props.FloatProperty(
            name=label, soft_min=lo, soft_max=hi, step=step, precision=3,
            description=f"{label} ({UNITS.get(name, 'dimensionless')}); the others stay as they are", update=_slider_update(name),
        )
    return ann


FlakelabPaintState = type("FlakelabPaintState", (bpy.types.PropertyGroup,), {"__annotations__": _annotations()})


def _preview_camera_items(self, context):
    from . import preview

    cams = preview.cameras(context.scene) if context is not None and context.scene is not None else []
    return [(c.name, preview.view_name(c), f"The view of camera {c.name}") for c in cams] or [("", "(no camera)", "")]


def _preview_update(self, context):
    from . import preview

    mat = bpy.data.materials.get(preview.active.get("material") or "")
    cam = context.scene.objects.get(self.camera) if self.camera else None
    if mat is None or cam is None or native.core is None:
        return
    try:
        preview.refresh(context, mat, cam, self.percent)  # switching views: instant once its pass exists
    except (native.core.FlakelabError, ValueError, RuntimeError, OSError) as err:
        preview.last["status"] = f"preview not updated: {err}"


class FlakelabPreviewSettings(bpy.types.PropertyGroup):
    camera: bpy.props.StringProperty(name="View", description="The camera whose view the exact preview shows", update=_preview_update)
    percent: bpy.props.IntProperty(
        name="Size", default=50, min=5, max=100, subtype="PERCENTAGE", update=_preview_update,
        description="The preview's size, per cent of the render resolution (a new size needs a new pass)",
    )


def register():
    bpy.utils.register_class(FlakelabPaintState)
    bpy.utils.register_class(FlakelabPreviewSettings)
    bpy.types.Material.flakelab = bpy.props.PointerProperty(type=FlakelabPaintState)
    bpy.types.Scene.flakelab_preview = bpy.props.PointerProperty(type=FlakelabPreviewSettings)


def unregister():
    del bpy.types.Scene.flakelab_preview
    del bpy.types.Material.flakelab
    bpy.utils.unregister_class(FlakelabPreviewSettings)
    bpy.utils.unregister_class(FlakelabPaintState)
