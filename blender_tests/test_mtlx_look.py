"""The full look as MaterialX (`addon/flakelab/mtlx_look.py`): the document validates against the
bundled MaterialX's standard library, its image nodes read the paint's own table, its texture
coordinate network is the core's axis function (the graph evaluated here, node by node), the
batch writes it and refuses it where Blender bundles no MaterialX, and what Blender's USD import
makes of it."""

import math
import os

import flakelab
import numpy as np
import pytest

PRESETS = ("gold-metallic", "silver-metallic")  # gloss mirror-centred at 31 of 32 view angles; at 10
#: ΔE00 median, p95 of the look as MaterialX defines it (GGX) against the model, in-plane fidelity geometries.
GGX_LOOK = {"gold-metallic": (5.01, 9.75), "silver-metallic": (6.05, 16.39)}


@pytest.fixture(scope="module")
def modules():
    from bl_ext.flakelab_src.flakelab import batch, mtlx_look

    return batch, mtlx_look


def _refused(mtlx_look):
    """Where this Blender bundles no MaterialX (the bpy 4.2 module), the look is refused with
    the export's one error, and nothing is written."""
    with pytest.raises(RuntimeError, match="does not ship"):
        mtlx_look.write_look(flakelab._native.preset("gold-metallic"), "never.look.mtlx")
    assert not os.path.exists("never.look.mtlx") and not os.path.exists("never_table.exr")


@pytest.fixture(scope="module")
def looks(modules, tmp_path_factory):
    batch, mtlx_look = modules
    if not batch.bundled("MaterialX"):
        return None
    d = tmp_path_factory.mktemp("look")
    return {p: mtlx_look.write_look(flakelab._native.preset(p), str(d / f"{p}.look.mtlx")) for p in PRESETS}


def _read(mtlx_look, path):
    mx = mtlx_look.materialx()
    doc = mx.createDocument()
    mx.readFromXmlFile(doc, path)
    doc.setDataLibrary(mtlx_look.standard_library(mx))
    return mx, doc


def _numbers(inp):
    return [float(x) for x in inp.getValueString().split(",")]


def evaluate(doc, name, env, output=""):
    """The value of node `name` (its output `output`) of the document, the arithmetic nodes
    evaluated as MaterialX's stdlib defines them, the geometry nodes from `env` (N,
    viewdirection, tangent: world-space vectors) and image nodes from env["image"](file, uv)."""
    node = doc.getNode(name)
    cat = node.getCategory()

    def arg(key):
        inp = node.getInput(key)
        if inp is None:  # the definition's default
            return _numbers(node.getNodeDef().getActiveInput(key))[0] if node.getNodeDef().getActiveInput(key).getType() == "float" else None
        if inp.getNodeName():
            return evaluate(doc, inp.getNodeName(), env, inp.getOutputString())
        v = _numbers(inp) if inp.getType() not in ("string", "filename") else inp.getValueString()
        return v[0] if isinstance(v, list) and len(v) == 1 else (np.array(v) if isinstance(v, list) else v)

    geometry = {"normal": "N", "viewdirection": "viewdirection", "tangent": "tangent"}
    if cat in geometry:
        assert arg("space") == "world", (name, arg("space"))
        return np.asarray(env[geometry[cat]], dtype=float)
    binary = {"multiply": np.multiply, "add": np.add, "subtract": np.subtract, "divide": np.divide, "dotproduct": np.dot}
    if cat in binary:
        return binary[cat](arg("in1"), arg("in2"))
    if cat == "absval":
        return np.abs(arg("in"))
    if cat == "clamp":
        return np.clip(arg("in"), arg("low"), arg("high"))
    if cat == "normalize":
        v = arg("in")
        return v / np.linalg.norm(v)
    if cat == "ifgreatereq":
        return arg("in1") if arg("value1") >= arg("value2") else arg("in2")
    if cat == "combine2":
        return np.array([arg("in1"), arg("in2")])
    if cat == "separate3":
        return arg("in")[{"outr": 0, "outg": 1, "outb": 2}[output]]
    if cat == "image":
        assert (arg("filtertype"), arg("uaddressmode"), arg("vaddressmode")) == ("linear", "clamp", "clamp")
        return env["image"](arg("file"), arg("texcoord"))
    raise AssertionError(f"no evaluator for {cat} ({name})")


