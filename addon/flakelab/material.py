"""The paint material: a node tree built from scratch (node types and socket identifiers, never
localised names) that Cycles and EEVEE both render.

The numbers come from the core, in the paint's `flakelab.PaintState`: for 32 view angles, the
colours of four Beckmann Glossy lobes (the binder's gloss, the flake lobe as a narrow plus a
broad lobe, and a sharp flake lobe for a paint whose sharpest flake population is a peak the
other two cannot hold; nil colour otherwise) and a Diffuse shade, and the lobes' roughnesses, fitted there to the model
(rust/core/src/material/table.rs). The tree reads them from a small float image by the view
angle cos ϑ = N·V, the one thing a shading node can know of the geometry, at the texture
coordinates the core's `table_axes()` names; nothing here decides a number.

Sparkle: discrete flakes on a Voronoi grid whose cell size is the flake size; each cell tilts the
normal of a sharp glossy lobe by a random angle of the flake spread (√δ, seen from air η√δ), so
that averaged over many flakes the glints make up the flake lobe. It is off by default (the lobe
is the average); `sparkle` in the paint state turns it on.
"""

import bpy
import numpy as np

from . import native

GROUP = "Flakelab Paint Closures"
IMAGE_PREFIX = "Flakelab LUT "
_axes = None


def axes():
    """The table's axes as the core defines them (`flakelab.table_axes`), read once."""
    global _axes
    if _axes is None:
        _axes = native.core.table_axes()
    return _axes


def _sock(sockets, identifier):
    for s in sockets:
        if s.identifier == identifier:
            return s
    raise KeyError(f"no socket {identifier!r} in {[s.identifier for s in sockets]}")


SPARKLE_INPUTS = ("Sparkle", "Cell Scale", "Flake Radius", "Coverage", "Glint")
#: Cycles' Anisotropy of the three lobes, with the view direction as the tangent (the table's
#: last row; the core's `material/table.rs`).
ANISOTROPY_INPUTS = ("Gloss Anisotropy", "Flake Anisotropy", "Broad Anisotropy")
#: Bumped when the group's nodes or sockets change: an older group in a .blend stays, renamed,
#: with the materials that use it, each rebuilt on its next paint change (`_group`).
GROUP_VERSION = 8
#: The group's input for the direction towards the viewer (world space, unit length).
VIEW_INPUT = "View"
#: Each material's own group of its whole tree, the one node its Surface panel shows.
PAINT_PREFIX = "Flakelab Paint · "


