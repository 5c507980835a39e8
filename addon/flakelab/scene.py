"""The default scene, built by script: a rounded, car-like body and a sphere whose curvature shows
the flop (every angle between the surface and the light and viewer at once), on a grey floor, lit
by a key, a fill and a rim area light under a dim sky, with the predefined cameras; or under an
environment (`set_environment`): one of Blender's bundled studio-light HDRIs by name, or the user's
own `.exr`/`.hdr`.

Geometry comes from bmesh (no operators, so it builds in `--background` and from any context)."""

import contextlib
import math
import os
import sys
import tempfile

import bmesh
import bpy
from mathutils import Matrix, Vector

COLLECTION = "Flakelab Scene"
#: Predefined views: name → (location, target, lens mm).
CAMERAS = {
    "front": ((0.55, -8.0, 1.2), (0.55, 0.0, 0.5), 50.0),
    "side": ((7.8, 0.0, 1.2), (0.0, 0.0, 0.55), 50.0),
    "three_quarter": ((5.2, -5.6, 2.4), (0.0, 0.0, 0.45), 50.0),
    # The sphere's highlight from 0.45 m (≈ 0.4 mm, a few flakes, per pixel at 480 px): sparkle shows.
    "close_up": ((2.44, -1.27, 1.21), (2.26, -1.08, 0.83), 100.0),
}
#: The area lights: name → (location, target, size m, power W).
LIGHTS = {
    "key": ((4.0, -3.0, 5.0), (0.0, 0.0, 0.5), 2.0, 350.0),
    "fill": ((-5.0, -2.0, 2.5), (0.0, 0.0, 0.5), 4.0, 90.0),
    "rim": ((-1.0, 5.0, 3.5), (0.0, 0.0, 0.5), 1.5, 250.0),
}


def _aim(obj, target):
    d = (Vector(target) - obj.location).normalized()
    obj.rotation_euler = d.to_track_quat("-Z", "Y").to_euler()


def _mesh_object(name, build, collection, smooth=True):
    mesh = bpy.data.meshes.new(name)
    bm = bmesh.new()
    build(bm)
    if smooth:
        for f in bm.faces:
            f.smooth = True
    bm.to_mesh(mesh)
    bm.free()
    obj = bpy.data.objects.new(name, mesh)
    collection.objects.link(obj)
    return obj


def _body(bm):
    """A rounded box 2.6 × 1.3 × 0.8 m: a cube pushed towards a superellipsoid, subdivided."""
    bmesh.ops.create_cube(bm, size=1.0)
    bmesh.ops.subdivide_edges(bm, edges=bm.edges[:], cuts=10, use_grid_fill=True)
    for v in bm.verts:
        p = v.co * 2.0  # in [−1, 1]³
        # Superellipsoid-like rounding: normalise with a 4-norm, so faces stay flat-ish.
        n = (abs(p.x) ** 4 + abs(p.y) ** 4 + abs(p.z) ** 4) ** 0.25
        q = p / max(n, 1e-9)
        v.co = Vector((1.3 * q.x, 0.65 * q.y, 0.4 * q.z + 0.45 + 0.08 * (1 - q.x * q.x) * max(q.z, 0)))


def _sphere(bm):
    bmesh.ops.create_uvsphere(bm, u_segments=64, v_segments=32, radius=0.45, matrix=Matrix.Translation((2.1, -0.9, 0.45)))


def _floor(bm):
    bmesh.ops.create_grid(bm, x_segments=1, y_segments=1, size=60.0)


