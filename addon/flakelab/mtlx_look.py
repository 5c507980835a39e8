"""The full look as MaterialX: the Blender material's closures (rust/core/src/material/table.rs,
addon/flakelab/material.py) as a MaterialX 1.39 pbrlib network that reads the paint's material
table EXR by the view angle, as the Blender material does.

The table (`flakelab.material_table/2`, the core's `write_material_exr`) is read by eight `image`
nodes, one per row, at u = u_scale·|N·V| + u_offset (the core's `texel_u`: texel centres,
cos ϑ = 0 at u = 0.5/W, 1 at 1 − 0.5/W) and v = the row's centre (`row_v`; MaterialX's v = 0 is
the image's bottom row, where the table's first row, gloss, lies). The constants are the core's
`table_axes()`; nothing here decides a number of the paint. What MaterialX cannot carry is said
in the document (its doc string and `flakelab:*` attributes):

- MaterialX's microfacet BSDFs are GGX only; the table's lobes are Cycles' Beckmann. The GGX
  lobe gets the Beckmann lobe's α (the rule `GGX_RULE`): the same peak density D(n) = 1/(πα²).
- The lobes have no Fresnel, as Cycles' Glossy BSDF: `generalized_schlick_bsdf` with color0 =
  color90 = the row's colour.
- Sparkle: MaterialX 1.39.2–1.39.4 (Blender 4.5, 5.0, 5.3) has no flake, glint or sparkle node
  (`flake_nodes` lists what the loaded library has); the look is the glints' average.
"""

import json
import os

from . import native
from .exports import _missing, _site_python

#: How the GGX roughness is chosen from the table's Beckmann one.
GGX_RULE = ("GGX α = Beckmann α: MaterialX's microfacet BSDFs are GGX only and the table's lobes are Cycles' Beckmann; "
            "with the same α both have the same peak density D(n) = 1/(πα²) (GGX's tails are heavier)")
#: Words of a node's category that would name a sparkle node.
FLAKE_WORDS = ("flake", "glint", "sparkle", "glitter")
#: Cycles clamps a lobe's Anisotropy to ±0.99 (the core's `beckmann_aniso`).
ANISO_LIMIT = 0.99
#: Added to the tangent (times the surface's own tangent) so that at the normal view, where the
#: view projected onto the surface vanishes, the normalised tangent stays defined (the table's
#: anisotropy is 0 there: the gloss ratio 1/cos ϑ is 1).
TANGENT_GUARD = 1e-6
#: The lobes: (table row of the colour, row and channel of the roughness, channel of the
#: anisotropy row or None: the sharp flake lobe is round).
LOBES = (("gloss", "roughness", 0, 0), ("flake", "roughness", 1, 1), ("broad", "roughness", 2, 2), ("sharp", "sharp_roughness", 0, None))


def materialx():
    """Blender's bundled MaterialX module, or the export's error where this Blender has none."""
    _site_python()
    try:
        import MaterialX as mx  # Blender's bundled MaterialX: on sys.path only after _site_python()
    except ImportError as err:
        raise _missing("MaterialX", err) from None
    return mx


def standard_library(mx):
    """The standard data library (stdlib, pbrlib, …) of this MaterialX, as a document."""
    lib = mx.createDocument()
    mx.loadLibraries(mx.getDefaultDataLibraryFolders(), mx.FileSearchPath(os.path.dirname(mx.__file__)), lib)
    return lib


def flake_nodes(lib):
    """The categories of the library's node definitions whose names say flake, glint, sparkle or
    glitter (none in Blender's MaterialX 1.39.2–1.39.4)."""
    return sorted({nd.getNodeString() for nd in lib.getNodeDefs() if any(w in nd.getNodeString().lower() for w in FLAKE_WORDS)})