def _group():
    """The closures, shared by every paint material: inputs are colours, roughnesses and the
    sparkle's parameters (from the core)."""
    g = bpy.data.node_groups.get(GROUP)
    if g is not None and g.get("flakelab_version") == GROUP_VERSION:
        return g
    if g is not None:
        # An older Flakelab's closures stay with the materials that use them, under a name of their
        # own: rebuilt in place, every other paint material of the file would lose the links into
        # it (Blender drops a group node's links when its sockets are remade) and render grey until
        # its paint changes. Each such material gets this version's group on its next change.
        g.name = f"{GROUP} (version {g.get('flakelab_version', 0)})"
    g = bpy.data.node_groups.new(GROUP, "ShaderNodeTree")
    for name, kind in [
        ("Gloss Color", "NodeSocketColor"), ("Gloss Roughness", "NodeSocketFloat"),
        ("Flake Color", "NodeSocketColor"), ("Flake Roughness", "NodeSocketFloat"),
        ("Broad Color", "NodeSocketColor"), ("Broad Roughness", "NodeSocketFloat"),
        ("Shade Color", "NodeSocketColor"),
        ("Sharp Color", "NodeSocketColor"), ("Sharp Roughness", "NodeSocketFloat"),
    ] + [(n, "NodeSocketFloat") for n in ANISOTROPY_INPUTS + SPARKLE_INPUTS] + [(VIEW_INPUT, "NodeSocketVector")]:
        sock = g.interface.new_socket(name, in_out="INPUT", socket_type=kind)
        # The sparkle's parameters are the paint's (written from the core, the Sparkle checkbox
        # switches them) and the view direction is the tree's: no editable number in the
        # material's Surface panel.
        sock.hide_value = name in SPARKLE_INPUTS or name == VIEW_INPUT
    g.interface.new_socket("BSDF", in_out="OUTPUT", socket_type="NodeSocketShader")
    gin = g.nodes.new("NodeGroupInput")
    gout = g.nodes.new("NodeGroupOutput")
    gin.location, gout.location = (-1400, 0), (900, 0)
    inp = {s.name: s for s in gin.outputs}

    def glossy(color, rough, normal=None, aniso=None, loc=(0, 0)):
        b = g.nodes.new("ShaderNodeBsdfGlossy")
        b.distribution = "BECKMANN"
        b.location = loc
        g.links.new(color, _sock(b.inputs, "Color"))
        g.links.new(rough, _sock(b.inputs, "Roughness"))
        if normal is not None:
            g.links.new(normal, _sock(b.inputs, "Normal"))
        if aniso is not None:
            # Stretched across the plane of the view: the tangent is the view direction (Cycles
            # projects it onto the surface).
            g.links.new(aniso, _sock(b.inputs, "Anisotropy"))
            g.links.new(inp[VIEW_INPUT], _sock(b.inputs, "Tangent"))
        return b.outputs[0]

    def mix_rgb(op, a, b, loc):
        n = g.nodes.new("ShaderNodeVectorMath")  # colours as vectors: component-wise scale
        n.operation = op
        n.location = loc
        g.links.new(a, _sock(n.inputs, "Vector"))
        if op == "SCALE":
            g.links.new(b, _sock(n.inputs, "Scale"))
        else:
            g.links.new(b, _sock(n.inputs, "Vector_001"))
        return _sock(n.outputs, "Vector")

    def vmath(op, a, b=None, loc=(0, 0)):
        n = g.nodes.new("ShaderNodeVectorMath")
        n.operation = op
        n.location = loc
        g.links.new(a, _sock(n.inputs, "Vector"))
        if b is not None:
            g.links.new(b, _sock(n.inputs, "Scale" if op == "SCALE" else "Vector_001"))
        return _sock(n.outputs, "Value" if op == "DOT_PRODUCT" else "Vector")

    m = lambda op, a=None, b=None, c=None, loc=(0, 0): _math(g, op, a, b, c, loc)  # noqa: E731

    # --- sparkle: one glint per flake of a Voronoi grid ------------------------------------
    tc = g.nodes.new("ShaderNodeTexCoord")
    tc.location = (-1400, -700)
    vor = g.nodes.new("ShaderNodeTexVoronoi")
    vor.voronoi_dimensions = "3D"
    vor.feature = "F1"
    vor.distance = "EUCLIDEAN"
    vor.location = (-1150, -700)
    g.links.new(_sock(tc.outputs, "Object"), _sock(vor.inputs, "Vector"))
    g.links.new(inp["Cell Scale"], _sock(vor.inputs, "Scale"))
    _sock(vor.inputs, "Randomness").default_value = 1.0
    noise = g.nodes.new("ShaderNodeTexWhiteNoise")
    noise.noise_dimensions = "3D"
    noise.location = (-950, -900)
    g.links.new(_sock(vor.outputs, "Position"), _sock(noise.inputs, "Vector"))
    sep = g.nodes.new("ShaderNodeSeparateColor")
    sep.location = (-950, -650)
    g.links.new(_sock(vor.outputs, "Color"), sep.inputs[0])
    u1, u2, u3 = sep.outputs[0], sep.outputs[1], sep.outputs[2]
    u4 = _sock(noise.outputs, "Value")

    def gauss(ua, ub, trig, y):
        # Box–Muller: √(−2 ln u) · cos/sin(2π u′)
        ln = m("LOGARITHM", m("MAXIMUM", ua, 1e-7, loc=(-750, y)), 2.718281828459045, loc=(-600, y))
        rad = m("SQRT", m("MULTIPLY", ln, -2.0, loc=(-450, y)), loc=(-300, y))
        ang = m(trig, m("MULTIPLY", ub, 6.283185307179586, loc=(-450, y - 60)), loc=(-300, y - 60))
        return m("MULTIPLY", rad, ang, loc=(-150, y))

    g1, g2, g3 = gauss(u1, u2, "COSINE", -600), gauss(u1, u2, "SINE", -750), gauss(u3, u4, "COSINE", -900)
    comb = g.nodes.new("ShaderNodeCombineXYZ")
    comb.location = (0, -750)
    for sock, v in zip(comb.inputs, (g1, g2, g3)):
        g.links.new(v, sock)
    # Slopes of the rest of the lobe's width: α_rest = α_f √(1 − glint²), σ = α_rest/√2 per
    # component (Beckmann slopes are Gaussian); α_f = roughness².
    alpha_f = m("POWER", inp["Flake Roughness"], 2.0, loc=(-700, -300))
    rest = m("SQRT", m("SUBTRACT", 1.0, m("POWER", inp["Glint"], 2.0, loc=(-700, -400)), loc=(-550, -400)), loc=(-400, -400))
    sigma = m("MULTIPLY", m("MULTIPLY", alpha_f, rest, loc=(-250, -350)), 0.7071067811865476, loc=(-100, -350))
    geo = g.nodes.new("ShaderNodeNewGeometry")
    geo.location = (0, -450)
    nrm = _sock(geo.outputs, "Normal")
    p = vmath("SCALE", comb.outputs[0], sigma, loc=(150, -700))
    p_t = vmath("SUBTRACT", p, vmath("SCALE", nrm, vmath("DOT_PRODUCT", p, nrm, loc=(300, -800)), loc=(450, -800)), loc=(600, -700))
    tilted = vmath("NORMALIZE", vmath("ADD", nrm, p_t, loc=(750, -700)), loc=(900, -700))
    inside = m("LESS_THAN", _sock(vor.outputs, "Distance"), inp["Flake Radius"], loc=(-950, -450))
    # Glint colour: the flake lobe's ÷ coverage, inside flakes, when sparkle is on.
    on = m("MULTIPLY", inside, inp["Sparkle"], loc=(-800, -450))
    glint_w = m("DIVIDE", on, m("MAXIMUM", inp["Coverage"], 1e-6, loc=(-800, -550)), loc=(-650, -450))
    # A tilted flake seen from the view V: its radiance is that of a facet whose projected area
    # on the paint is the flake's, so it is foreshortened by (V·n_t)/((V·N)(N·n_t)).
    inc = inp[VIEW_INPUT]
    fore = m("DIVIDE", vmath("DOT_PRODUCT", inc, tilted, loc=(1050, -850)),
             m("MAXIMUM", m("MULTIPLY", vmath("DOT_PRODUCT", inc, nrm, loc=(1050, -950)), vmath("DOT_PRODUCT", nrm, tilted, loc=(1050, -1050)), loc=(1200, -1000)), 1e-4, loc=(1300, -1000)),
             loc=(1400, -900))
    glint_w = m("MULTIPLY", glint_w, m("MAXIMUM", fore, 0.0, loc=(1500, -900)), loc=(1600, -800))
    glint_col = mix_rgb("SCALE", inp["Flake Color"], glint_w, (1700, -600))
    glint_rough = m("MULTIPLY", inp["Flake Roughness"], m("SQRT", inp["Glint"], loc=(-650, -250)), loc=(-500, -300))
    smooth_col = mix_rgb("SCALE", inp["Flake Color"], m("SUBTRACT", 1.0, inp["Sparkle"], loc=(-650, -100)), (-500, -50))

    lobes = [
        glossy(inp["Gloss Color"], inp["Gloss Roughness"], aniso=inp["Gloss Anisotropy"], loc=(300, 400)),
        glossy(smooth_col, inp["Flake Roughness"], aniso=inp["Flake Anisotropy"], loc=(300, 200)),
        glossy(inp["Broad Color"], inp["Broad Roughness"], aniso=inp["Broad Anisotropy"], loc=(300, 0)),
        glossy(glint_col, glint_rough, tilted, loc=(1050, -500)),
        # Round: its population is far sharper than the view's stretch of the other lobes.
        glossy(inp["Sharp Color"], inp["Sharp Roughness"], loc=(300, 600)),
    ]
    d = g.nodes.new("ShaderNodeBsdfDiffuse")
    d.location = (300, -200)
    g.links.new(inp["Shade Color"], _sock(d.inputs, "Color"))
    _sock(d.inputs, "Roughness").default_value = 0.0
    acc = lobes[0]
    for k, sh in enumerate(lobes[1:] + [d.outputs[0]]):
        add = g.nodes.new("ShaderNodeAddShader")
        add.location = (600 + 60 * k, 300 - 120 * k)
        g.links.new(acc, _sock(add.inputs, "Shader"))
        g.links.new(sh, _sock(add.inputs, "Shader_001"))
        acc = add.outputs[0]
    g.links.new(acc, gout.inputs[0])
    g["flakelab_version"] = GROUP_VERSION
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


