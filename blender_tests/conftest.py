"""Headless tests in real Blender (the `bpy` module from PyPI). The add-on is loaded from the
source tree as an extension repository; Blender's user resources go to a private folder."""

import math
import os
import tempfile

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="flakelab_blender_user_"))

import bpy  # noqa: E402  (bpy must see BLENDER_USER_RESOURCES first)
import addon_utils  # noqa: E402  (importable once bpy is)

ADDON = "bl_ext.flakelab_src.flakelab"


def enable():
    mod = addon_utils.enable(ADDON, default_set=True, handle_error=None)
    assert mod is not None, "the add-on did not enable"
    return mod


def disable():
    addon_utils.disable(ADDON, default_set=True)


@pytest.fixture(scope="session", autouse=True)
def addon():
    prefs = bpy.context.preferences.extensions
    if "flakelab_src" not in {r.module for r in prefs.repos}:
        prefs.repos.new(name="flakelab_src", module="flakelab_src", custom_directory=os.path.join(ROOT, "addon"), source="USER")
    mod = enable()
    yield mod
    disable()


@pytest.fixture
def material():
    bpy.ops.wm.read_homefile(use_empty=True)
    mesh = bpy.data.meshes.new("panel")
    obj = bpy.data.objects.new("panel", mesh)
    bpy.context.scene.collection.objects.link(obj)
    mat = bpy.data.materials.new("Paint")
    obj.data.materials.append(mat)
    obj.active_material_index = 0
    return obj, mat


def tree_nodes(mat):
    """Every node of a material's tree, the contents of its node groups included (depth first)."""
    out, stack, seen = [], [mat.node_tree], set()
    while stack:
        nt = stack.pop()
        if nt is None or nt.as_pointer() in seen:
            continue
        seen.add(nt.as_pointer())
        for n in nt.nodes:
            out.append(n)
            if n.type == "GROUP" and n.node_tree is not None:
                stack.append(n.node_tree)
    return out


def closure_groups(mat):
    """The group nodes of the paint's closures (one per engine) anywhere in a material's tree."""
    return [n for n in tree_nodes(mat) if n.type == "GROUP" and n.node_tree is not None and n.node_tree.name.startswith("Flakelab Paint Closures")]


def scene_settings(scene):
    """Every plain setting a render depends on: the render and output settings, Cycles', colour
    management's, the view layer's passes, the world and camera in use, and every object's
    visibility, pass index and light group."""

    def plain(obj, prefix):
        out = {}
        for p in obj.bl_rna.properties:
            if p.identifier in ("rna_type",) or p.type in ("POINTER", "COLLECTION"):
                continue
            try:
                v = getattr(obj, p.identifier)
            except (AttributeError, RuntimeError):
                continue
            out[f"{prefix}.{p.identifier}"] = tuple(v) if hasattr(v, "__len__") and not isinstance(v, str) else v
        return out

    vl = bpy.context.view_layer
    out = {}
    for obj, prefix in ((scene.render, "render"), (scene.render.image_settings, "image_settings"), (scene.cycles, "cycles"),
                        (scene.view_settings, "view_settings"), (scene.display_settings, "display_settings"), (vl, "view_layer"),
                        (vl.cycles, "view_layer.cycles")):
        out.update(plain(obj, prefix))
    out["scene.camera"] = scene.camera.name if scene.camera else None
    out["scene.world"] = scene.world.name if scene.world else None
    out["view_layer.material_override"] = vl.material_override.name if vl.material_override else None
    out["view_layer.lightgroups"] = tuple(g.name for g in vl.lightgroups)
    for o in scene.objects:
        out[f"object {o.name}"] = (o.visible_camera, o.pass_index, o.lightgroup, o.hide_render)
    # "Render Result" is Blender's own image of any render, not something the pass leaves.
    images = [i.name for i in bpy.data.images if i.name != "Render Result"]
    out["datablocks"] = (len(bpy.data.objects), len(bpy.data.materials), len(bpy.data.worlds), len(images), len(bpy.data.meshes))
    return out


