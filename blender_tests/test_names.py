"""Hostile names through every front end of the add-on: paints named `..`, `/etc/x`, `C:\\x`,
`con`, 300 characters, with a NUL or a newline, an emoji, two alike; measurement files with such
stems; cameras with such names. Every output lands inside the folder given (the folder above it
is walked before and after), every paint gets its own output, and the job says which got which.
Renders are tiny (32×24, 1 sample, one view)."""

import os

import bpy
import flakelab
import pytest

REF = dict(a_eff=(0.30, 0.08, 0.05), r_eff=(0.20, 0.12, 0.05), spread_deg=6.0, eta=1.5, w=0.05)
NAMES = ["..", "/etc/x", "C:\\x", "con", "x" * 300, "a\0b", "a\nb", "🎨", "gold", "Gold", "gold"]


@pytest.fixture(scope="module")
def batch():
    from bl_ext.flakelab_src.flakelab import batch

    return batch


def _tree(root):
    """Every file and folder under root (relative paths)."""
    out = set()
    for d, dirs, files in os.walk(root):
        for n in dirs + files:
            out.add(os.path.relpath(os.path.join(d, n), root))
    return out


@pytest.fixture
def paints(tmp_path):
    d = tmp_path / "in"
    d.mkdir()
    paths = []
    for k, name in enumerate(NAMES):
        p = d / f"p{k}.json"
        flakelab.write_paint(flakelab.paint_from_effective(name=name, **REF), p)
        paths.append(str(p))
    return paths


def _check(tmp_path, before, out, per_paint, capsys):
    """Nothing new outside `out`; one output per paint, all distinct; the renames said."""
    after = _tree(tmp_path)
    rel = os.path.relpath(out, tmp_path)
    outside = {p for p in after - before if p != rel and not p.startswith(rel + os.sep)}
    assert not outside, f"written outside the output folder: {sorted(outside)}"
    assert not os.path.exists("/etc/x.json") and not os.path.exists("/etc/x")
    got = sorted(per_paint(out))
    assert len(got) == len(NAMES) == len(set(n.casefold() for n in got)), got
    for n in got:
        assert n not in (".", "..") and "/" not in n and "\\" not in n and "\0" not in n and "\n" not in n
        assert len(n.encode("utf-8")) <= 100
    printed = capsys.readouterr().out
    assert "is taken by an earlier input of this batch" in printed and "gold-3" in printed
    assert "'..' → 'paint'" in printed
    return got


def test_fit_names_from_the_measurement_files_stem(batch, tmp_path, capsys):
    stems = [". .", "con", "x" * 240, "a\nb", "🎨", "C:\\x", "...", "gold", "Gold"]
    meas = []
    for k, stem in enumerate(stems):
        p = tmp_path / "meas" / f"{stem}.csv"
        p.parent.mkdir(exist_ok=True)
        flakelab.write_paper_grid(flakelab.paint_from_effective(name="m", **REF), p, seed=k)
        meas.append(str(p))
    for sub in ("a", "b"):  # two files named alike in two folders
        p = tmp_path / "meas" / sub / "gold.csv"
        p.parent.mkdir()
        flakelab.write_paper_grid(flakelab.paint_from_effective(name="m", **REF), p, seed=1)
        meas.append(str(p))
    out = tmp_path / "work" / "out"
    before = _tree(tmp_path)
    assert batch.main(["fit", *meas, "-o", str(out)]) == 0
    after = _tree(tmp_path)
    rel = os.path.join("work", "out")
    assert {p for p in after - before if not p.startswith(rel)} == {"work"}
    files = sorted(os.listdir(out))
    jsons = [f[: -len(".json")] for f in files if f.endswith(".json")]
    assert len(jsons) == len(meas) and len(files) == 2 * len(meas)  # a paint and a polar plot each
    assert {"con_", "a_b", "🎨", "C_x", "measurement", "gold", "Gold-2", "gold-3", "gold-4"} <= set(jsons), jsons
    printed = capsys.readouterr().out
    assert "gold-4" in printed and "is taken by an earlier input" in printed


def test_render_keeps_hostile_names_inside_the_folder(batch, paints, tmp_path, capsys):
    out = tmp_path / "work" / "out"
    out.mkdir(parents=True)
    before = _tree(tmp_path)
    rc = batch.main(["render", *paints, "--views", "front", "--size", "32x24", "--samples", "1", "-o", str(out)])
    assert rc == 0
    got = _check(tmp_path, before, out, os.listdir, capsys)
    for d in got:
        assert sorted(os.listdir(out / d)) == ["contact_sheet.png", "front.png"]
    assert {"paint", "etc_x", "C_x", "con_", "a_b", "🎨", "gold", "Gold-2", "gold-3"} <= set(got)