def _paint_group_node(mat):
    """The material's one node the Surface panel shows: the group of its paint's whole tree."""
    if mat.node_tree is None:
        return None
    return next((n for n in mat.node_tree.nodes if n.type == "GROUP" and n.node_tree is not None and n.node_tree.get("flakelab_paint") == 1), None)


def _paint_tree(mat):
    node = _paint_group_node(mat)
    return node.node_tree if node is not None else None


def tree_image(mat):
    """The lookup image the material's tree reads (whatever the material is called now), inside
    its paint group or, in a tree of an older Flakelab, among its own nodes."""
    for nt in (_paint_tree(mat), mat.node_tree):
        if nt is None:
            continue
        img = next((n.image for n in nt.nodes if n.bl_idname == "ShaderNodeTexImage" and n.image is not None
                    and n.image.name.startswith(IMAGE_PREFIX)), None)
        if img is not None:
            return img
    return None


def table_image(mat, width, height, pixels, reuse=True):
    """The material's lookup image (float, non-colour, packed into the .blend), updated in place;
    the one its tree reads, renamed after the material when the material was renamed. `reuse`
    False: the tree's image belongs to another material too (a copy), so this one gets its own."""
    name = IMAGE_PREFIX + mat.name
    in_tree = tree_image(mat)
    img = in_tree if reuse else None
    if img is None:
        img = bpy.data.images.get(name)
        if not reuse and img == in_tree:
            img = None  # a new one: Blender suffixes the name the copy's original holds
    if img is not None and img.name != name and name not in bpy.data.images:
        img.name = name
    if img is None or tuple(img.size) != (width, height):
        if img is not None:
            bpy.data.images.remove(img)
        img = bpy.data.images.new(name, width, height, alpha=True, float_buffer=True, is_data=True)
    img.colorspace_settings.name = "Non-Color"
    img.pixels.foreach_set(pixels)
    img.file_format = "OPEN_EXR"
    img.update()
    # Packed at once (32 × 8 floats: well under a millisecond): a packed image is not "modified",
    # so Revert and Quit do not ask to save it, and the .blend carries the table as it is.
    img.pack()
    img["flakelab_dirty"] = 0
    return img


