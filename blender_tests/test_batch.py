"""The batch command line through the bpy module: the registered `flakelab` command's
subcommands on fixtures, a bad file among good ones, identical re-runs, the asset library
appending into a fresh file, MaterialX validation, the USD stage."""

import glob
import json
import re
import os
from pathlib import Path

import bpy
import flakelab
import pytest
from conftest import closure_groups, tree_nodes

REF = dict(name="ref", a_eff=(0.30, 0.08, 0.05), r_eff=(0.20, 0.12, 0.05), spread_deg=6.0, eta=1.5, w=0.05)


@pytest.fixture(scope="module")
def batch():
    from bl_ext.flakelab_src.flakelab import batch

    return batch


@pytest.fixture(scope="module")
def measurements(tmp_path_factory):
    d = tmp_path_factory.mktemp("meas")
    good = []
    for k, spread in enumerate((5.0, 9.0)):
        p = d / f"good{k}.csv"
        flakelab.write_paper_grid(flakelab.paint_from_effective(**{**REF, "spread_deg": spread}), p, seed=k)
        good.append(str(p))
    bad = d / "bad.csv"
    bad.write_text("sigma_deg,theta_deg,phi_deg,r,g,b\n0,0,0,abc,1,1\n")
    return good, str(bad)


def test_the_command_is_registered(batch):
    # bpy.utils.register_cli_command gave `blender --command flakelab`; the handler is batch.main.
    assert batch.main(["frobnicate"]) == 2
    assert batch.main(["fit", "x.csv"]) == 2  # no -o


