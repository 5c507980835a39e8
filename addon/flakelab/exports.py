"""The exports of a paint: an asset-library material with a rendered preview, MaterialX
(OpenPBR), USD (UsdPreviewSurface); the parameters come from the core (`openpbr_parameters`),
the MaterialX and USD modules from Blender's own Python (where it bundles them)."""

import json
import os
import re
import sys
import tempfile

import bpy

from . import native, paint as paint_ops, scene as default_scene


def material_for(text, name):
    # Always a new material: two paints of one batch with the same name (or the same first 63
    # bytes, Blender's limit) get two materials, the second named "….001" by Blender.
    mat = bpy.data.materials.new(name)
    paint_ops.set_paint_text(mat, text)
    return mat


def asset_preview(mat, size=64):
    """A rendered preview: the paint on a sphere under the default scene's key light, Cycles."""
    scene = bpy.data.scenes.new("Flakelab Preview")
    win_scene = bpy.context.window.scene if bpy.context.window else None
    try:
        if bpy.context.window:
            bpy.context.window.scene = scene
        default_scene.build(scene, mat)
        cam = bpy.data.objects.new("Flakelab Preview Camera", bpy.data.cameras.new("Flakelab Preview Camera"))
        cam.location = (2.1, -2.4, 1.0)
        default_scene._aim(cam, (2.1, -0.9, 0.45))
        cam.data.lens = 90
        scene.collection.objects.link(cam)
        scene.camera = cam
        default_scene.configure_render(scene, size, size, 16)
        tmp = bpy.app.tempdir or tempfile.gettempdir()
        path = native.names.inside(tmp, f"flakelab_preview_{native.names.safe_name(mat.name)}.png")
        scene.render.filepath = path
        default_scene.render(scene)
        img = bpy.data.images.load(path, check_existing=False)
        px = list(img.pixels[:])
        bpy.data.images.remove(img)
        prev = mat.preview_ensure()
        prev.image_size = (size, size)
        prev.image_pixels_float = px
    finally:
        if bpy.context.window and win_scene is not None:
            bpy.context.window.scene = win_scene
        coll = default_scene.parts_collection(scene)
        if coll is not None:
            for o in list(coll.objects):
                bpy.data.objects.remove(o, do_unlink=True)
            bpy.data.collections.remove(coll)
        bpy.data.scenes.remove(scene)


def standard_parameters(text):
    """The standard exports of a paint, fitted in the core (`material::openpbr`,
    `material::usd_preview`): {"openpbr": {"parameters": …, "error": [median, p95, max]},
    "usd_preview_surface": {…}}, the parameters in OpenPBR's names, the error the export's ΔE00
    against the model (the core's reference of Cycles' Principled BSDF at the in-plane fidelity
    geometries)."""
    return native.core.standard_parameters(text)


def openpbr_parameters(text):
    """The fitted OpenPBR surface parameters of a paint."""
    return standard_parameters(text)["openpbr"]["parameters"]


def _site_python():
    """Blender's bundled MaterialX and pxr live next to its Python's site-packages."""
    lib = os.path.join(bpy.utils.system_resource("PYTHON"), "lib")
    if os.path.isdir(lib):
        for d in os.listdir(lib):
            sp = os.path.join(lib, d, "site-packages")
            if d.startswith("python") and os.path.isdir(sp) and sp not in sys.path:
                sys.path.append(sp)


def _missing(what, err):
    """The error for an export whose library this Blender does not bundle (the bpy 4.2 module
    ships neither MaterialX's nor USD's Python bindings)."""
    return RuntimeError(f"{what} export needs Blender's bundled {err.name} module, which this Blender ({bpy.app.version_string}) does not ship; "
                        "the other exports are not affected")


def error_words(error, what="these OpenPBR parameters"):
    """The export's error as the files and the batch state it."""
    med, p95, mx = error
    return (f"ΔE00 against the Flakelab model: median {med:.2f}, p95 {p95:.2f}, max {mx:.2f} "
            f"({what} as Blender's Principled BSDF v2 renders them in Cycles, computed by the core's reference of it, "
            "at the in-plane fidelity geometries)")