def pack_tables():
    """Packs the lookup images changed since the last save (a save_pre handler calls this)."""
    for img in bpy.data.images:
        if img.name.startswith(IMAGE_PREFIX) and (img.get("flakelab_dirty") or img.packed_file is None):
            img.pack()
            img["flakelab_dirty"] = 0


def _view_cycles(nt, loc):
    """Cycles: Geometry → Incoming, the direction back along the ray that hit the point (camera
    rays and reflected ones alike)."""
    geo = nt.nodes.new("ShaderNodeNewGeometry")
    geo.location = loc
    return _sock(geo.outputs, "Incoming")


def _view_eevee(nt, loc):
    """EEVEE: the camera's view vector in world space, reversed. EEVEE's Incoming is wrong under
    an orthographic camera (the table is read at the grazing column and the paint renders
    black; README "The paint material"), its camera view vector is right under both kinds."""
    cam = nt.nodes.new("ShaderNodeCameraData")
    cam.location = loc
    to_world = nt.nodes.new("ShaderNodeVectorTransform")
    to_world.vector_type = "VECTOR"
    to_world.convert_from = "CAMERA"
    to_world.convert_to = "WORLD"
    to_world.location = (loc[0] + 180, loc[1])
    nt.links.new(_sock(cam.outputs, "View Vector"), to_world.inputs[0])
    back = nt.nodes.new("ShaderNodeVectorMath")
    back.operation = "SCALE"
    back.location = (loc[0] + 360, loc[1])
    nt.links.new(to_world.outputs[0], _sock(back.inputs, "Vector"))
    _sock(back.inputs, "Scale").default_value = -1.0
    unit = nt.nodes.new("ShaderNodeVectorMath")
    unit.operation = "NORMALIZE"
    unit.location = (loc[0] + 540, loc[1])
    nt.links.new(_sock(back.outputs, "Vector"), _sock(unit.inputs, "Vector"))
    return _sock(unit.outputs, "Vector")


