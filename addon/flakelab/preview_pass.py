"""The exact preview's Cycles pass ([Ershov2004] Sect. 8): for one view, the backdrop and the
G-buffer (position, shading normal, paint mask, per light its irradiance with shadows) rendered
by Cycles and written as one file for the core; the scene's digest that says when a pass is
stale. Every render setting it touches is put back, also when a render fails.

bpy stays here; the cache of passes and the preview image are `preview.py`'s."""

import hashlib
import json
import math
import os
import tempfile

import bpy
import numpy as np
from mathutils import Vector

from . import native, preview_trace
from .scene import Saved, render as render_scene

FORMAT = "flakelab.gbuffer/2"
GROUP = "flakelab_"
#: Directions the environment is importance-sampled into (median cut in the core).
ENV_DIRECTIONS = 16
PASS_SAMPLES = 16
BACKDROP_SAMPLES = 32


def _hash_floats(h, values):
    h.update(json.dumps([round(float(v), 7) for v in values]).encode())


def _paint_objects(scene, mat):
    return [o for o in scene.objects if o.type == "MESH" and any(s.material == mat for s in o.material_slots) and not o.hide_render]


def _lights(scene):
    return [o for o in scene.objects if o.type == "LIGHT" and not o.hide_render and o.visible_get()]