class _Graph:
    """Nodes added by their node definition (so every input's type is the definition's)."""

    def __init__(self, mx, doc, lib, prefix):
        self.mx, self.doc, self.lib, self.prefix = mx, doc, lib, prefix

    def node(self, nodedef, name, **inputs):
        nd = self.lib.getNodeDef(nodedef)
        if nd is None:
            raise ValueError(f"MaterialX {self.mx.getVersionString()} has no node definition {nodedef}")
        n = self.doc.addNodeInstance(nd, f"{self.prefix}_{name}")
        for key, v in inputs.items():
            decl = nd.getActiveInput(key)
            if decl is None:
                raise ValueError(f"{nodedef} has no input {key!r}")
            inp = n.addInput(key, decl.getType())
            if isinstance(v, tuple) and v and not isinstance(v[0], (int, float)):  # (node, output)
                inp.setConnectedNode(v[0])
                inp.setOutputString(v[1])
            elif hasattr(v, "getCategory"):
                inp.setConnectedNode(v)
            elif decl.getType() in ("string", "filename"):
                inp.setValueString(v)
            else:  # numbers as Python writes them (17 digits: MaterialX's own writer keeps 6)
                inp.setValueString(", ".join(repr(float(x)) for x in (v if isinstance(v, (list, tuple)) else [v])))
        return n


def _view_and_u(g, axes):
    """N (world), V = −viewdirection (towards the viewer), |N·V| and u = u_scale·|N·V| + u_offset."""
    n = g.node("ND_normal_vector3", "N", space="world")
    d = g.node("ND_viewdirection_vector3", "viewdirection", space="world")
    v = g.node("ND_multiply_vector3FA", "V", in1=d, in2=-1.0)
    cos_v = g.node("ND_absval_float", "cos_view", **{"in": g.node("ND_dotproduct_vector3", "N_dot_V", in1=n, in2=v)})
    u = g.node("ND_add_float", "u", in1=g.node("ND_multiply_float", "u_scaled", in1=cos_v, in2=axes["u_scale"]), in2=axes["u_offset"])
    return n, v, u


def _tangent(g, n, v):
    """The view direction projected onto the surface, unit length: the lobes' tangent, as the
    Blender material feeds Geometry → Incoming to the Tangent socket (Cycles projects it)."""
    vn = g.node("ND_multiply_vector3FA", "V_normal", in1=n, in2=g.node("ND_dotproduct_vector3", "V_dot_N", in1=v, in2=n))
    vt = g.node("ND_subtract_vector3", "V_tangential", in1=v, in2=vn)
    guard = g.node("ND_multiply_vector3FA", "tangent_guard", in1=g.node("ND_tangent_vector3", "surface_tangent", space="world"), in2=TANGENT_GUARD)
    return g.node("ND_normalize_vector3", "T", **{"in": g.node("ND_add_vector3", "V_tangential_guarded", in1=vt, in2=guard)})


def _alpha_xy(g, lobe, rough, aniso):
    """(α_x, α_y) of one lobe from the table's roughness √α and Cycles' Anisotropy a (clamped to
    ±0.99): α_x = α(1 − a), α_y = α/(1 − a) for a ≥ 0, α_x = α/(1 + a), α_y = α(1 + a) for a < 0,
    each saturated at 1 (the core's `beckmann_aniso`); GGX takes them as they are (`GGX_RULE`)."""
    alpha = g.node("ND_multiply_float", f"{lobe}_alpha", in1=rough, in2=rough)
    a = g.node("ND_clamp_float", f"{lobe}_aniso", low=-ANISO_LIMIT, high=ANISO_LIMIT, **{"in": aniso})
    s = g.node("ND_subtract_float", f"{lobe}_squeeze", in1=1.0, in2=g.node("ND_absval_float", f"{lobe}_aniso_abs", **{"in": a}))
    lo = g.node("ND_multiply_float", f"{lobe}_alpha_narrow", in1=alpha, in2=s)
    hi = g.node("ND_divide_float", f"{lobe}_alpha_wide", in1=alpha, in2=s)
    ax = g.node("ND_ifgreatereq_float", f"{lobe}_alpha_x_raw", value1=a, value2=0.0, in1=lo, in2=hi)
    ay = g.node("ND_ifgreatereq_float", f"{lobe}_alpha_y_raw", value1=a, value2=0.0, in1=hi, in2=lo)
    sat = lambda x, k: g.node("ND_clamp_float", f"{lobe}_alpha_{k}", low=0.0, high=1.0, **{"in": x})  # noqa: E731
    return g.node("ND_combine2_vector2", f"{lobe}_roughness", in1=sat(ax, "x"), in2=sat(ay, "y"))