#: Each engine's Material Output target, the paint group's output socket for it, and its view direction.
ENGINES = (("CYCLES", "Cycles", _view_cycles), ("EEVEE", "EEVEE", _view_eevee))


def _closures(nt, img, view, y):
    """The table read at the view angle cos ϑ = |N·V| and the closures' group fed from it, for
    the view direction `view`; returns the group node."""
    geo = nt.nodes.new("ShaderNodeNewGeometry")
    geo.location = (-900, y + 200)
    dot = nt.nodes.new("ShaderNodeVectorMath")
    dot.operation = "DOT_PRODUCT"
    dot.location = (-700, y)
    nt.links.new(_sock(geo.outputs, "Normal"), _sock(dot.inputs, "Vector"))
    nt.links.new(view, _sock(dot.inputs, "Vector_001"))
    cos_v = _math(nt, "ABSOLUTE", _sock(dot.outputs, "Value"), loc=(-520, y))
    ax = axes()
    # Texel centres: u = u_scale·cos ϑ + u_offset (the core's table axes).
    u = _math(nt, "MULTIPLY_ADD", cos_v, ax["u_scale"], ax["u_offset"], loc=(-350, y))
    reads = {}
    for row, name in enumerate(ax["rows"]):
        xyz = nt.nodes.new("ShaderNodeCombineXYZ")
        xyz.location = (-150, y + 400 - 200 * row)
        nt.links.new(u, _sock(xyz.inputs, "X"))
        _sock(xyz.inputs, "Y").default_value = ax["row_v"][row]
        tex = nt.nodes.new("ShaderNodeTexImage")
        tex.image = img
        tex.interpolation = "Linear"
        tex.extension = "EXTEND"
        tex.location = (50, y + 400 - 200 * row)
        nt.links.new(xyz.outputs[0], _sock(tex.inputs, "Vector"))
        reads[name] = _sock(tex.outputs, "Color")
    grp = nt.nodes.new("ShaderNodeGroup")
    grp.node_tree = _group()
    grp.location = (650, y)
    sep = nt.nodes.new("ShaderNodeSeparateColor")
    sep.location = (350, y - 500)
    nt.links.new(reads["roughness"], sep.inputs[0])
    gi = grp.inputs
    nt.links.new(reads["gloss"], gi[0])
    nt.links.new(sep.outputs[0], gi[1])
    nt.links.new(reads["flake"], gi[2])
    nt.links.new(sep.outputs[1], gi[3])
    nt.links.new(reads["broad"], gi[4])
    nt.links.new(sep.outputs[2], gi[5])
    nt.links.new(reads["shade"], gi[6])
    nt.links.new(reads["sharp"], gi["Sharp Color"])
    sep_s = nt.nodes.new("ShaderNodeSeparateColor")
    sep_s.location = (350, y - 900)
    nt.links.new(reads["sharp_roughness"], sep_s.inputs[0])
    nt.links.new(sep_s.outputs[0], gi["Sharp Roughness"])
    sep_a = nt.nodes.new("ShaderNodeSeparateColor")
    sep_a.location = (350, y - 700)
    nt.links.new(reads["anisotropy"], sep_a.inputs[0])
    for k, name in enumerate(ANISOTROPY_INPUTS):
        nt.links.new(sep_a.outputs[k], gi[name])
    nt.links.new(view, gi[VIEW_INPUT])
    return grp