def _environment_rotation(world):
    """The angle (radians) about the vertical by which a Mapping node before the world's
    Environment Texture turns it (`scene.set_environment`), 0 without one."""
    tex = next((n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeTexEnvironment"), None) if world and world.node_tree else None
    vec = tex.inputs["Vector"] if tex is not None else None
    if vec is None or not vec.is_linked or vec.links[0].from_node.bl_idname != "ShaderNodeMapping":
        return 0.0
    return float(vec.links[0].from_node.inputs["Rotation"].default_value[2])


def _world_environment(world):
    """(rgb strength, image or None) of a world's Background node."""
    if world is None or world.node_tree is None:
        return (0.0, 0.0, 0.0), None
    bg = next((n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground"), None)
    if bg is None:
        return (0.0, 0.0, 0.0), None
    strength = bg.inputs["Strength"].default_value if not bg.inputs["Strength"].is_linked else 1.0
    col = bg.inputs["Color"]
    if col.is_linked:
        src = col.links[0].from_node
        if src.bl_idname == "ShaderNodeTexEnvironment" and src.image is not None:
            return (strength, strength, strength), src.image
    c = col.default_value
    return (c[0] * strength, c[1] * strength, c[2] * strength), None


def scene_key(scene, camera, mat, size):
    """A digest of everything the pass depends on: the paint objects and every other visible
    mesh (transform and vertices), the camera, the lights, the world, the size, the Blender
    version. Moving a vertex, a light or the camera changes it; a slider move does not."""
    h = hashlib.sha256()
    h.update(f"{FORMAT}|{bpy.app.version_string}|{size[0]}x{size[1]}|{camera.name}".encode())
    depsgraph = bpy.context.evaluated_depsgraph_get()
    paint = set(_paint_objects(scene, mat))
    for o in sorted(scene.objects, key=lambda o: o.name):
        if o.hide_render or not o.visible_get():
            continue
        h.update(f"|{o.name}|{o.type}".encode())
        _hash_floats(h, [v for row in o.matrix_world for v in row])
        if o.type == "MESH":
            ev = o.evaluated_get(depsgraph)
            mesh = ev.data
            n = len(mesh.vertices)
            co = np.empty(3 * n, dtype=np.float32)
            mesh.vertices.foreach_get("co", co)
            h.update(f"{n}|{o in paint}".encode())
            h.update(co.tobytes())
        elif o.type == "LIGHT":
            d = o.data
            vals = [d.energy, *d.color, getattr(d, "shadow_soft_size", 0.0), getattr(d, "size", 0.0), getattr(d, "size_y", 0.0), getattr(d, "angle", 0.0), getattr(d, "spot_size", 0.0), getattr(d, "spot_blend", 0.0)]
            h.update(f"{d.type}|{getattr(d, 'shape', '')}".encode())
            _hash_floats(h, vals)
        elif o.type == "CAMERA":
            d = o.data
            h.update(f"{d.type}|{d.sensor_fit}".encode())
            _hash_floats(h, [d.lens, d.sensor_width, d.sensor_height, d.ortho_scale, d.shift_x, d.shift_y])
    rgb, image = _world_environment(scene.world)
    _hash_floats(h, rgb)
    if image is not None:
        h.update(f"{image.name}|{image.filepath}|{tuple(image.size)}".encode())
        _hash_floats(h, [_environment_rotation(scene.world)])
    return h.hexdigest()[:32]


def _camera_meta(cam, size):
    m = cam.matrix_world
    forward = (m.to_3x3() @ Vector((0.0, 0.0, -1.0))).normalized()
    d = cam.data
    ortho = d.type == "ORTHO"
    if ortho:
        scale = d.ortho_scale / max(size)
    else:
        sensor = d.sensor_height if d.sensor_fit == "VERTICAL" else d.sensor_width
        if d.sensor_fit == "AUTO":
            sensor = d.sensor_width
        across = size[1] if d.sensor_fit == "VERTICAL" else max(size) if d.sensor_fit == "AUTO" else size[0]
        scale = sensor / d.lens / across  # radians per pixel at the centre
    return {"position": list(m.translation), "forward": list(forward), "ortho": ortho, "pixel_scale": scale}


def _light_meta(o):
    d = o.data
    m = o.matrix_world
    pos = list(m.translation)
    axis = (m.to_3x3() @ Vector((0.0, 0.0, -1.0))).normalized()
    if d.type == "SUN":
        return {"kind": "sun", "name": o.name, "direction": list(-axis), "angle": float(d.angle)}
    if d.type == "AREA":
        sx, sy = o.matrix_world.to_scale()[0], o.matrix_world.to_scale()[1]
        a = d.size * sx
        b = (d.size_y if d.shape in {"RECTANGLE", "ELLIPSE"} else d.size) * sy
        area = a * b * (math.pi / 4 if d.shape in {"DISK", "ELLIPSE"} else 1.0)
        return {"kind": "area", "name": o.name, "position": pos, "normal": list(axis), "area": area}
    return {"kind": "point", "name": o.name, "position": pos, "radius": float(d.shadow_soft_size)}


def _environment_lights(world, k):
    """The world's Background as at most `k` distant lights (direction, RGB irradiance, solid
    angle); a region that gives no light is left out."""
    rgb, image = _world_environment(world)
    if image is not None:
        w, h = image.size
        ch = image.channels
        px = np.empty(w * h * ch, dtype=np.float32)
        image.pixels.foreach_get(px)
        px *= rgb[0]
        lights = [e for e in json.loads(native.core.env_lights(px, w, h, ch, k)) if max(e["irradiance"]) > 0.0]
        # The texture is looked up at R·d for the ray direction d (the Mapping node's rotation R
        # about z): what the image shows at direction e arrives from R⁻¹e.
        a = _environment_rotation(world)
        if a != 0.0:
            c, s_ = math.cos(-a), math.sin(-a)
            for e in lights:
                x, y, z = e["direction"]
                e["direction"] = [c * x - s_ * y, s_ * x + c * y, z]
        return lights, image.name
    if max(rgb) <= 0.0:
        return [], "black"
    w, h = 256, 128
    buf = np.tile(np.asarray(rgb, dtype=np.float32), w * h)
    return json.loads(native.core.env_lights(buf, w, h, 3, k)), "uniform"


def _remove_lightgroup(vl, name):
    """Removes the light group the pass added (4.3 has no `lightgroups.remove`: the operator)."""
    lg = vl.lightgroups.get(name)
    if lg is None:
        return
    if hasattr(vl.lightgroups, "remove"):
        vl.lightgroups.remove(lg)
        return
    vl.active_lightgroup_index = list(vl.lightgroups).index(lg)
    with bpy.context.temp_override(view_layer=vl):
        bpy.ops.scene.view_layer_remove_lightgroup()


def _exr_multilayer(saved, settings):
    # The depth and codec first: changing the format changes them (EXR has no 8-bit depth), so
    # what the user had would be lost by the time they are set.
    saved.remember(settings, "color_depth")
    saved.remember(settings, "exr_codec")
    if bpy.app.version >= (5, 0, 0):
        # Blender 5 resets the format when the media type changes: the format is put back after it.
        saved.remember(settings, "file_format")
        saved.set(settings, "media_type", "MULTI_LAYER_IMAGE")
    else:
        saved.set(settings, "file_format", "OPEN_EXR_MULTILAYER")
    saved.set(settings, "color_depth", "32")
    saved.set(settings, "exr_codec", "ZIP")


def _env_meta(j, e, env_source):
    # The preview widens a light's lobes by its angular size (core preview.rs, deviation 1).
    # A region of the environment is a tile of a tessellation, not a disc in the dark:
    # widened by its tile size (σ² = Ω/4), the 16 lobes add up to a smooth reflection of
    # a smooth sky, while a small bright region (a sun) stays sharp.
    return {"kind": "sun", "name": f"environment {j} ({env_source})", "direction": list(Vector(e["direction"]).normalized()),
            "angle": min(2.0 * math.sqrt(e["solid_angle"]), 3.0)}


def _meta(view, key, size, camera, lights):
    return {"format": FORMAT, "view": view, "scene_key": key, "width": size[0], "height": size[1],
            "camera": _camera_meta(camera, size), "lights": lights, "paint_index": 1, "group_prefix": GROUP,
            "made_by": f"Flakelab {native.core.__version__} in Blender {bpy.app.version_string}"}


def render(scene, camera, mat, view, size, path, samples=PASS_SAMPLES, backdrop_samples=BACKDROP_SAMPLES, progress=None, tracer=None):
    """Makes the view's G-buffer file at `path`: traced by the core where it lights the rig as
    Cycles does (`preview_trace`), else rendered by Cycles (`samples` and `backdrop_samples` are
    the Cycles pass's). `tracer` "core" or "cycles" forces one. Returns the scene's key the pass
    was made for and the core's summary of the file (with "tracer" and, where Cycles rendered
    it, "why")."""
    os.makedirs(os.path.dirname(path), exist_ok=True)
    key = scene_key(scene, camera, mat, size)
    paint_objects = _paint_objects(scene, mat)
    if not paint_objects:
        raise ValueError(f"no visible object uses the material {mat.name!r}: nothing to preview in view {view!r}")
    rig = _lights(scene)
    why = "asked for" if tracer == "cycles" else preview_trace.unsupported(rig)
    if tracer == "core" and why is not None:
        raise ValueError(f"view {view!r}: the core cannot trace this pass: {why}")
    if why is None:
        env, env_source = _environment_lights(scene.world, ENV_DIRECTIONS)
        lights = [_light_meta(o) for o in rig] + [_env_meta(j, e, env_source) for j, e in enumerate(env)]
        if progress:
            progress(f"{view}: G-buffer traced by the core ({len(lights)} lights)")
        world = (*_world_environment(scene.world), _environment_rotation(scene.world))
        summary, triangles = preview_trace.trace(scene, camera, mat, size, rig, env, world, _meta(view, key, size, camera, lights), path)
        summary.update(tracer="core", triangles=triangles)
        return key, summary
    if progress:
        progress(f"{view}: rendering the pass with Cycles ({why})")
    return key, dict(_render_cycles(scene, camera, mat, view, size, path, key, paint_objects, samples, backdrop_samples, progress), tracer="cycles", why=why)


def _render_cycles(scene, camera, mat, view, size, path, key, paint_objects, samples, backdrop_samples, progress):
    vl = bpy.context.view_layer
    saved = Saved()
    tmp = tempfile.mkdtemp(prefix="flakelab_pass_")
    temp_objects, temp_data = [], []
    group_names = []
    try:
        saved.set(scene, "camera", camera)
        r = scene.render
        saved.set(r, "engine", "CYCLES")
        saved.set(r, "resolution_x", size[0])
        saved.set(r, "resolution_y", size[1])
        saved.set(r, "resolution_percentage", 100)
        saved.set(r, "filepath", os.path.join(tmp, "backdrop.exr"))
        saved.set(r, "use_compositing", False)
        saved.set(r, "use_sequencer", False)
        saved.set(r, "film_transparent", False)
        _exr_multilayer(saved, r.image_settings)
        c = scene.cycles
        saved.set(c, "device", "CPU")
        saved.set(c, "seed", 0)
        # Point-sampled pixels: a pixel's position, normal and irradiance belong to one surface point.
        saved.set(c, "pixel_filter_type", "BOX")
        saved.set(c, "filter_width", 0.01)
        saved.set(r, "filter_size", 0.01)
        # 1. The backdrop: the view as rendered, the paint objects hidden from the camera only.
        saved.set(c, "samples", backdrop_samples)
        # Caustics off and indirect light clamped: at a few samples the floor's glossy paths
        # through the (camera-hidden) paint are fireflies.
        saved.set(c, "caustics_reflective", False)
        saved.set(c, "caustics_refractive", False)
        saved.set(c, "sample_clamp_indirect", 5.0)
        saved.set(c, "use_denoising", bool(getattr(bpy.app.build_options, "openimagedenoise", False)))
        for o in paint_objects:
            saved.set(o, "visible_camera", False)
        if progress:
            progress(f"{view}: backdrop")
        render_scene(scene)
        for o in paint_objects:
            o.visible_camera = True
        # 2. The pass: white Lambertian override, direct light only, one light group per light.
        saved.set(c, "samples", samples)
        saved.set(c, "use_denoising", False)
        saved.set(c, "max_bounces", 0)
        saved.set(c, "use_light_tree", True)
        saved.set(r, "filepath", os.path.join(tmp, "passes.exr"))
        white = bpy.data.materials.new("Flakelab Pass White")
        temp_data.append(white)
        if bpy.app.version < (5, 0, 0):
            white.use_nodes = True
        nodes = white.node_tree.nodes
        nodes.clear()
        diffuse = nodes.new("ShaderNodeBsdfDiffuse")
        diffuse.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
        diffuse.inputs["Roughness"].default_value = 0.0
        out = nodes.new("ShaderNodeOutputMaterial")
        white.node_tree.links.new(diffuse.outputs["BSDF"], out.inputs["Surface"])
        saved.set(vl, "material_override", white)
        saved.set(vl, "use_pass_position", True)
        saved.set(vl, "use_pass_normal", True)
        saved.set(vl, "use_pass_object_index", True)
        for o in scene.objects:
            if o.type == "MESH":
                saved.set(o, "pass_index", 1 if o in paint_objects else 0)
        lights = []
        for o in _lights(scene):
            lights.append(_light_meta(o))
            saved.set(o, "lightgroup", f"{GROUP}{len(lights) - 1}")
        env, env_source = _environment_lights(scene.world, ENV_DIRECTIONS)
        col = bpy.data.collections.new("Flakelab Pass Lights")
        temp_data.append(col)
        scene.collection.children.link(col)
        for j, e in enumerate(env):
            irr = e["irradiance"]
            strength = max(irr)
            ld = bpy.data.lights.new(f"Flakelab Env {j}", "SUN")
            temp_data.append(ld)
            # A sun's strength is its irradiance (W/m²) at normal incidence: ∫ L dω of the region.
            ld.energy = strength
            ld.color = [v / strength for v in irr]
            ld.angle = preview_trace.region_angle(e)
            o = bpy.data.objects.new(f"Flakelab Env {j}", ld)
            temp_objects.append(o)
            col.objects.link(o)
            d = Vector(e["direction"])
            o.rotation_euler = (-d).to_track_quat("-Z", "Y").to_euler()
            o.lightgroup = f"{GROUP}{len(lights)}"
            lights.append(_env_meta(j, e, env_source))
        black = bpy.data.worlds.new("Flakelab Pass Black")
        temp_data.append(black)
        if bpy.app.version < (5, 0, 0):
            black.use_nodes = True
        bg = next(n for n in black.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
        bg.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
        saved.set(scene, "world", black)
        for k in range(len(lights)):
            name = f"{GROUP}{k}"
            if name not in vl.lightgroups:
                vl.lightgroups.add(name=name)
                group_names.append(name)
        if progress:
            progress(f"{view}: G-buffer pass ({len(lights)} lights)")
        bpy.context.view_layer.update()
        render_scene(scene)
        meta = _meta(view, key, size, camera, lights)
        summary = native.core.gbuffer_from_blender(os.path.join(tmp, "passes.exr"), json.dumps(meta), path, os.path.join(tmp, "backdrop.exr"))
    finally:
        saved.restore()
        for name in group_names:
            _remove_lightgroup(vl, name)
        for o in temp_objects:
            bpy.data.objects.remove(o, do_unlink=True)
        for d in temp_data:
            coll = {bpy.types.Material: bpy.data.materials, bpy.types.Light: bpy.data.lights, bpy.types.World: bpy.data.worlds, bpy.types.Collection: bpy.data.collections}
            for t, c in coll.items():
                if isinstance(d, t):
                    try:
                        c.remove(d)
                    except ReferenceError:
                        pass
        for f in (() if os.environ.get("FLAKELAB_KEEP_PASS") else ("passes.exr", "backdrop.exr")):
            try:
                os.remove(os.path.join(tmp, f))
            except OSError:
                pass
        try:
            os.rmdir(tmp)
        except OSError:
            pass
    return json.loads(summary)
