"""What survives an export: the standard-shader parameters (the core's `standard_parameters`) as a
plain Principled BSDF material — the node tree for users who want one, and the Principled BSDF v2
that OpenPBR was modelled on — and the error of that material against the model, rendered by
Cycles at the core's in-plane fidelity geometries as the paint material's fidelity is measured
(a flat patch under a sun of 1 W/m², a black world, direct light only; README "Exports").

bpy stays here; the geometries, the model's values and CIEDE2000 come from the core."""

import math
import os
import tempfile

import bpy
from mathutils import Vector

from . import native
from .scene import render as render_scene


def _socket(node, identifier):
    return next(s for s in node.inputs if s.identifier == identifier)


def principled(name, p):
    """A material named `name` whose Principled BSDF carries the OpenPBR parameters `p` (the
    core's `standard_parameters`): the base colour and metalness, the base's roughness, IOR,
    specular weight (Specular IOR Level = half of it) and colour (the metal's edge tint), the coat
    (weight, IOR, roughness, colour); Multiscatter GGX, the node's default, which the fit assumes."""
    mat = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    bsdf = next(n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    _socket(bsdf, "Base Color").default_value = (*p["base_color"], 1.0)
    _socket(bsdf, "Metallic").default_value = p["base_metalness"]
    _socket(bsdf, "Roughness").default_value = p["specular_roughness"]
    _socket(bsdf, "Specular IOR Level").default_value = 0.5 * p["specular_weight"]
    _socket(bsdf, "IOR").default_value = p["specular_ior"]
    _socket(bsdf, "Specular Tint").default_value = (*p["specular_color"], 1.0)
    _socket(bsdf, "Coat Weight").default_value = p["coat_weight"]
    _socket(bsdf, "Coat IOR").default_value = p["coat_ior"]
    _socket(bsdf, "Coat Roughness").default_value = p["coat_roughness"]
    _socket(bsdf, "Coat Tint").default_value = (*p["coat_color"], 1.0)
    bsdf.distribution = "MULTI_GGX"
    mat["flakelab_export"] = "OpenPBR parameters as Principled BSDF v2"
    return mat


def _aim(obj, direction):
    obj.location = Vector(direction) * 10.0
    obj.rotation_euler = (-Vector(direction)).to_track_quat("-Z", "Y").to_euler()


def measure(text, p):
    """ΔE00 (median, p95, max) of the Principled material of `p` against the paint's model over
    the core's in-plane fidelity geometries, each rendered by Cycles (2 × 2 pixels, 1 sample: a
    delta light on a flat patch needs no more). A scene of its own, removed afterwards."""
    geo = native.core._native.fidelity_geometries()
    scene = bpy.data.scenes.new("Flakelab Export Error")
    made = []
    tmp = tempfile.mkdtemp(prefix="flakelab_export_error_")
    path = os.path.join(tmp, "patch.exr")
    try:
        r, c = scene.render, scene.cycles
        r.engine = "CYCLES"
        c.device, c.samples, c.use_denoising, c.max_bounces, c.sample_clamp_direct = "CPU", 1, False, 0, 0.0
        c.use_adaptive_sampling = False
        r.resolution_x = r.resolution_y = 2
        r.resolution_percentage = 100
        scene.view_settings.view_transform = "Standard"
        r.image_settings.file_format = "OPEN_EXR"
        r.image_settings.color_depth = "32"
        r.filepath = path
        world = bpy.data.worlds.new("Flakelab Export Error Black")
        made.append((bpy.data.worlds, world))
        if bpy.app.version < (5, 0, 0):
            world.use_nodes = True
        next(n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground").inputs[0].default_value = (0, 0, 0, 1)
        scene.world = world
        mesh = bpy.data.meshes.new("Flakelab Export Error Patch")
        made.append((bpy.data.meshes, mesh))
        mesh.from_pydata([(-50, -50, 0), (50, -50, 0), (50, 50, 0), (-50, 50, 0)], [], [(0, 1, 2, 3)])
        mat = principled("Flakelab Export Error Material", p)
        made.append((bpy.data.materials, mat))
        mesh.materials.append(mat)
        patch = bpy.data.objects.new("Flakelab Export Error Patch", mesh)
        cam = bpy.data.objects.new("Flakelab Export Error Camera", bpy.data.cameras.new("Flakelab Export Error Camera"))
        cam.data.type, cam.data.ortho_scale = "ORTHO", 0.5
        sun = bpy.data.objects.new("Flakelab Export Error Sun", bpy.data.lights.new("Flakelab Export Error Sun", "SUN"))
        sun.data.energy, sun.data.angle = 1.0, 0.0
        made += [(bpy.data.cameras, cam.data), (bpy.data.lights, sun.data)]
        for o in (patch, cam, sun):
            scene.collection.objects.link(o)
            made.insert(0, (bpy.data.objects, o))
        scene.camera = cam
        rendered = []
        for wi, wo in geo:
            _aim(cam, wo)
            _aim(sun, wi)
            render_scene(scene)
            img = bpy.data.images.load(path, check_existing=False)
            px = img.pixels[:4]
            bpy.data.images.remove(img)
            rendered.append([v / wi[2] for v in px[:3]])  # radiance = BRDF × cos σ × 1 W/m²
        _, model = native.core._native.material_eval(text, [g[0] for g in geo], [g[1] for g in geo])
        stats = native.core._native.delta_e_brdf_stats(rendered, model)
    finally:
        for coll, block in made:
            try:
                coll.remove(block)
            except (ReferenceError, RuntimeError):
                pass
        bpy.data.scenes.remove(scene)
        try:
            os.remove(path)
            os.rmdir(tmp)
        except OSError:
            pass
    if not all(math.isfinite(v) for v in stats):
        raise RuntimeError("the export's error could not be measured (a render gave a non-finite value)")
    return stats