def build(mat, width, height, pixels):
    """(Re)builds the material's node tree around the lookup image: one group node of the
    material's own ("Flakelab Paint · <material>", no inputs, so that the Surface panel shows one
    line), which holds the closures twice, one per engine's Material Output (Cycles, EEVEE), each
    with that engine's view direction. A group shared with a copy of the material (Blender copies
    share node groups and images) is left to the copy: this material gets its own, and its own
    image."""
    inner = _paint_tree(mat)
    shared = inner is not None and inner.users > 1
    img = table_image(mat, width, height, pixels, reuse=not shared)
    # Blender 5.0 gives every material a node tree and deprecates use_nodes; 4.5 needs it set.
    if bpy.app.version < (5, 0, 0) and not mat.use_nodes:
        mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    name = PAINT_PREFIX + mat.name
    if inner is None or shared:
        inner = bpy.data.node_groups.new(name, "ShaderNodeTree")
        inner["flakelab_paint"] = 1
    elif inner.name != name:
        inner.name = name
    inner.nodes.clear()
    inner.interface.clear()
    gout = inner.nodes.new("NodeGroupOutput")
    gout.location = (1200, 0)
    for k, (_, label, view) in enumerate(ENGINES):
        inner.interface.new_socket(label, in_out="OUTPUT", socket_type="NodeSocketShader")
        y = -1600 * k
        grp = _closures(inner, img, view(inner, (-1700, y)), y)
        inner.links.new(grp.outputs[0], gout.inputs[k])
    node = nt.nodes.new("ShaderNodeGroup")
    node.node_tree = inner
    for k, (target, _, _) in enumerate(ENGINES):
        out = nt.nodes.new("ShaderNodeOutputMaterial")
        out.target = target
        out.location = (300, -200 * k)
        nt.links.new(node.outputs[k], _sock(out.inputs, "Surface"))
        out.is_active_output = k == 0
    mat["flakelab_material"] = 1
    return img


def _group_nodes(mat):
    """The material's closure group nodes (one per engine), inside its paint group."""
    inner = _paint_tree(mat)
    if inner is None:
        return []
    return [n for n in inner.nodes if n.type == "GROUP" and n.node_tree and n.node_tree.name.startswith(GROUP)]


def set_sparkle(mat, sparkle, on):
    """Writes the sparkle parameters (from the core) into the group node's inputs."""
    values = {"Sparkle": 1.0 if on else 0.0, "Cell Scale": sparkle["cells_per_m"], "Flake Radius": sparkle["radius_cells"],
              "Coverage": sparkle["coverage"], "Glint": sparkle["glint"]}
    for grp in _group_nodes(mat):
        for sock in grp.inputs:
            if sock.name in values:
                _set_input(sock, values[sock.name])


def set_sparkle_on(mat, on):
    """Switches the glints on or off; a paint without flakes to sparkle stays off."""
    for grp in _group_nodes(mat):
        for sock in grp.inputs:
            if sock.name == "Sparkle":
                _set_input(sock, 1.0 if on and mat.get("flakelab_sparkle_ok") == 1 else 0.0)


def _set_input(sock, value):
    """Sets a float input where its value changes: each write tags the material for a redraw
    (a tenth of a millisecond each; a slider move mostly leaves the sparkle as it was)."""
    if sock.default_value != float(np.float32(value)):
        sock.default_value = value


#: Glint parameters that draw nothing (a paint without a composition has no flakes to sparkle).
NO_SPARKLE = {"cells_per_m": 1.0, "radius_cells": 0.0, "coverage": 1.0, "glint": 1.0}


def apply(mat, st, sparkle=None):
    """Makes `mat` render the paint of PaintState `st`: its table (from the core) into the
    lookup image, the tree built or updated. `sparkle`: True/False, or None for the material's
    own setting."""
    table = st.table
    width, height = table["width"], table["height"]
    pixels = np.frombuffer(table["pixels"], dtype="<f4")
    inner = _paint_tree(mat)
    groups = _group_nodes(mat)
    # A tree of this version: the material's own paint group (not one it shares with a copy),
    # both engines' closures, the closures' group of this version (a .blend of an older Flakelab
    # is rebuilt).
    current = (inner is not None and inner.users == 1 and len(groups) == 2
               and all(g.node_tree.get("flakelab_version") == GROUP_VERSION for g in groups))
    img = tree_image(mat) if mat.get("flakelab_material") == 1 and current else None
    if img is not None and tuple(img.size) == (width, height):
        table_image(mat, width, height, pixels)
    else:
        build(mat, width, height, pixels)
    on = getattr(getattr(mat, "flakelab", None), "sparkle", False) if sparkle is None else sparkle
    params = st.sparkle
    mat["flakelab_sparkle_ok"] = 0 if params is None else 1
    if params is None:
        params, on = NO_SPARKLE, False
    set_sparkle(mat, params, on)
