"""Paint state on the material: saved in the .blend, restored on reload, undoable.

The paint file's JSON is the state; the sliders mirror its appearance attributes. Moving a slider
asks the core for the design move (one call, `paint.move`): the new paint, the value actually
reached (clamped at a manufacturing limit) and every attribute's feasible range, which the panel
shows. The sliders themselves — names, labels, units, ranges, tooltips — are the core's attribute
table (`flakelab.attribute_table`), not typed again here.
"""

import colorsys
import math

import bpy

from . import native, paint as paint_ops, preview


def _step(lo, hi):
    """Blender's step (hundredths of the value per click): a power of ten near 1 % of the range."""
    return 100.0 * 10.0 ** math.floor(math.log10(max(hi - lo, 1e-9) / 100.0))


#: The appearance sliders, from the core: dicts of name, label, unit, symbol, slider_min,
#: slider_max and description. Empty when the core could not be loaded (the panel says why).
SLIDERS = tuple(native.core.attribute_table()) if native.core is not None else ()
#: The unit shown beside each attribute's values.
UNITS = {a["name"]: a["symbol"] for a in SLIDERS}


def _slider_update(name):
    def update(self, context):
        if paint_ops.syncing() or native.core is None or not self.paint_json:
            return
        paint_ops.move(self.id_data, name, getattr(self, name))

    return update


def _sparkle_update(self, context):
    if native.core is None or not self.paint_json:
        return
    paint_ops.set_sparkle(self.id_data, self.sparkle)


def _colour_update(names):
    """A colour picked in Blender's picker: its HSL as the three attributes, one design move."""
    def update(self, context):
        if paint_ops.syncing() or native.core is None or not self.paint_json:
            return
        h, l, s = colorsys.rgb_to_hls(*(min(max(v, 0.0), 1.0) for v in getattr(self, names[0])))
        paint_ops.move_many(self.id_data, [(names[1], 360.0 * h), (names[2], s), (names[3], l)])

    return update


#: Swatches of the readings' flop strip: a colour per aspecular angle of the multi-angle readings.
FLOP_SWATCHES = 8
#: Decimals shown per unit: a hue in tenths of a degree, a density in whole glints.
PRECISION = {"°": 1, "/mm²": 0, "µm": 1}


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
    for a in SLIDERS:
        lo, hi = a["slider_min"], a["slider_max"]
        unit = f" ({a['symbol']})" if a["symbol"] else ""
        # Hard min/max: a typed value beyond what any paint allows is clamped there, as a drag is.
        ann[a["name"]] = bpy.props.FloatProperty(
            name=a["label"] + unit, soft_min=lo, soft_max=hi, min=a["min"], max=a["max"], step=_step(lo, hi),
            precision=PRECISION.get(a["symbol"], 3),
            description=f"{a['description']}. The other attributes stay as they are", update=_slider_update(a["name"]),
        )
    for prop, names in paint_ops.COLOURS.items():
        what = "shade (the colour away from the highlight)" if prop.startswith("shade") else "glitter (the flakes' glow; lightness is its intensity)"
        ann[prop] = bpy.props.FloatVectorProperty(
            name=prop.split("_")[0].title(), subtype="COLOR", size=3, min=0.0, max=1.0, update=_colour_update((prop, *names)),
            description=f"The {what}, picked in Blender's colour picker: its hue, saturation and lightness move the three sliders below at once",
        )
    for k in range(FLOP_SWATCHES):
        ann[f"flop_{k}"] = bpy.props.FloatVectorProperty(
            name=f"Reading {k + 1}", subtype="COLOR", size=3, min=0.0, soft_max=1.0,
            description="The paint's colour at this aspecular angle (the multi-angle reading; shown, not edited)",
        )
    return ann


FlakelabPaintState = type("FlakelabPaintState", (bpy.types.PropertyGroup,), {"__annotations__": _annotations()})


def _preview_update(self, context):
    mat = bpy.data.materials.get(preview.state.material or "")
    cam = self.camera
    if mat is None or cam is None or cam.type != "CAMERA" or cam.name not in context.scene.objects or native.core is None:
        return
    try:
        preview.refresh(context, mat, cam, self.percent)  # switching views: instant once its pass exists
    except (native.core.FlakelabError, ValueError, RuntimeError, OSError) as err:
        preview.state.status = f"preview not updated: {err}"


def _is_camera(self, obj):
    return obj.type == "CAMERA"