def write_materialx(text, path, error=None, p=None):
    _site_python()
    try:
        import MaterialX as mx  # Blender's bundled MaterialX: on sys.path only after _site_python()
    except ImportError as err:
        raise _missing("MaterialX", err) from None

    paint = json.loads(text)
    p = p or openpbr_parameters(text)
    doc = mx.createDocument()
    name = mx.createValidName(paint["name"])
    shader = doc.addNode("open_pbr_surface", f"{name}_surface", "surfaceshader")
    for key, v in p.items():
        inp = shader.addInput(key, "color3" if isinstance(v, list) else "float")
        if isinstance(v, list):
            inp.setValue(mx.Color3(*v))
        else:
            inp.setValue(float(v))
    mat = doc.addMaterialNode(f"{name}_material", shader)
    doc.setDocString(f"Flakelab paint '{paint['name']}' (flakelab.paint/2, Flakelab {paint['provenance']['flakelab_version']})")
    mat.setAttribute("doc", "fitted to the Flakelab model over the hemisphere; the flake lobe's view dependence and sparkle are not representable in OpenPBR"
                     + (f"; {error_words(error)}" if error else ""))
    if error:
        for key, v in zip(("median", "p95", "max"), error):
            mat.setAttribute(f"flakelab_error_de00_{key}", f"{v:.3f}")
    ok, msg = doc.validate()
    if not ok:
        raise ValueError(f"MaterialX validation failed: {msg}")
    with native.files.atomic_path(path) as tmp:
        mx.writeToXmlFile(doc, tmp)
    return path


def write_usd(text, path, error=None, p=None):
    _site_python()
    try:
        from pxr import Sdf, Usd, UsdShade  # Blender's bundled USD: on sys.path only after _site_python()
    except ImportError as err:
        raise _missing("USD", err) from None

    paint = json.loads(text)
    p = p or standard_parameters(text)["usd_preview_surface"]["parameters"]
    with native.files.atomic_path(path) as tmp:
        _write_usd(Usd, Sdf, UsdShade, paint, p, tmp, error)
    return path


def _write_usd(Usd, Sdf, UsdShade, paint, p, path, error=None):
    stage = Usd.Stage.CreateNew(path)
    name = re.sub(r"[^A-Za-z0-9_]+", "_", paint["name"]).strip("_") or "paint"  # a USD prim name: ASCII, no leading digit
    if name[0].isdigit():
        name = "_" + name
    mat = UsdShade.Material.Define(stage, f"/Materials/{name}")
    sh = UsdShade.Shader.Define(stage, f"/Materials/{name}/PreviewSurface")
    sh.CreateIdAttr("UsdPreviewSurface")
    for key, value in usd_inputs(p).items():
        kind = Sdf.ValueTypeNames.Color3f if isinstance(value, list) else Sdf.ValueTypeNames.Float
        sh.CreateInput(key, kind).Set(tuple(value) if isinstance(value, list) else float(value))
    mat.CreateSurfaceOutput().ConnectToSource(sh.ConnectableAPI(), "surface")
    data = {"flakelab:paint": paint["name"], "flakelab:version": paint["provenance"]["flakelab_version"]}
    if error:
        data.update({f"flakelab:error_de00_{k}": float(v) for k, v in zip(("median", "p95", "max"), error)})
        data["flakelab:error"] = error_words(error, "these UsdPreviewSurface inputs, imported by Blender,")
    stage.GetRootLayer().customLayerData = data
    stage.GetRootLayer().Save()


def usd_inputs(p):
    """UsdPreviewSurface's inputs of the USD fit's parameters (OpenPBR names, as the Principled
    BSDF Blender's USD import makes: README "Exports"): its clear coat has IOR 1.5, `ior` is the
    base's."""
    return {"diffuseColor": list(p["base_color"]), "metallic": p["base_metalness"], "roughness": p["specular_roughness"],
            "clearcoat": p["coat_weight"], "clearcoatRoughness": p["coat_roughness"], "ior": p["specular_ior"]}


def bundled(module):
    """Whether this Blender bundles the Python module (MaterialX, pxr) an export needs."""
    _site_python()
    return any(os.path.isdir(os.path.join(d, module)) for d in sys.path if isinstance(d, str))
