"""The paint material: a node tree built from scratch (node types and socket identifiers, never
localised names) that Cycles and EEVEE both render.

The numbers come from the core (`flakelab._native.material_lut`): for 32 view angles, the colours
of three Beckmann Glossy lobes (the binder's gloss, the flake lobe as a narrow plus a broad lobe)
and a Diffuse shade, and the lobes' roughnesses, fitted there to the model (rust/core/src/
material.rs). The tree reads them from a small float image by the view angle cos ϑ = N·V, the
one thing a shading node can know of the geometry; nothing here decides a number.

Sparkle: discrete flakes on a Voronoi grid whose cell size is the flake size; each cell tilts the
normal of a sharp glossy lobe by a random angle of the flake spread (√δ, seen from air η√δ), so
that averaged over many flakes the glints make up the flake lobe. It is off by default (the lobe
is the average); `sparkle` in the paint state turns it on.
"""

import bpy

GROUP = "Flakelab Paint Closures"
IMAGE_PREFIX = "Flakelab LUT "
#: Rows of the lookup image (rust/core/src/material.rs, `Lut::pixels`).
ROW_GLOSS, ROW_FLAKE, ROW_BROAD, ROW_SHADE, ROW_ROUGH = range(5)


def _sock(sockets, identifier):
    for s in sockets:
        if s.identifier == identifier:
            return s
    raise KeyError(f"no socket {identifier!r} in {[s.identifier for s in sockets]}")


def _group():
    """The closures, shared by every paint material: inputs are colours and roughnesses."""
    g = bpy.data.node_groups.get(GROUP)
    if g is not None and g.get("flakelab_version") == 2:
        return g
    if g is None:
        g = bpy.data.node_groups.new(GROUP, "ShaderNodeTree")
    g.nodes.clear()
    g.interface.clear()
    for name, kind in [
        ("Gloss Color", "NodeSocketColor"), ("Gloss Roughness", "NodeSocketFloat"),
        ("Flake Color", "NodeSocketColor"), ("Flake Roughness", "NodeSocketFloat"),
        ("Broad Color", "NodeSocketColor"), ("Broad Roughness", "NodeSocketFloat"),
        ("Shade Color", "NodeSocketColor"),
    ]:
        g.interface.new_socket(name, in_out="INPUT", socket_type=kind)
    g.interface.new_socket("BSDF", in_out="OUTPUT", socket_type="NodeSocketShader")
    gin = g.nodes.new("NodeGroupInput")
    gout = g.nodes.new("NodeGroupOutput")
    gin.location, gout.location = (-600, 0), (600, 0)
    lobes = []
    for k, (col, rough) in enumerate([(0, 1), (2, 3), (4, 5)]):
        b = g.nodes.new("ShaderNodeBsdfGlossy")
        b.distribution = "BECKMANN"
        b.location = (-200, 300 - 200 * k)
        g.links.new(gin.outputs[col], _sock(b.inputs, "Color"))
        g.links.new(gin.outputs[rough], _sock(b.inputs, "Roughness"))
        lobes.append(b)
    d = g.nodes.new("ShaderNodeBsdfDiffuse")
    d.location = (-200, -350)
    g.links.new(gin.outputs[6], _sock(d.inputs, "Color"))
    _sock(d.inputs, "Roughness").default_value = 0.0
    shaders = lobes + [d]
    acc = shaders[0].outputs[0]
    for k, sh in enumerate(shaders[1:]):
        add = g.nodes.new("ShaderNodeAddShader")
        add.location = (150 + 100 * k, 200 - 150 * k)
        g.links.new(acc, _sock(add.inputs, "Shader"))
        g.links.new(sh.outputs[0], _sock(add.inputs, "Shader_001"))
        acc = add.outputs[0]
    g.links.new(acc, gout.inputs[0])
    g["flakelab_version"] = 2
    return g


def _math(nt, op, a=None, b=None, c=None, loc=(0, 0)):
    n = nt.nodes.new("ShaderNodeMath")
    n.operation = op
    n.location = loc
    for ident, v in (("Value", a), ("Value_001", b), ("Value_002", c)):
        if v is None:
            continue
        if isinstance(v, (int, float)):
            _sock(n.inputs, ident).default_value = v
        else:
            nt.links.new(v, _sock(n.inputs, ident))
    return n.outputs[0]