def bilinear(pixels, width, height):
    """MaterialX's image node with linear filtering and clamped addressing: texel centres at
    ((i + 0.5)/W, (j + 0.5)/H), v = 0 the image's bottom row (`pixels` bottom row first, RGBA)."""
    img = np.asarray(pixels, dtype=float).reshape(height, width, 4)[:, :, :3]

    def read(_file, uv):
        x = np.clip(uv[0] * width - 0.5, 0, width - 1)
        y = np.clip(uv[1] * height - 0.5, 0, height - 1)
        i, j = min(int(x), width - 2), min(int(y), height - 2)
        fx, fy = x - i, y - j
        return ((img[j, i] * (1 - fx) + img[j, i + 1] * fx) * (1 - fy) + (img[j + 1, i] * (1 - fx) + img[j + 1, i + 1] * fx) * fy)

    return read


def _env(view_deg, phi_deg=0.0, normal=(0.0, 0.0, 1.0), image=None):
    t, p = math.radians(view_deg), math.radians(phi_deg)
    v = np.array([math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t)])
    return {"N": np.array(normal), "viewdirection": -v, "tangent": np.array([1.0, 0.0, 0.0]), "image": image}


def test_the_look_validates_and_reads_the_paints_table(modules, looks):
    batch, mtlx_look = modules
    if looks is None:
        return _refused(mtlx_look)
    axes = flakelab._native.table_axes()
    for preset, (path, exr) in looks.items():
        mx, doc = _read(mtlx_look, path)
        ok, msg = doc.validate()
        assert ok, msg
        assert doc.getVersionString() == "1.39"
        words = doc.getDocString()
        assert "GGX only" in words and "Beckmann" in words and f"MaterialX {mx.getVersionString()} has no flake" in words, words
        images = [n for n in doc.getNodes() if n.getCategory() == "image"]
        assert len(images) == len(axes["rows"]) == 8
        files = {n.getInputValue("file") for n in images}
        assert files == {f"{preset}_table.exr"} and os.path.join(os.path.dirname(path), files.pop()) == exr
        # The file is the paint's table: float32 both, equal (measured: equal).
        text = flakelab._native.preset(preset)
        w, h, want = flakelab._native.material_table(text)
        attrs, px = flakelab._native.read_material_exr(exr)
        assert dict(attrs)["flakelab:paint"] == preset and px == want
        if batch.bundled("OpenImageIO"):
            import OpenImageIO as oiio

            got = np.asarray(oiio.ImageBuf(exr).get_pixels(oiio.FLOAT), dtype=np.float32)  # top row first
            assert got.shape == (h, w, 4) and np.array_equal(got[::-1].ravel(), np.asarray(want, dtype=np.float32))
        # Each closure reads its own row: colour rows by name, roughness and anisotropy by channel.
        row_of = {n.getName(): axes["rows"].index(n.getName().rsplit("_table_", 1)[1]) for n in images}
        for lobe, *_ in mtlx_look.LOBES:
            bsdf = doc.getNode(f"{mx.createValidName(preset)}_{lobe}_bsdf")
            assert bsdf.getCategory() == "generalized_schlick_bsdf" and bsdf.getInputValue("distribution") == "ggx"
            for key in ("color0", "color90"):
                assert row_of[bsdf.getInput(key).getNodeName()] == axes["rows"].index(lobe)
        # Validation bites: a dangling connection is reported.
        doc.getNode(f"{mx.createValidName(preset)}_u").getInput("in1").setNodeName("nowhere")
        assert not doc.validate()[0]


