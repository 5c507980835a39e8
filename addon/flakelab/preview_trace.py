"""The exact preview's pass traced by the core (`preview::trace` in rust/core): the scene's
triangles, the camera's image plane, the lights in Cycles' units and the surfaces' base colours,
taken from Blender as arrays. The core traces the G-buffer (several camera rays per pixel, every
light's irradiance with its shadow) in a second or two, where a Cycles pass takes tens.

What the core does not light as Cycles would (a spot light, an area light of narrowed spread, a
light with its own nodes, a light that is not normalised) sends the pass back to Cycles:
`unsupported` says why. bpy stays here; every number is the core's."""

import json
import math
import os

import bpy
import numpy as np
from mathutils import Vector

from . import native

GEOMETRY = {"MESH", "CURVE", "CURVES", "SURFACE", "META", "FONT"}


def region_angle(e):
    """The angular diameter of a sun whose disc has the solid angle of an environment region
    (median cut's `solid_angle`), as both passes light it."""
    return min(2.0 * math.sqrt(e["solid_angle"] / math.pi), math.radians(179.0))


def _strength(d):
    """A light's colour times its power (W, or W/m² for a sun), its exposure included (4.0+)."""
    k = d.energy * 2.0 ** getattr(d, "exposure", 0.0)
    return [c * k for c in d.color]


def _own_nodes(d):
    """Whether a light's shader nodes change its light. Before 5.1 a light uses nodes only when
    told to; from 5.1 every light has a tree (Emission → Light Output), which changes nothing
    while it is that tree at white and strength 1."""
    if bpy.app.version < (5, 1, 0):
        return bool(d.use_nodes)
    nt = d.node_tree
    if nt is None:
        return False
    if {n.bl_idname for n in nt.nodes} - {"ShaderNodeEmission", "ShaderNodeOutputLight"}:
        return True
    for n in nt.nodes:
        if n.bl_idname == "ShaderNodeEmission":
            col, strength = n.inputs["Color"], n.inputs["Strength"]
            if col.is_linked or strength.is_linked or tuple(col.default_value[:3]) != (1.0, 1.0, 1.0) or strength.default_value != 1.0:
                return True
    return False


def unsupported(lights):
    """Why the core cannot light this rig as Cycles does, or None."""
    for o in lights:
        d = o.data
        if d.type == "SPOT":
            return f"light {o.name!r} is a spot light"
        if _own_nodes(d):
            return f"light {o.name!r} has its own shader nodes"
        if d.type == "AREA" and getattr(d, "spread", math.pi) < math.pi - 1e-6:
            return f"area light {o.name!r} has a spread of {math.degrees(d.spread):.0f}°"
        if not getattr(d, "normalize", True):
            return f"light {o.name!r} is not normalised"
    return None


def source(o):
    """The tracer's description of a Blender light (world space)."""
    d = o.data
    m = o.matrix_world
    m3 = m.to_3x3()
    pos = list(m.translation)
    axis = (m3 @ Vector((0.0, 0.0, -1.0))).normalized()
    strength = _strength(d)
    if d.type == "SUN":
        return {"kind": "sun", "direction": list(-axis), "angle": float(d.angle), "strength": strength}
    if d.type == "AREA":
        sy = d.size_y if d.shape in {"RECTANGLE", "ELLIPSE"} else d.size
        u = m3 @ Vector((d.size, 0.0, 0.0))
        v = m3 @ Vector((0.0, sy, 0.0))
        return {"kind": "area", "position": pos, "u": list(u), "v": list(v), "normal": list(axis),
                "ellipse": d.shape in {"DISK", "ELLIPSE"}, "strength": strength}
    return {"kind": "point", "position": pos, "radius": float(d.shadow_soft_size), "strength": strength}


def frame(scene, camera, size):
    """The camera's image plane in world space for a `size` image: origin, top-left corner, one
    pixel right and down, the view axis, and the clip range (Blender's own `view_frame`, which
    knows the sensor fit, the shift and the aspect)."""
    r = scene.render
    old = (r.resolution_x, r.resolution_y, r.resolution_percentage, r.pixel_aspect_x, r.pixel_aspect_y)
    try:
        r.resolution_x, r.resolution_y, r.resolution_percentage = size[0], size[1], 100
        r.pixel_aspect_x = r.pixel_aspect_y = 1.0
        tr, br, bl, tl = camera.data.view_frame(scene=scene)
    finally:
        r.resolution_x, r.resolution_y, r.resolution_percentage, r.pixel_aspect_x, r.pixel_aspect_y = old
    m = camera.matrix_world
    ortho = camera.data.type == "ORTHO"
    if ortho:
        # Orthographic rays start on the camera's own plane.
        tr, bl, tl = (Vector((p.x, p.y, 0.0)) for p in (tr, bl, tl))
    tl_w, tr_w, bl_w = m @ tl, m @ tr, m @ bl
    forward = (m.to_3x3() @ Vector((0.0, 0.0, -1.0))).normalized()
    d = camera.data
    return {"origin": list(m.translation), "top_left": list(tl_w), "right": list((tr_w - tl_w) / size[0]),
            "down": list((bl_w - tl_w) / size[1]), "forward": list(forward), "ortho": ortho,
            "clip_start": float(d.clip_start), "clip_end": float(d.clip_end)}