def lut_image(mat, width, height, pixels):
    """The material's lookup image (float, non-colour, packed into the .blend), updated in place."""
    name = IMAGE_PREFIX + mat.name
    img = bpy.data.images.get(name)
    if img is None or tuple(img.size) != (width, height):
        if img is not None:
            bpy.data.images.remove(img)
        img = bpy.data.images.new(name, width, height, alpha=True, float_buffer=True, is_data=True)
    img.colorspace_settings.name = "Non-Color"
    img.pixels.foreach_set(pixels)
    img.file_format = "OPEN_EXR"
    img.update()
    # Packed into the .blend when it is saved (`pack_tables`), not on every slider move.
    img["flakelab_dirty"] = 1
    return img


def pack_tables():
    """Packs the lookup images changed since the last save (a save_pre handler calls this)."""
    for img in bpy.data.images:
        if img.name.startswith(IMAGE_PREFIX) and (img.get("flakelab_dirty") or img.packed_file is None):
            img.pack()
            img["flakelab_dirty"] = 0


def build(mat, width, height, pixels):
    """(Re)builds the material's node tree around the lookup image."""
    img = lut_image(mat, width, height, pixels)
    # Blender 5.0 gives every material a node tree and deprecates use_nodes; 4.5 needs it set.
    if bpy.app.version < (5, 0, 0) and not mat.use_nodes:
        mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    out.location = (900, 0)
    grp = nt.nodes.new("ShaderNodeGroup")
    grp.node_tree = _group()
    grp.location = (650, 0)
    nt.links.new(grp.outputs[0], _sock(out.inputs, "Surface"))
    geo = nt.nodes.new("ShaderNodeNewGeometry")
    geo.location = (-900, 0)
    dot = nt.nodes.new("ShaderNodeVectorMath")
    dot.operation = "DOT_PRODUCT"
    dot.location = (-700, 0)
    nt.links.new(_sock(geo.outputs, "Normal"), _sock(dot.inputs, "Vector"))
    nt.links.new(_sock(geo.outputs, "Incoming"), _sock(dot.inputs, "Vector_001"))
    cos_v = _math(nt, "ABSOLUTE", _sock(dot.outputs, "Value"), loc=(-520, 0))
    # Texel centres: cos ϑ = 0 at u = 0.5/W, cos ϑ = 1 at u = 1 − 0.5/W (linear in between).
    u = _math(nt, "MULTIPLY_ADD", cos_v, (width - 1) / width, 0.5 / width, loc=(-350, 0))
    reads = {}
    for row in range(height):
        xyz = nt.nodes.new("ShaderNodeCombineXYZ")
        xyz.location = (-150, 400 - 200 * row)
        nt.links.new(u, _sock(xyz.inputs, "X"))
        _sock(xyz.inputs, "Y").default_value = (row + 0.5) / height
        tex = nt.nodes.new("ShaderNodeTexImage")
        tex.image = img
        tex.interpolation = "Linear"
        tex.extension = "EXTEND"
        tex.location = (50, 400 - 200 * row)
        nt.links.new(xyz.outputs[0], _sock(tex.inputs, "Vector"))
        reads[row] = _sock(tex.outputs, "Color")
    sep = nt.nodes.new("ShaderNodeSeparateColor")
    sep.location = (350, -500)
    nt.links.new(reads[ROW_ROUGH], sep.inputs[0])
    gi = grp.inputs
    nt.links.new(reads[ROW_GLOSS], gi[0])
    nt.links.new(sep.outputs[0], gi[1])
    nt.links.new(reads[ROW_FLAKE], gi[2])
    nt.links.new(sep.outputs[1], gi[3])
    nt.links.new(reads[ROW_BROAD], gi[4])
    nt.links.new(sep.outputs[2], gi[5])
    nt.links.new(reads[ROW_SHADE], gi[6])
    mat["flakelab_material"] = 1
    return img


def apply(mat, core, paint_json):
    """Makes `mat` render `paint_json`: bakes the table in the core, builds or updates the tree."""
    width, height, pixels = core._native.material_lut(paint_json)
    if mat.get("flakelab_material") == 1 and mat.node_tree is not None and any(n.type == "GROUP" for n in mat.node_tree.nodes):
        lut_image(mat, width, height, pixels)
    else:
        build(mat, width, height, pixels)