def test_the_texture_coordinate_is_the_cores_axis_function(modules, looks):
    _, mtlx_look = modules
    if looks is None:
        return _refused(mtlx_look)
    axes = flakelab._native.table_axes()
    width = axes["width"]
    for preset, (path, _) in looks.items():
        mx, doc = _read(mtlx_look, path)
        p = mx.createValidName(preset)
        # u at the core's column angles is that column's texel centre, (k + 0.5)/W, from either
        # side of the surface (|N·V|) and any azimuth: float64 of exact binary constants, 1e-12.
        for k in (0, 7, 16, 31):
            view = math.degrees(math.acos(axes["column_cos"][k]))
            for env in (_env(view, 30.0), _env(view, 200.0, normal=(0.0, 0.0, -1.0))):
                assert evaluate(doc, f"{p}_u", env) == pytest.approx((k + 0.5) / width, abs=1e-12), (preset, k)
        # Each row's v is the core's row centre, to the bit (the document writes 17 digits).
        for row, name in enumerate(axes["rows"]):
            assert evaluate(doc, f"{p}_uv_{name}", _env(40.0))[1] == axes["row_v"][row]
        # Between columns the image reads the table as the core's reference does (linear in cos ϑ
        # between the two nearest columns), every row: float32 pixels, 1e-6 relative + 1e-9.
        w, h, px = flakelab._native.material_table(flakelab._native.preset(preset))
        table = np.asarray(px, dtype=float).reshape(h, w, 4)[:, :, :3]
        for view in (5.0, 33.3, 61.0, 84.0):
            c = math.cos(math.radians(view))
            x = c * (w - 1)
            i = min(int(x), w - 2)
            env = _env(view, 75.0, image=bilinear(px, w, h))
            for row, name in enumerate(axes["rows"]):
                want = table[row, i] * (1 - (x - i)) + table[row, i + 1] * (x - i)
                assert evaluate(doc, f"{p}_table_{name}", env) == pytest.approx(want, rel=1e-6, abs=1e-9), (preset, view, name)


def test_the_lobes_roughness_and_tangent_are_cycles(modules, looks):
    """(α_x, α_y) from √α and Anisotropy as the core's `beckmann_aniso` sets them (Cycles), and
    the tangent is the view projected onto the surface."""
    _, mtlx_look = modules
    if looks is None:
        return _refused(mtlx_look)
    path, _ = looks["gold-metallic"]
    mx, doc = _read(mtlx_look, path)
    p = mx.createValidName("gold-metallic")
    axes = flakelab._native.table_axes()
    v_rough = axes["row_v"][axes["rows"].index("roughness")]
    for r, a in ((0.2, 0.0), (0.3, 0.4), (0.25, -0.3), (0.9, 0.6), (0.1, 0.995)):
        def image(file, uv, r=r, a=a):
            return np.array([r, r, r]) if abs(uv[1] - v_rough) < 1e-9 else np.array([a, a, a])
        alpha, ac = r * r, max(-0.99, min(0.99, a))
        ax, ay = (alpha * (1 - ac), alpha / (1 - ac)) if ac >= 0 else (alpha / (1 + ac), alpha * (1 + ac))
        got = evaluate(doc, f"{p}_gloss_roughness", _env(50.0, image=image))
        # float64 arithmetic, the same operations in another order: 1e-12 relative.
        assert got == pytest.approx([min(ax, 1.0), min(ay, 1.0)], rel=1e-12), (r, a, got)
    for view, phi in ((50.0, 0.0), (20.0, 130.0), (80.0, -60.0)):
        env = _env(view, phi)
        t = evaluate(doc, f"{p}_T", env)
        want = np.array([math.cos(math.radians(phi)), math.sin(math.radians(phi)), 0.0])
        # The guard (1e-6 × the surface tangent) moves it by at most 1e-6 / sin ϑ (2.9e-6 at 20°).
        assert t == pytest.approx(want, abs=3e-6), (view, phi, t)
    # At the normal view the tangent is the surface's own (the table's anisotropy is 0 there).
    assert evaluate(doc, f"{p}_T", _env(0.0)) == pytest.approx([1.0, 0.0, 0.0], abs=1e-12)