def document(text, exr_file):
    """The MaterialX document of the paint's look, reading the table from `exr_file` (as written
    into the document: a path relative to the document's folder); validated against this
    MaterialX's standard library. Returns (MaterialX module, document)."""
    mx = materialx()
    lib = standard_library(mx)
    paint = json.loads(text)
    axes = native.core.table_axes()
    doc = mx.createDocument()
    doc.setDataLibrary(lib)
    name = mx.createValidName(paint["name"])
    g = _Graph(mx, doc, lib, name)
    n, v, u = _view_and_u(g, axes)
    reads = {}
    for row, rname in enumerate(axes["rows"]):
        uv = g.node("ND_combine2_vector2", f"uv_{rname}", in1=u, in2=axes["row_v"][row])
        reads[rname] = g.node("ND_image_color3", f"table_{rname}", file=exr_file, texcoord=uv, filtertype="linear",
                              uaddressmode="clamp", vaddressmode="clamp")
    # (The sharp lobe's split is not named after its row: "sharp_roughness" is the lobe's (α_x, α_y).)
    rough = {r: g.node("ND_separate3_color3", name, **{"in": reads[r]}) for r, name in (("roughness", "roughness"), ("sharp_roughness", "sharp_alpha_row"))}
    aniso = g.node("ND_separate3_color3", "anisotropy", **{"in": reads["anisotropy"]})
    tangent = _tangent(g, n, v)
    channel = ("outr", "outg", "outb")
    bsdfs = []
    for lobe, rrow, k, ka in LOBES:
        alpha = _alpha_xy(g, lobe, (rough[rrow], channel[k]), 0.0 if ka is None else (aniso, channel[ka]))
        bsdfs.append(g.node("ND_generalized_schlick_bsdf", f"{lobe}_bsdf", weight=1.0, color0=reads[lobe], color90=reads[lobe],
                            roughness=alpha, normal=n, tangent=tangent, distribution="ggx", scatter_mode="R"))
    bsdfs.append(g.node("ND_oren_nayar_diffuse_bsdf", "shade_bsdf", weight=1.0, color=reads["shade"], roughness=0.0, normal=n))
    total = bsdfs[0]
    for k, b in enumerate(bsdfs[1:]):
        total = g.node("ND_add_bsdf", f"sum_{k + 1}", in1=total, in2=b)
    surface = g.node("ND_surface", "surface", bsdf=total, opacity=1.0)
    mat = doc.addMaterialNode(f"{name}_material", surface)
    flakes = flake_nodes(lib)
    sparkle = (f"sparkle: MaterialX {mx.getVersionString()} has no flake, glint or sparkle node, so the look is the glints' average"
               if not flakes else f"sparkle: not carried (this MaterialX {mx.getVersionString()} has {', '.join(flakes)}; the look is the glints' average)")
    doc.setDocString(
        f"Flakelab paint '{paint['name']}' (Flakelab {paint['provenance']['flakelab_version']}): the Blender material's closures, "
        f"read from the material table {exr_file} (flakelab.material_table/2) at u = {axes['u_scale']}·|N·V| + {axes['u_offset']}, "
        "v = the row's centre; gloss, flake, broad and sharp flake lobes as generalized_schlick_bsdf without Fresnel (color0 = color90 = the row's colour, "
        f"as Cycles' Glossy BSDF), the tangent the view projected onto the surface; the shade as oren_nayar_diffuse_bsdf, roughness 0 (Lambert). "
        f"{GGX_RULE}. {sparkle}.")
    mat.setAttribute("flakelab_table", exr_file)
    mat.setAttribute("flakelab_ggx_rule", "alpha_ggx = alpha_beckmann")
    mat.setAttribute("flakelab_sparkle", "none" if not flakes else "not carried")
    ok, msg = doc.validate()
    if not ok:
        raise ValueError(f"MaterialX validation failed: {msg}")
    return mx, doc


def write_look(text, path):
    """Writes the paint's look: `path` (a .look.mtlx) and beside it the material table EXR it
    reads, `<stem>_table.exr` (stem: the document's name less `.look.mtlx`), named relatively in
    the document. Returns (document path, table path)."""
    folder, base = os.path.split(os.path.abspath(path))
    stem = base[: -len(".look.mtlx")] if base.endswith(".look.mtlx") else os.path.splitext(base)[0]
    exr_name = f"{stem}_table.exr"
    mx, doc = document(text, exr_name)  # validated before anything is written
    exr = native.names.inside(folder, exr_name)
    native.core.write_material_exr(text, exr)
    with native.files.atomic_path(path) as tmp:
        mx.writeToXmlFile(doc, tmp)
    return path, exr