def build(scene=None, paint_material=None):
    """Builds (or rebuilds) the default scene in `scene`; the paint objects get `paint_material`.
    Returns {"paint": [objects], "cameras": {name: camera}, "lights": {...}}."""
    scene = scene or bpy.context.scene
    # Only this scene's own default scene is replaced: another scene's (a user's file with its
    # own) is left alone, and the new collection takes a free name.
    old = parts_collection(scene)
    if old is not None:
        for o in list(old.objects):
            bpy.data.objects.remove(o, do_unlink=True)
        bpy.data.collections.remove(old)
    col = bpy.data.collections.new(COLLECTION)
    col[PART] = "collection"
    scene.collection.children.link(col)
    body = _mesh_object("Flakelab Body", _body, col)
    sphere = _mesh_object("Flakelab Sphere", _sphere, col)
    floor = _mesh_object("Flakelab Floor", _floor, col, smooth=False)
    body[PART], sphere[PART], floor[PART] = "paint", "paint", "floor"
    grey = bpy.data.materials.get("Flakelab Floor") or bpy.data.materials.new("Flakelab Floor")
    grey.diffuse_color = (0.18, 0.18, 0.18, 1.0)
    if bpy.app.version < (5, 0, 0):
        grey.use_nodes = True
    bsdf = next((n for n in grey.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled"), None)
    if bsdf is not None:
        bsdf.inputs[0].default_value = (0.18, 0.18, 0.18, 1.0)
        rough = next(s for s in bsdf.inputs if s.identifier == "Roughness")
        rough.default_value = 0.8
    floor.data.materials.append(grey)
    if paint_material is not None:
        for o in (body, sphere):
            o.data.materials.append(paint_material)
    cameras = {}
    for name, (loc, target, lens) in CAMERAS.items():
        cam = bpy.data.objects.new(f"Flakelab Camera {name}", bpy.data.cameras.new(f"Flakelab Camera {name}"))
        cam.location = loc
        cam.data.lens = lens
        _aim(cam, target)
        col.objects.link(cam)
        cam[PART] = f"camera:{name}"
        cameras[name] = cam
    scene.camera = cameras["three_quarter"]
    lights = {}
    for name, (loc, target, size, power) in LIGHTS.items():
        light = bpy.data.objects.new(f"Flakelab Light {name}", bpy.data.lights.new(f"Flakelab Light {name}", "AREA"))
        light.data.size = size
        light.data.energy = power
        light.location = loc
        _aim(light, target)
        col.objects.link(light)
        light[PART] = f"light:{name}"
        lights[name] = light
    set_environment(scene, SKY)
    return {"paint": [body, sphere], "floor": floor, "cameras": cameras, "lights": lights}


#: The custom property that marks the default scene's parts (names may take a .001 suffix).
PART = "flakelab_part"
#: The scene the panel's predefined views are rendered in: the add-on's own, beside the user's.
STUDIO = "Flakelab Studio"


def parts_collection(scene):
    """The default scene's collection linked in `scene`, or None."""
    return next((c for c in scene.collection.children if c.get(PART) == "collection"), None)


def parts(scene):
    """The default scene's parts in `scene`, as `build` returns them; None where any is missing."""
    col = parts_collection(scene)
    if col is None:
        return None
    found = {"paint": [], "floor": None, "cameras": {}, "lights": {}}
    for o in col.objects:
        kind, _, name = str(o.get(PART, "")).partition(":")
        if kind == "paint":
            found["paint"].append(o)
        elif kind == "floor":
            found["floor"] = o
        elif kind in ("camera", "light"):
            found[kind + "s"][name] = o
    complete = len(found["paint"]) == 2 and found["floor"] is not None
    complete = complete and set(found["cameras"]) == set(CAMERAS) and set(found["lights"]) == set(LIGHTS)
    return found if complete else None


def studio(paint_material=None):
    """The Flakelab Studio: a scene of its own (made, or remade where a part is missing) holding
    the default scene, with `paint_material` on the body and the sphere. The user's scenes,
    objects and settings are never touched. Returns (scene, parts)."""
    sc = bpy.data.scenes.get(STUDIO) or bpy.data.scenes.new(STUDIO)
    found = parts(sc)
    if found is None:
        found = build(sc, paint_material)
    elif paint_material is not None:
        for o in found["paint"]:
            if o.data.materials[0] != paint_material:
                o.data.materials[0] = paint_material
    return sc, found


#: The HDRIs Blender ships with its data files (CC0, `datafiles/studiolights/world`), by name.
BUNDLED_ENVIRONMENTS = ("studio", "city", "courtyard", "forest", "interior", "night", "sunrise", "sunset")
#: The dim uniform sky of the default scene.
SKY = "sky"
SKY_COLOR = (0.06, 0.07, 0.08, 1.0)


def environment_path(environment):
    """The image file of an environment: a bundled HDRI's by name, or the user's file; a
    ValueError naming the problem otherwise."""
    if environment in BUNDLED_ENVIRONMENTS:
        folder = bpy.utils.system_resource("DATAFILES", path="studiolights/world")
        path = os.path.join(folder or "", f"{environment}.exr")
        if not folder or not os.path.isfile(path):
            raise ValueError(f"environment '{environment}': this Blender ({bpy.app.version_string}) has no bundled {environment}.exr "
                             f"(looked in {folder or 'its data files'})")
        return path
    if os.path.splitext(environment)[1].lower() not in {".exr", ".hdr"}:
        raise ValueError(f"environment '{environment}': not one of {', '.join((SKY,) + BUNDLED_ENVIRONMENTS)}, "
                         "nor an .exr or .hdr file")
    if not os.path.isfile(environment):
        raise ValueError(f"environment {environment}: no such file")
    return os.path.abspath(environment)


#: Under an environment at automatic strength, the irradiance on an upward-facing surface
#: (W/m²): a white diffuser (albedo 0.9) facing up reads 0.72 in the Standard view, so a white
#: pearl keeps its highlights and a black metallic its reflections.
AUTO_IRRADIANCE = 2.5


def upward_irradiance(image):
    """The irradiance (luminance, W/m² per unit strength) an environment image gives a surface
    facing up (the core's `upward_irradiance`, ∫ L cos θ dω over the upper half)."""
    import numpy as np

    from . import native

    px = np.empty(image.size[0] * image.size[1] * image.channels, dtype=np.float32)
    image.pixels.foreach_get(px)
    return native.core._native.upward_irradiance(px, image.size[0], image.size[1], image.channels)


def set_environment(scene, environment=SKY, strength=1.0, rotation_deg=0.0, studio_lights=None):
    """Lights `scene` by `environment` (SKY, a bundled HDRI's name, or an .exr/.hdr file) at
    `strength` (None: automatic, the upward irradiance AUTO_IRRADIANCE), turned by `rotation_deg`
    about the vertical. The default scene's key, fill and rim lights render under the sky and are
    off under an environment (the HDRI is the studio), unless `studio_lights` says otherwise. The
    image is loaded before anything changes: a missing or unreadable file is a ValueError naming
    it, and the scene keeps its world and lights."""
    if (strength is not None and (not math.isfinite(strength) or strength < 0)) or not math.isfinite(rotation_deg):
        raise ValueError(f"environment strength {strength} and rotation {rotation_deg}°: a strength ≥ 0 and a finite rotation are needed")
    image = None
    if environment != SKY:
        path = environment_path(environment)
        try:
            image = bpy.data.images.load(path, check_existing=True)
            if image.size[0] == 0 or image.size[1] == 0:
                raise RuntimeError("no pixels")
        except RuntimeError as err:
            raise ValueError(f"environment {path}: Blender cannot read it as an image ({err})") from None
        if strength is None:
            up = upward_irradiance(image)
            if not up > 0.0:
                raise ValueError(f"environment {path}: no light from above, so no automatic strength (give one)")
            strength = AUTO_IRRADIANCE / up
    elif strength is None:
        strength = 1.0
    lights_on = (environment == SKY) if studio_lights is None else bool(studio_lights)
    col = parts_collection(scene)
    for o in (col.objects if col is not None else []):
        if str(o.get(PART, "")).startswith("light:"):
            o.hide_render = not lights_on
    world = bpy.data.worlds.get("Flakelab Sky") or bpy.data.worlds.new("Flakelab Sky")
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    nt = world.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputWorld")
    bg = nt.nodes.new("ShaderNodeBackground")
    bg.location, out.location = (-200, 0), (0, 0)
    nt.links.new(bg.outputs[0], out.inputs["Surface"])
    bg.inputs["Strength"].default_value = strength
    if image is None:
        bg.inputs["Color"].default_value = SKY_COLOR
    else:
        coord = nt.nodes.new("ShaderNodeTexCoord")
        mapping = nt.nodes.new("ShaderNodeMapping")
        tex = nt.nodes.new("ShaderNodeTexEnvironment")
        coord.location, mapping.location, tex.location = (-1000, 0), (-800, 0), (-550, 0)
        tex.image = image
        mapping.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(rotation_deg))
        nt.links.new(coord.outputs["Generated"], mapping.inputs["Vector"])
        nt.links.new(mapping.outputs["Vector"], tex.inputs["Vector"])
        nt.links.new(tex.outputs["Color"], bg.inputs["Color"])
    world["flakelab_environment"] = environment
    world["flakelab_strength"] = strength
    scene.world = world
    return world


class Saved:
    """Remembers attributes and puts them back, so a pass or a render leaves the user's scene as
    it was (also when it fails: `restore` in a `finally`)."""

    def __init__(self):
        self.items = []

    def set(self, obj, attr, value):
        self.items.append((obj, attr, getattr(obj, attr)))
        setattr(obj, attr, value)

    def remember(self, obj, attr):
        """Records a value that setting another attribute may change (and puts it back)."""
        self.items.append((obj, attr, getattr(obj, attr)))

    def restore(self):
        # Last set, first restored: a value recorded before another setting changed it (the
        # colour depth before the format, `remember`) is put back after that setting.
        for obj, attr, value in reversed(self.items):
            try:
                setattr(obj, attr, value)
            except (ReferenceError, AttributeError, TypeError):
                pass
        self.items = []


def configure_render(scene, width, height, samples, engine="CYCLES", saved=None, sparkle=False):
    """Deterministic Cycles settings: CPU, adaptive sampling (Cycles' default noise threshold),
    and Blender's denoiser where the build has it — but not over sparkle, whose single-pixel
    glints a denoiser takes for noise and erases. With `saved` (a `Saved`), every value changed
    is remembered, to be put back by `saved.restore()`."""
    saved = saved or Saved()
    r, c = scene.render, scene.cycles
    saved.set(r, "engine", engine)
    saved.set(r, "resolution_x", width)
    saved.set(r, "resolution_y", height)
    saved.set(r, "resolution_percentage", 100)
    if engine == "CYCLES":
        saved.set(c, "device", "CPU")
        saved.set(c, "samples", samples)
        saved.set(c, "seed", 0)
        saved.set(c, "use_adaptive_sampling", True)
        saved.set(c, "use_denoising", bool(getattr(bpy.app.build_options, "openimagedenoise", False)) and not sparkle)
        # Glossy paint on a diffuse floor makes caustics that only fireflies can show at
        # these sample counts: off, and indirect light clamped.
        saved.set(c, "caustics_reflective", False)
        saved.set(c, "caustics_refractive", False)
        saved.set(c, "sample_clamp_indirect", 5.0)
    saved.set(scene.view_settings, "view_transform", "Standard")
    # The depth first: changing the format may change it.
    saved.remember(r.image_settings, "color_depth")
    if bpy.app.version >= (5, 0, 0):
        # Blender 5 resets the format when the media type changes: the format is put back after it.
        saved.remember(r.image_settings, "file_format")
        saved.set(r.image_settings, "media_type", "IMAGE")
    saved.set(r.image_settings, "file_format", "PNG")
    saved.set(r.image_settings, "color_depth", "8")
    return saved


#: Set (FLAKELAB_VERBOSE=1, or the batch's --verbose) to see the renderer's own log.
VERBOSE_ENV = "FLAKELAB_VERBOSE"


@contextlib.contextmanager
def _renderer_log_hidden():
    """Cycles writes a line per stage and sample to the process's stdout; a person reading a
    batch wants one line per view. The log is kept aside and printed (its last lines, to stderr)
    only where the render fails."""
    if os.environ.get(VERBOSE_ENV) == "1":
        yield
        return
    sys.stdout.flush()
    saved = os.dup(1)
    with tempfile.TemporaryFile() as log:
        os.dup2(log.fileno(), 1)
        failed = False
        try:
            yield
        except BaseException:
            failed = True
            raise
        finally:
            sys.stdout.flush()
            os.dup2(saved, 1)
            os.close(saved)
            if failed:
                log.seek(0)
                tail = log.read().decode("utf-8", "replace").splitlines()[-20:]
                print("the renderer's last lines:\n  " + "\n  ".join(tail), file=sys.stderr)


def render(scene, write_still=True):
    """Renders `scene` (not necessarily the window's) with Blender's renderer, its log hidden
    unless asked for (`VERBOSE_ENV`)."""
    with _renderer_log_hidden():
        bpy.ops.render.render(write_still=write_still, scene=scene.name)