class FlakelabPreviewSettings(bpy.types.PropertyGroup):
    camera: bpy.props.PointerProperty(
        name="View", type=bpy.types.Object, poll=_is_camera, update=_preview_update,
        description="The camera whose view the exact preview shows (cameras only)",
    )
    percent: bpy.props.IntProperty(
        name="Size", default=50, min=5, max=100, subtype="PERCENTAGE", update=_preview_update,
        description="The preview's size, per cent of the render resolution (a new size needs a new pass)",
    )


class FlakelabViewsSettings(bpy.types.PropertyGroup):
    """Where and how Render Predefined Views renders (the Flakelab Studio's cameras)."""

    directory: bpy.props.StringProperty(
        name="Output", subtype="DIR_PATH", default="",
        description="The folder the views and the contact sheet go to. Empty: flakelab_views next to the .blend "
                    "(in your home folder while the file is unsaved)",
    )
    size: bpy.props.EnumProperty(name="Size", default="640x480", items=[
        ("320x240", "320 × 240", "Quick look"),
        ("640x480", "640 × 480", "The contact sheet's size"),
        ("1280x960", "1280 × 960", "Single flakes resolved in the close-up"),
        ("1920x1440", "1920 × 1440", "Print"),
    ])
    samples: bpy.props.IntProperty(name="Samples", default=64, min=1, soft_max=1024,
                                   description="Cycles samples per pixel (more: less noise, slower)")


#: The environments the panel offers: the dim sky, Blender's bundled HDRIs (`scene.py`), a file.
ENVIRONMENT_ITEMS = [("sky", "Dim Sky", "The default scene's dim, uniform sky")] + [
    (n, n.title(), f"Blender's bundled {n}.exr (datafiles/studiolights/world)")
    for n in ("studio", "city", "courtyard", "forest", "interior", "night", "sunrise", "sunset")
] + [("FILE", "File…", "Your own .exr or .hdr environment")]


class FlakelabEnvironmentSettings(bpy.types.PropertyGroup):
    """The light around the scene for the predefined views (Set Environment applies it; Render
    Predefined Views uses it)."""

    # The studio look by default in Blender (the batch keeps the dim sky unless --environment says so).
    environment: bpy.props.EnumProperty(name="Environment", items=ENVIRONMENT_ITEMS, default="studio")
    file: bpy.props.StringProperty(name="File", subtype="FILE_PATH", description="An .exr or .hdr equirectangular environment")
    auto_strength: bpy.props.BoolProperty(name="Auto", default=True,
                                          description="The strength that gives an upward-facing surface 2.5 W/m² (a white card reads 0.72)")
    strength: bpy.props.FloatProperty(name="Strength", default=1.0, min=0.0, soft_max=5.0)
    rotation: bpy.props.FloatProperty(name="Rotation", default=0.0, min=-360.0, max=360.0, description="About the vertical, degrees")
    studio_lights: bpy.props.EnumProperty(name="Studio Lights", default="AUTO", items=[
        ("AUTO", "Auto", "The key, fill and rim lights on under the sky, off under an environment"),
        ("ON", "On", "The key, fill and rim lights on"),
        ("OFF", "Off", "The key, fill and rim lights off"),
    ])

    def chosen(self):
        """(name or file, strength or None for automatic, rotation °, studio lights or None for
        automatic) as `scene.set_environment` takes them."""
        env = bpy.path.abspath(self.file) if self.environment == "FILE" else self.environment
        lights = {"AUTO": None, "ON": True, "OFF": False}[self.studio_lights]
        return env, None if self.auto_strength else self.strength, self.rotation, lights


def register():
    bpy.utils.register_class(FlakelabPaintState)
    bpy.utils.register_class(FlakelabPreviewSettings)
    bpy.utils.register_class(FlakelabEnvironmentSettings)
    bpy.utils.register_class(FlakelabViewsSettings)
    bpy.types.Material.flakelab = bpy.props.PointerProperty(type=FlakelabPaintState)
    bpy.types.Scene.flakelab_preview = bpy.props.PointerProperty(type=FlakelabPreviewSettings)
    bpy.types.Scene.flakelab_environment = bpy.props.PointerProperty(type=FlakelabEnvironmentSettings)
    bpy.types.Scene.flakelab_views = bpy.props.PointerProperty(type=FlakelabViewsSettings)


def unregister():
    del bpy.types.Scene.flakelab_views
    del bpy.types.Scene.flakelab_environment
    del bpy.types.Scene.flakelab_preview
    del bpy.types.Material.flakelab
    bpy.utils.unregister_class(FlakelabViewsSettings)
    bpy.utils.unregister_class(FlakelabEnvironmentSettings)
    bpy.utils.unregister_class(FlakelabPreviewSettings)
    bpy.utils.unregister_class(FlakelabPaintState)