def test_preview_keeps_hostile_names_inside_the_folder(batch, paints, tmp_path, capsys):
    out = tmp_path / "work" / "out"
    out.mkdir(parents=True)
    flakelab.write_paint(flakelab.paint_from_effective(name="gbuffers", **REF), tmp_path / "in" / "g.json")
    before = _tree(tmp_path)
    rc = batch.main(["preview", *paints, str(tmp_path / "in" / "g.json"), "--views", "front", "--size", "32x24", "-o", str(out)])
    assert rc == 0
    got = sorted(os.listdir(out))
    assert "gbuffers" in got and "gbuffers-2" in got  # a paint named gbuffers is not the G-buffer folder
    assert sorted(os.listdir(out / "gbuffers")) == ["front.exr"]
    _check(tmp_path, before, out, lambda o: [d for d in os.listdir(o) if d not in ("gbuffers", "gbuffers-2")], capsys)
    for d in got:
        if d != "gbuffers":
            assert sorted(os.listdir(out / d)) == ["contact_sheet.png", "front.png"]


def test_export_keeps_hostile_names_inside_the_folders(batch, paints, tmp_path, capsys):
    work = tmp_path / "work"
    mtlx, usd, exr, lib = work / "out" / "mtlx", work / "out" / "usd", work / "out" / "exr", work / "out" / "lib" / "paints.blend"
    (work / "out").mkdir(parents=True)
    before = _tree(tmp_path)
    tmp_before = set(os.listdir(bpy.app.tempdir)) if bpy.app.tempdir else None
    # MaterialX and USD where this Blender bundles them (the bpy 4.2 module bundles neither).
    formats = ["--materialx", str(mtlx), "--usd", str(usd)] if batch.bundled("MaterialX") and batch.bundled("pxr") else []
    rc = batch.main(["export", *paints, *formats, "--exr", str(exr), "--library", str(lib)])
    assert rc == 0
    got = _check(tmp_path, before, work / "out", lambda o: [f[: -len("_table.exr")] for f in os.listdir(exr)], capsys)
    if formats:
        assert sorted(f[: -len(".usda")] for f in os.listdir(usd)) == got
        assert sorted(f[: -len(".mtlx")] for f in os.listdir(mtlx)) == got
    if tmp_before is not None:  # the material previews' temporary files stay in Blender's temp folder
        assert all(f.startswith("flakelab_preview_Flakelab") and f.endswith(".png") for f in set(os.listdir(bpy.app.tempdir)) - tmp_before)
    # Every paint is a material of its own in the library, and a plain Principled BSDF of its own.
    bpy.ops.wm.read_homefile(use_empty=True)
    with bpy.data.libraries.load(str(lib), assets_only=True) as (src, dst):
        plain = [m for m in src.materials if m.startswith("Flakelab Principled ")]
        assert len(src.materials) == 2 * len(NAMES) and len(plain) == len(NAMES), sorted(src.materials)


def test_render_operator_names_files_from_camera_names(material, tmp_path):
    obj, mat = material
    with bpy.context.temp_override(object=obj, active_object=obj, material=mat):
        bpy.ops.flakelab.load_preset(preset="white-pearl")
    coll = bpy.data.collections.new("Shots")
    bpy.context.scene.collection.children.link(coll)
    cams = ["..", "../../up", "con", "contact_sheet", "A", "a", "🎨", "x\ny"]
    for k, name in enumerate(cams):
        cam = bpy.data.objects.new(name, bpy.data.cameras.new(name))
        cam.location = (0, -3 - k, 1)
        coll.objects.link(cam)
    out = tmp_path / "work" / "out"
    out.mkdir(parents=True)
    before = _tree(tmp_path)
    with bpy.context.temp_override(object=obj, active_object=obj, material=mat):
        r = bpy.ops.flakelab.render_views("EXEC_DEFAULT", directory=str(out), collection="Shots", size="32x24", samples=1)
    assert r == {"FINISHED"}
    rel = os.path.join("work", "out")
    assert all(p.startswith(rel) for p in _tree(tmp_path) - before)
    files = sorted(os.listdir(out))
    assert len(files) == len(cams) + 1 and "contact_sheet.png" in files
    assert {"view.png", "up.png", "con_.png", "contact_sheet-2.png", "🎨.png", "x_y.png"} <= set(files), files
    assert {"A.png", "a-2.png"} <= set(files) or {"a.png", "A-2.png"} <= set(files), files


def test_preview_cache_files_from_camera_names(tmp_path, monkeypatch):
    from bl_ext.flakelab_src.flakelab import preview

    cache = tmp_path / "cache"
    monkeypatch.setattr(preview, "cache_dir", lambda: str(cache))
    views = ["front", "..", "../../up", "con", "a.b", "a_b", "a/b", "🎨", "x\ny"]
    paths = [preview.cache_path(v) for v in views]
    assert preview.cache_path("front") == str(cache / "front.exr")
    assert len(set(paths)) == len(views)
    for p in paths:
        assert os.path.dirname(p) == str(cache) and os.path.basename(p) not in (".exr", "..exr")