def test_the_batch_writes_the_look_and_refuses_without_materialx(modules, tmp_path, capsys, monkeypatch):
    batch, _ = modules
    out = tmp_path / "look"
    if batch.bundled("MaterialX"):
        assert batch.main(["export", "preset:gold-metallic", "preset:nonexistent", "--materialx-look", str(out)]) == 1
        assert sorted(os.listdir(out)) == ["gold-metallic.look.mtlx", "gold-metallic_table.exr"]
        line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("flakelab export: preset:gold-metallic → "))
        assert str(out / "gold-metallic.look.mtlx") in line and str(out / "gold-metallic_table.exr") in line, line
        # The refusal, as a Blender without MaterialX gives it (the real one below, in 4.2).
        monkeypatch.setattr(batch, "bundled", lambda module: module != "MaterialX")
    out2 = tmp_path / "refused"
    assert batch.main(["export", "preset:gold-metallic", "--materialx-look", str(out2), "--exr", str(tmp_path / "exr")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "export --materialx-look: this Blender" in err[0] and "does not bundle the MaterialX" in err[0], err
    assert not out2.exists() and not (tmp_path / "exr").exists()


def _usd_referencing(look, path):
    """A USD stage whose /Looks references the look's materials (USD's usdMtlx file format
    plugin reads the .mtlx as a layer), the way a USD pipeline carries a MaterialX file."""
    from pxr import Usd

    stage = Usd.Stage.CreateNew(path)
    stage.DefinePrim("/Looks").GetReferences().AddReference(os.path.relpath(look, os.path.dirname(path)), "/MaterialX/Materials")
    stage.GetRootLayer().Save()
    return stage


def test_what_blenders_usd_import_makes_of_the_look(modules, looks, patch_scene, tmp_path):
    """Blender imports a USD material's UsdPreviewSurface only: the look's MaterialX network (the
    `mtlx` render context) comes in as a material of the right name with no node of it — 4.5: no
    node tree; 5.0, 5.3: an empty one — so nothing of the paint survives; measured here as
    rendered against the model."""
    batch, mtlx_look = modules
    if looks is None:
        return _refused(mtlx_look)
    import bpy
    from conftest import render_reflectance

    scene, obj, mat, cam, sun, path = patch_scene
    look, _ = looks["gold-metallic"]
    stage = _usd_referencing(look, str(tmp_path / "look.usda"))
    from pxr import UsdShade

    usd_mat = UsdShade.Material(stage.GetPrimAtPath("/Looks/gold_metallic_material"))
    # What USD itself sees: the surface in the mtlx render context, none in the universal one.
    assert usd_mat and usd_mat.GetSurfaceOutput("mtlx").HasConnectedSource() and not usd_mat.GetSurfaceOutput().HasConnectedSource()
    before = set(bpy.data.materials)
    assert bpy.ops.wm.usd_import(filepath=str(tmp_path / "look.usda"), import_all_materials=True) == {"FINISHED"}
    (imported,) = set(bpy.data.materials) - before
    assert imported.name == "gold_metallic_material"
    assert imported.node_tree is None or len(imported.node_tree.nodes) == 0, [n.bl_idname for n in imported.node_tree.nodes]
    geo = flakelab._native.fidelity_geometries()
    obj.data.materials[0] = imported
    try:
        cycles = [render_reflectance(scene, cam, sun, path, wi, wo) for wi, wo in geo]
    finally:
        obj.data.materials[0] = mat
        bpy.data.materials.remove(imported)
    _, model = flakelab._native.material_eval(flakelab._native.preset("gold-metallic"), [g[0] for g in geo], [g[1] for g in geo])
    med, p95, mx = flakelab._native.delta_e_brdf_stats(cycles, model)
    print(f"\nBlender {bpy.app.version_string}: the look imported through USD renders {cycles[0]} at the first geometry; "
          f"ΔE00 against the model: median {med:.1f}, p95 {p95:.1f}, max {mx:.1f} over {len(geo)} geometries")
    # 4.5: Blender's default grey (no nodes: a diffuse 0.8); 5.0, 5.3: black (an empty tree).
    # A float32 render of a constant BRDF, 1 sample: 1e-6 relative (measured 0.25464791 = 0.8/π).
    grey = bpy.app.version < (5, 0, 0)
    for c in cycles:
        assert c == pytest.approx([0.8 / math.pi] * 3 if grey else [0.0] * 3, rel=1e-6, abs=1e-9), c
    # Nothing of the paint: measured median 27.7 (4.5), 56.4 (5.0, 5.3); the table material's is 1.16.
    assert med > 10, "the paint survived the import?"


def ggx(wi, wo, t, alpha_xy):
    """MaterialX's GGX microfacet lobe, Fresnel 1, as its specification defines it (single
    scattering): D G₂/(4 cos σ cos ϑ), anisotropic D in the frame (T, N × T, N), the
    height-correlated Smith G₂ = 1/(1 + Λ(wi) + Λ(wo)), Λ = (√(1 + (α_x²v_x² + α_y²v_y²)/v_z²) − 1)/2."""
    n = np.array([0.0, 0.0, 1.0])
    b = np.cross(n, t)
    ax, ay = max(alpha_xy[0], 1e-7), max(alpha_xy[1], 1e-7)
    local = lambda v: (np.dot(v, t), np.dot(v, b), np.dot(v, n))  # noqa: E731
    h = np.asarray(wi) + np.asarray(wo)
    hx, hy, hz = local(h / np.linalg.norm(h))
    d = 1.0 / (math.pi * ax * ay * ((hx / ax) ** 2 + (hy / ay) ** 2 + hz * hz) ** 2)
    lam = lambda v: (math.sqrt(1 + ((ax * local(v)[0]) ** 2 + (ay * local(v)[1]) ** 2) / local(v)[2] ** 2) - 1) / 2  # noqa: E731
    return d / (1 + lam(wi) + lam(wo)) / (4 * wi[2] * wo[2])


def test_the_look_as_materialx_defines_it_against_the_model(modules, looks):
    """What the document means, evaluated here (the graph walked, GGX as MaterialX defines it):
    the cost of GGX at the Beckmann α against the table material Cycles renders, per preset."""
    _, mtlx_look = modules
    if looks is None:
        return _refused(mtlx_look)
    geo = flakelab._native.fidelity_geometries()
    for preset, (path, _) in looks.items():
        mx, doc = _read(mtlx_look, path)
        p = mx.createValidName(preset)
        text = flakelab._native.preset(preset)
        w, h, px = flakelab._native.material_table(text)
        look, control = [], []
        for wi, wo in geo:
            env = _env(0.0, image=bilinear(px, w, h)) | {"viewdirection": -np.asarray(wo)}
            t = evaluate(doc, f"{p}_T", env)
            shade = evaluate(doc, f"{p}_table_shade", env) / math.pi
            lobes = [(evaluate(doc, f"{p}_table_{lobe}", env), evaluate(doc, f"{p}_{lobe}_roughness", env)) for lobe, *_ in mtlx_look.LOBES]
            look.append(list(shade + sum(c * ggx(wi, wo, t, a) for c, a in lobes)))
            # The control: the same walk with the core's Beckmann lobe. These geometries lie in the
            # plane of incidence, the view's plane, where Cycles' anisotropic Beckmann with the view
            # as the tangent is the isotropic lobe at α_x times α_x/α_y (D's normalisation; h and
            # both directions have no part across the plane).
            control.append(list(shade + sum(c * flakelab._native.beckmann([wi], [wo], a[0])[0] * a[0] / a[1] for c, a in lobes)))
        table, model = flakelab._native.material_eval(text, [g[0] for g in geo], [g[1] for g in geo])
        got, own = flakelab._native.delta_e_brdf_stats(look, model), flakelab._native.delta_e_brdf_stats(table, model)
        print(f"\n{preset}: the look (GGX at the Beckmann α) against the model: median {got[0]:.2f}, p95 {got[1]:.2f}, max {got[2]:.2f}; "
              f"the table material (Beckmann): median {own[0]:.2f}, p95 {own[1]:.2f}, max {own[2]:.2f}")
        if preset == "silver-metallic":  # the walk with Beckmann is the table material
            # (the walk reads the float32 table in float64 arithmetic; measured 1.7e-6 relative)
            assert flakelab._native.delta_e_brdf_stats(control, model) == pytest.approx(own, rel=1e-5)
        # The measured cost of GGX (this MaterialX's only microfacet lobe), 4.5 / 5.0 alike (pure
        # Python on the core's table): held to 5 %.
        assert got[:2] == pytest.approx(GGX_LOOK[preset], rel=0.05), (preset, got)