def _backdrop(mat):
    """A backdrop surface as the core shades it: its Principled or Diffuse BSDF's colour where it
    is not textured, else the material's viewport colour (0.8 grey without a material, Cycles'
    default), and a Principled BSDF's specular inputs where none of them is textured."""
    if mat is None:
        return {"paint": False, "albedo": [0.8, 0.8, 0.8]}
    # Blender 5 always uses a material's nodes (and warns that `use_nodes` goes away).
    uses_nodes = bpy.app.version >= (5, 0, 0) or mat.use_nodes
    nt = mat.node_tree if uses_nodes else None
    for n in (nt.nodes if nt is not None else []):
        if n.bl_idname in {"ShaderNodeBsdfPrincipled", "ShaderNodeBsdfDiffuse"}:
            sock = n.inputs["Base Color" if n.bl_idname == "ShaderNodeBsdfPrincipled" else "Color"]
            if sock.is_linked:
                break
            out = {"paint": False, "albedo": list(sock.default_value[:3])}
            spec = [n.inputs.get(name) for name in ("Roughness", "IOR", "Specular IOR Level")]
            if n.bl_idname == "ShaderNodeBsdfPrincipled" and all(s is not None and not s.is_linked for s in spec):
                out["specular"] = {"roughness": spec[0].default_value, "ior": spec[1].default_value, "ior_level": spec[2].default_value}
            return out
    return {"paint": False, "albedo": list(mat.diffuse_color[:3])}


def triangles(scene, paint_material):
    """Every render-visible surface of `scene` as triangles (instances included): world-space
    corners and shading normals (nine float32 per triangle each), per triangle its surface
    index (uint32), and the surfaces (paint, or a backdrop per material: `_backdrop`)."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    surfaces = [{"paint": True, "albedo": [0.0, 0.0, 0.0]}]
    by_material = {}
    verts, norms, index = [], [], []
    for inst in depsgraph.object_instances:
        ob = inst.object
        if ob.type not in GEOMETRY or not ob.original.visible_get() or ob.original.hide_render:
            continue
        mesh = ob.to_mesh()
        try:
            mesh.calc_loop_triangles()
            nt = len(mesh.loop_triangles)
            if nt == 0:
                continue
            loops = np.empty(3 * nt, dtype=np.int32)
            mesh.loop_triangles.foreach_get("loops", loops)
            mat_index = np.empty(nt, dtype=np.int32)
            mesh.loop_triangles.foreach_get("material_index", mat_index)
            vert_of_loop = np.empty(len(mesh.loops), dtype=np.int32)
            mesh.loops.foreach_get("vertex_index", vert_of_loop)
            co = np.empty(3 * len(mesh.vertices), dtype=np.float32)
            mesh.vertices.foreach_get("co", co)
            cn = np.empty(3 * len(mesh.loops), dtype=np.float32)
            mesh.corner_normals.foreach_get("vector", cn)
            m = np.array(inst.matrix_world, dtype=np.float64)
            p = co.reshape(-1, 3)[vert_of_loop[loops]].astype(np.float64)
            p = p @ m[:3, :3].T + m[:3, 3]
            n = cn.reshape(-1, 3)[loops].astype(np.float64) @ np.linalg.inv(m[:3, :3])
            n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
            slots = [s.material for s in ob.material_slots] or [None]
            ids = []
            for mat in slots:
                if mat is not None and mat.original == paint_material:
                    ids.append(0)
                    continue
                key = mat.original.name if mat is not None else None
                if key not in by_material:
                    by_material[key] = len(surfaces)
                    surfaces.append(_backdrop(mat))
                ids.append(by_material[key])
            verts.append(p.astype(np.float32).ravel())
            norms.append(n.astype(np.float32).ravel())
            index.append(np.asarray(ids, dtype=np.uint32)[np.clip(mat_index, 0, len(ids) - 1)])
        finally:
            ob.to_mesh_clear()
    if not verts:
        return np.zeros(0, np.float32), np.zeros(0, np.float32), np.zeros(0, np.uint32), surfaces
    return np.concatenate(verts), np.concatenate(norms), np.concatenate(index), surfaces


def trace(scene, camera, mat, size, lights_objects, env, world, meta, path):
    """Traces the view's G-buffer into `path`. `env`: the environment's directions (as the Cycles
    pass makes them: direction, irradiance, solid angle); `world`: (RGB strength, image or None,
    the image's rotation about the vertical). Returns the core's summary and the triangle count."""
    verts, norms, index, surfaces = triangles(scene, mat)
    sources = [source(o) for o in lights_objects]
    sources += [{"kind": "sun", "direction": e["direction"], "angle": region_angle(e), "strength": e["irradiance"]} for e in env]
    rgb, image, rotation = world
    # The environment's regions: the core traces each paint pixel's mirror direction for their
    # gloss (README "Exact preview", the environment's reflection).
    first_env = len(sources) - len(env)
    setup = {"frame": frame(scene, camera, size), "sources": sources, "objects": surfaces, "world": list(rgb),
             "world_rotation": rotation, "environment_lights": list(range(first_env, len(sources)))}
    kw = {}
    if image is not None:
        w, h = image.size
        px = np.empty(w * h * image.channels, dtype=np.float32)
        image.pixels.foreach_get(px)
        kw = {"environment": px, "env_width": w, "env_height": h, "env_channels": image.channels}
    dump = os.environ.get("FLAKELAB_TRACE_DUMP")
    if dump:
        # The tracer's input, for profiling the core alone: cargo run --release --example trace_dump DIR
        os.makedirs(dump, exist_ok=True)
        for name, a in (("v", verts), ("n", norms), ("i", index)):
            a.tofile(os.path.join(dump, f"{name}.bin"))
        for name, obj in (("setup", setup), ("meta", meta)):
            with open(os.path.join(dump, f"{name}.json"), "w", encoding="utf-8") as f:
                json.dump(obj, f)
    summary = native.core.gbuffer_trace(verts, norms, index, json.dumps(setup), json.dumps(meta), path, **kw)
    return json.loads(summary), len(index)