def test_fit_skips_a_bad_file_and_reruns_identically(batch, measurements, tmp_path, capsys):
    good, bad = measurements
    out = tmp_path / "paints"
    assert batch.main(["fit", good[0], bad, good[1], "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"{bad}:2" in err and "not a number" in err
    files = sorted(glob.glob(str(out / "*.json")))
    assert [os.path.basename(f) for f in files] == ["good0.json", "good1.json"]
    first = [Path(f).read_bytes() for f in files]
    assert batch.main(["fit", good[0], good[1], "-o", str(out)]) == 0
    assert [Path(f).read_bytes() for f in files] == first, "a re-run must give identical paint files"


def test_render_views_and_contact_sheet(batch, tmp_path, capfd, monkeypatch):
    out = tmp_path / "renders"
    monkeypatch.delenv("FLAKELAB_VERBOSE", raising=False)
    assert batch.main(["render", "preset:blue-metallic", "--views", "front,three_quarter", "--size", "64x48", "--samples", "4", "-o", str(out)]) == 0
    # A line per view a person can read; Cycles' own log (a line per stage and sample) only with --verbose.
    printed = capfd.readouterr().out.splitlines()
    assert not [line for line in printed if "Fra:" in line or "Saved:" in line], printed
    assert [line for line in printed if line.startswith("  blue-metallic: front ")] == [
        line for line in printed if ", three_quarter " in line and line.endswith(" at 64×48, 4 samples")] and len(printed) == 3, printed
    assert batch.main(["--verbose", "render", "preset:blue-metallic", "--views", "front", "--size", "64x48", "--samples", "1", "-o", str(out)]) == 0
    assert "Saved:" in capfd.readouterr().out  # the renderer's own line (Blender 4 and 5 alike)
    d = out / "blue-metallic"
    assert sorted(os.listdir(d)) == ["contact_sheet.png", "front.png", "three_quarter.png"]
    img = bpy.data.images.load(str(d / "contact_sheet.png"), check_existing=False)
    assert tuple(img.size) == (128, 48)
    bpy.data.images.remove(img)
    assert batch.main(["render", "preset:blue-metallic", "--views", "roof", "-o", str(out)]) == 2
    assert batch.main(["render", "preset:blue-metallic", "--size", "big", "-o", str(out)]) == 2


def test_export_library_materialx_usd(batch, tmp_path, capsys):
    lib = tmp_path / "lib" / "paints.blend"
    mtlx, usd, exr = tmp_path / "mtlx", tmp_path / "usd", tmp_path / "exr"
    paints = ["preset:gold-metallic", "preset:nonexistent", "preset:white-pearl"]
    formats = ["--materialx", str(mtlx), "--usd", str(usd)]
    if not (batch.bundled("MaterialX") and batch.bundled("pxr")):
        # The bpy 4.2 module bundles neither: refused up front, one line, nothing written.
        assert batch.main(["export", *paints, "--library", str(lib), *formats, "--exr", str(exr)]) == 2
        assert "does not bundle" in capsys.readouterr().err and not os.path.exists(tmp_path / "lib")
        formats = []
    rc = batch.main(["export", *paints, "--library", str(lib), *formats, "--exr", str(exr)])
    assert rc == 1  # the unknown preset is reported and skipped
    cats = (lib.parent / "blender_assets.cats.txt").read_text().splitlines()
    assert f"{batch.CATALOG_ID}:Flakelab/Paints:Flakelab-Paints" in cats
    assert f"{batch.PLAIN_CATALOG_ID}:Flakelab/Paints/Principled:Flakelab-Paints-Principled" in cats
    # The library appends into a fresh file with the materials intact: each paint's Flakelab
    # material and its plain Principled BSDF copy.
    bpy.ops.wm.read_homefile(use_empty=True)
    with bpy.data.libraries.load(str(lib), assets_only=True) as (src, dst):
        assert sorted(src.materials) == ["Flakelab Principled gold-metallic", "Flakelab Principled white-pearl",
                                         "Flakelab gold-metallic", "Flakelab white-pearl"]
        dst.materials = list(src.materials)
    for m in dst.materials:
        # A rendered preview of the asset size (64 px), not Blender's blank one (measured max 1.0).
        assert tuple(m.preview.image_size) == (64, 64) and max(m.preview.image_pixels_float[:]) > 0.05, "a rendered preview"
        if m.name.startswith("Flakelab Principled "):
            # The plain node tree: one Principled BSDF holding the fitted OpenPBR parameters (1e-6:
            # float32 sockets round values of 0–1.6 by 1e-7 at most), no table, no group.
            assert m.asset_data is not None and m.asset_data.catalog_id == batch.PLAIN_CATALOG_ID
            want = flakelab.openpbr_parameters(flakelab._native.preset(m.name.split()[2]))
            (bsdf,) = [n for n in m.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled"]
            assert {n.bl_idname for n in m.node_tree.nodes} == {"ShaderNodeBsdfPrincipled", "ShaderNodeOutputMaterial"}
            got = {s.name: s.default_value for s in bsdf.inputs if hasattr(s, "default_value")}
            assert list(got["Base Color"])[:3] == pytest.approx(want["base_color"], abs=1e-6)
            assert (got["Metallic"], got["Roughness"], got["Coat IOR"], got["Coat Roughness"]) == pytest.approx(
                (want["base_metalness"], want["specular_roughness"], want["coat_ior"], want["coat_roughness"]), abs=1e-6)
            assert list(got["Coat Tint"])[:3] == pytest.approx(want["coat_color"], abs=1e-6)
            assert "median" in m.asset_data.description
            continue
        assert m.asset_data is not None and m.asset_data.catalog_id == batch.CATALOG_ID
        assert json.loads(m.flakelab.paint_json)["name"] in m.name
        tex = next(n for n in tree_nodes(m) if n.bl_idname == "ShaderNodeTexImage")
        assert tex.image is not None and tex.image.packed_file is not None
        # The packed table is the paint's own (float32 both: measured equal).
        assert list(tex.image.pixels[:]) == pytest.approx(flakelab._native.material_table(m.flakelab.paint_json)[2], rel=1e-7)
        assert len(closure_groups(m)) == 2
    if formats:  # the bundled MaterialX and USD read back what the export wrote
        batch._site_python()
        import MaterialX as mx
        from pxr import Usd, UsdShade

        # Each file states its export's error against the model, as the batch printed it.
        printed = capsys.readouterr().out
        errors, usd_errors = {}, {}
        for f in sorted(mtlx.glob("*.mtlx")):
            doc = mx.createDocument()
            mx.readFromXmlFile(doc, str(f))
            ok, msg = doc.validate()
            assert ok, msg
            assert doc.getNodes()[0].getCategory() == "open_pbr_surface"
            m = doc.getMaterialNodes()[0]
            errors[f.stem] = tuple(float(m.getAttribute(f"flakelab_error_de00_{k}")) for k in ("median", "p95", "max"))
            line = next(line for line in printed.splitlines() if line.startswith(f"flakelab export: preset:{f.stem} → "))
            said = re.search(r"; the MaterialX file's ΔE00 against the model: median ([0-9.]+), p95 ([0-9.]+), max ([0-9.]+); "
                             r"the USD file's ΔE00 against the model: median ([0-9.]+), p95 ([0-9.]+), max ([0-9.]+)  \(", line)
            assert said, line
            # 5.01e-3: the line's 2 decimals against the attribute's 3.
            assert [float(v) for v in said.groups()[:3]] == pytest.approx(errors[f.stem], abs=5.01e-3), (line, errors[f.stem])
            usd_errors[f.stem] = [float(v) for v in said.groups()[3:]]
        # The figures the README states for the presets (the fitted parameters, measured in 4.5;
        # 6 %: 4.5 and 5.0 render them alike, 5.3 within 2 %).
        assert errors["white-pearl"][:2] == pytest.approx((4.10, 13.44), rel=0.06), errors
        assert errors["gold-metallic"][:2] == pytest.approx((3.27, 12.57), rel=0.06), errors
        # Every parameter the file writes, as the core's fit gives it: MaterialX writes 6
        # significant digits (5e-6 relative; measured 2.7e-6).
        for stem in ("gold-metallic", "white-pearl"):
            text = flakelab._native.preset(stem)
            want = flakelab.openpbr_parameters(text)
            written = materialx_inputs(mtlx / f"{stem}.mtlx")
            assert set(written) == set(want), (sorted(written), sorted(want))
            for key, v in want.items():
                assert written[key] == pytest.approx(v if isinstance(v, list) else [v], rel=5e-6, abs=1e-12), (stem, key)
            # What the binder fixes: a coat of IOR η and weight 1, no base specular (the fit
            # leaves the coat's colour free: its absorption darkens grazing views).
            assert want["coat_ior"] == json.loads(text)["effective"]["eta"] and want["coat_weight"] == 1.0 and want["specular_weight"] == 0.0
        stages = sorted(usd.glob("*.usda"))
        assert len(stages) == 2
        for f in stages:
            stage = Usd.Stage.Open(str(f))
            mats = [p for p in stage.Traverse() if p.IsA(UsdShade.Material)]
            data = stage.GetRootLayer().customLayerData
            assert len(mats) == 1 and data["flakelab:version"] == flakelab.__version__ and data["flakelab:paint"] == f.stem
            # The USD file's own error, as printed (2 decimals there, doubles here).
            assert [data[f"flakelab:error_de00_{k}"] for k in ("median", "p95", "max")] == pytest.approx(usd_errors[f.stem], abs=5.01e-3), usd_errors
            # UsdPreviewSurface's inputs, the core's USD fit (float32: 1e-7 relative; measured 5.6e-8).
            want = flakelab.standard_parameters(flakelab._native.preset(f.stem))["usd_preview_surface"]["parameters"]
            shader = UsdShade.Shader(next(p for p in stage.Traverse() if p.GetName() == "PreviewSurface"))
            got = {i.GetBaseName(): i.Get() for i in shader.GetInputs()}
            assert set(got) == {"diffuseColor", "metallic", "roughness", "clearcoat", "clearcoatRoughness", "ior"}, sorted(got)
            expect = {"diffuseColor": want["base_color"], "metallic": want["base_metalness"], "roughness": want["specular_roughness"],
                      "clearcoat": want["coat_weight"], "clearcoatRoughness": want["coat_roughness"], "ior": want["specular_ior"]}
            for key, v in expect.items():
                g = list(got[key]) if isinstance(v, list) else got[key]
                assert g == pytest.approx(v, rel=1e-7), (f.stem, key, g, v)
            # UsdPreviewSurface's clear coat is IOR 1.5 and white; the fit holds them so.
            assert want["coat_ior"] == 1.5 and want["coat_color"] == [1.0, 1.0, 1.0]
    # The fitted tables carry their provenance in the EXR header, and the pixels the material uses.
    tables = sorted(exr.glob("*_table.exr"))
    assert [t.name for t in tables] == ["gold-metallic_table.exr", "white-pearl_table.exr"]
    attrs, px = flakelab._native.read_material_exr(str(tables[0]))
    attrs = dict(attrs)
    paint = flakelab._native.preset("gold-metallic")
    assert attrs["flakelab:format"] == "flakelab.material_table/2" and attrs["flakelab:paint"] == "gold-metallic"
    assert attrs["flakelab:flakelab_version"] == flakelab.__version__ and len(attrs["flakelab:paint_sha256"]) == 64
    assert "MERL" in attrs["flakelab:source"]
    assert px == pytest.approx(flakelab._native.material_table(paint)[2], rel=1e-7)  # float32 both (measured: equal)
    # OpenImageIO (Blender's, where it bundles one for Python) reads the same header.
    if not batch.bundled("OpenImageIO"):
        return
    import OpenImageIO as oiio

    spec = oiio.ImageInput.open(str(tables[0])).spec()
    assert spec.getattribute("flakelab:paint") == "gold-metallic"


def materialx_inputs(path):
    """The open_pbr_surface node's inputs of a .mtlx file, read as XML (not by MaterialX): name →
    the list of numbers its value holds."""
    import xml.etree.ElementTree as ET

    (node,) = ET.parse(path).getroot().iter("open_pbr_surface")
    return {i.get("name"): [float(x) for x in i.get("value").split(",")] for i in node.iter("input")}


def test_render_views_operator_with_a_collection_of_cameras(material, tmp_path):
    """The panel's operator on the user's own cameras (a collection), with progress."""
    obj, mat = material
    with bpy.context.temp_override(object=obj, active_object=obj, material=mat):
        bpy.ops.flakelab.load_preset(preset="white-pearl")
    coll = bpy.data.collections.new("Shots")
    bpy.context.scene.collection.children.link(coll)
    for name, loc in (("A", (0, -3, 1)), ("B", (3, 0, 1))):
        cam = bpy.data.objects.new(name, bpy.data.cameras.new(name))
        cam.location = loc
        coll.objects.link(cam)
    with bpy.context.temp_override(object=obj, active_object=obj, material=mat):
        r = bpy.ops.flakelab.render_views("EXEC_DEFAULT", directory=str(tmp_path), collection="Shots", size="32x24", samples=2)
    assert r == {"FINISHED"}
    assert sorted(os.listdir(tmp_path)) == ["A.png", "B.png", "contact_sheet.png"]
    # A missing collection is reported (bpy.ops raises the operator's error report).
    with bpy.context.temp_override(object=obj, active_object=obj, material=mat), pytest.raises(RuntimeError, match="no collection named 'Nope'"):
        bpy.ops.flakelab.render_views("EXEC_DEFAULT", directory=str(tmp_path), collection="Nope")


def test_a_contact_sheet_shows_8_and_16_bit_views_alike(batch, tmp_path):
    """Blender loads a 16-bit PNG as linear floats: the sheet sRGB-encodes them, so a view kept at
    16 bits (as a pass once left the output) is not darker in the sheet (it was: 0.41 → 0.14)."""
    paths = []
    scene = bpy.context.scene
    scene.view_settings.view_transform = "Standard"  # save_render applies it (the views are rendered so)
    for depth in ("8", "16"):
        img = bpy.data.images.new(f"view{depth}", 4, 2, alpha=False)
        img.pixels.foreach_set([0.42, 0.26, 0.23, 1.0] * 8)
        scene.render.image_settings.file_format = "PNG"
        scene.render.image_settings.color_depth = depth
        p = str(tmp_path / f"view{depth}.png")
        img.save_render(p, scene=scene)
        bpy.data.images.remove(img)
        paths.append(p)
    sheet = bpy.data.images.load(batch.contact_sheet(paths, str(tmp_path / "sheet.png")), check_existing=False)
    px = list(sheet.pixels[:])
    bpy.data.images.remove(sheet)
    left, right = px[0:3], px[16:19]  # the first pixel of each view (bottom row)
    # 8-bit quantisation and the sRGB round trip: within 2/255 (measured 1.4e-3; the first was
    # 0.02, now 2/255 too).
    assert left == pytest.approx([0.42, 0.26, 0.23], abs=2 / 255) and right == pytest.approx(left, abs=2 / 255), (left, right)