#: The one way to skip tests on purpose: the real-Blender tests, by FLAKELAB_SKIP_REAL_BLENDER=1.
OPT_OUT = "FLAKELAB_SKIP_REAL_BLENDER=1"


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    """Counts per file, and a skip that no opt-out explains turns the run into a failure: a suite
    must not pass by not running (a missing chroot, no root, a Blender that lacks something)."""
    stats = terminalreporter.stats
    per = {}
    for kind in ("passed", "failed", "skipped", "error"):
        for rep in stats.get(kind, []):
            path = rep.nodeid.split("::")[0] if hasattr(rep, "nodeid") else str(getattr(rep, "location", ["?"])[0])
            per.setdefault(path, {}).setdefault(kind, 0)
            per[path][kind] += 1
    terminalreporter.write_line(f"Blender {bpy.app.version_string}: tests run / skipped per file")
    for path, counts in sorted(per.items()):
        terminalreporter.write_line(f"  {path}: {counts.get('passed', 0)} passed, {counts.get('skipped', 0)} skipped, {counts.get('failed', 0) + counts.get('error', 0)} failed")
    unexplained = [r for r in stats.get("skipped", []) if OPT_OUT not in str(r.longrepr)]
    if unexplained:
        terminalreporter.write_line(f"{len(unexplained)} tests skipped without the opt-out {OPT_OUT}: this run fails", red=True)
        for r in unexplained:
            terminalreporter.write_line(f"  {r.nodeid}: {r.longrepr[-1] if isinstance(r.longrepr, tuple) else r.longrepr}")
    elif stats.get("skipped"):
        terminalreporter.write_line(f"{len(stats['skipped'])} tests skipped on purpose ({OPT_OUT})")


def pytest_sessionfinish(session, exitstatus):
    # (runs before the terminal summary: decide from the reports the session collected)
    skipped = [r for r in session.config.pluginmanager.get_plugin("terminalreporter").stats.get("skipped", [])]
    if any(OPT_OUT not in str(r.longrepr) for r in skipped) and exitstatus == 0:
        session.exitstatus = 1


# The flat-patch scene the material's fidelity and the exports are measured in.

def _look_at(obj, target):
    from mathutils import Vector

    d = (Vector(target) - obj.location).normalized()
    obj.rotation_euler = d.to_track_quat("-Z", "Y").to_euler()


@pytest.fixture(scope="module")
def patch_scene(tmp_path_factory):
    """A flat patch under one sun (angle 0, strength 1 W/m²), black world, orthographic camera,
    direct light only, 1 sample (a delta light on a flat patch needs no more)."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.samples = 1
    scene.cycles.use_denoising = False
    scene.cycles.max_bounces = 0
    scene.cycles.sample_clamp_direct = 0.0
    scene.render.resolution_x = scene.render.resolution_y = 2
    scene.view_settings.view_transform = "Standard"
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    world = bpy.data.worlds.new("black")
    scene.world = world
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    bg = next(n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
    bg.inputs[0].default_value = (0, 0, 0, 1)
    mesh = bpy.data.meshes.new("patch")
    mesh.from_pydata([(-50, -50, 0), (50, -50, 0), (50, 50, 0), (-50, 50, 0)], [], [(0, 1, 2, 3)])
    obj = bpy.data.objects.new("patch", mesh)
    scene.collection.objects.link(obj)
    mat = bpy.data.materials.new("Paint")
    mesh.materials.append(mat)
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = 0.5
    scene.collection.objects.link(cam)
    scene.camera = cam
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    sun.data.energy = 1.0
    sun.data.angle = 0.0
    scene.collection.objects.link(sun)
    return scene, obj, mat, cam, sun, str(tmp_path_factory.mktemp("renders") / "r.exr")


def render_pixels(scene, cam, sun, path, wi, wo):
    """Renders the patch seen from wo under the sun from wi; the image's RGBA pixels."""
    cam.location = tuple(10 * c for c in wo)
    _look_at(cam, (0, 0, 0))
    sun.location = wi
    _look_at(sun, (0, 0, 0))
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(path, check_existing=False)
    px = list(img.pixels[:])
    bpy.data.images.remove(img)
    return px


def render_reflectance(scene, cam, sun, path, wi, wo):
    px = render_pixels(scene, cam, sun, path, wi, wo)
    return [p / wi[2] for p in px[0:3]]  # radiance = BRDF × cos σ × 1 W/m²


def geometries():
    out = []
    for s in (0, 15, 30, 45, 60, 75):
        for g in (-15, 15, 25, 45, 75, 110):
            v = s - g
            if abs(v) < 90:
                sr, vr = math.radians(s), math.radians(v)
                out.append((s, g, (-math.sin(sr), 0.0, math.cos(sr)), (math.sin(vr), 0.0, math.cos(vr))))
    return out


def percentile(v, p):
    v = sorted(v)
    x = p * (len(v) - 1)
    i = int(x)
    return v[i] if i + 1 >= len(v) else v[i] * (1 - (x - i)) + v[i + 1] * (x - i)
