"""The add-on in real Blender: registration, import + fit, save/reload, bad input."""

import json
import os

import bpy
import flakelab
import pytest
from conftest import disable, enable

REF = dict(name="ref", a_eff=(0.30, 0.08, 0.05), r_eff=(0.20, 0.12, 0.05), spread_deg=6.0, eta=1.5, w=0.05)


@pytest.fixture(scope="module")
def measurement(tmp_path_factory):
    path = tmp_path_factory.mktemp("meas") / "sample.csv"
    flakelab.write_paper_grid(flakelab.paint_from_effective(**REF), path, noise=0.01, seed=3)
    return str(path)


def fit(obj, mat, path):
    with bpy.context.temp_override(object=obj, active_object=obj, material=mat):
        return bpy.ops.flakelab.fit_measurement(filepath=path)


def test_register_unregister_twice():
    for _ in range(2):
        disable()
        assert not hasattr(bpy.types.Material, "flakelab")
        assert not hasattr(bpy.types, "FLAKELAB_PT_paint")
        enable()
        assert hasattr(bpy.types.Material, "flakelab")
        assert hasattr(bpy.types, "FLAKELAB_PT_paint") and hasattr(bpy.types, "FLAKELAB_OT_fit_measurement")


def test_import_and_fit(material, measurement):
    obj, mat = material
    assert fit(obj, mat, measurement) == {"FINISHED"}
    paint = json.loads(mat.flakelab.paint_json)
    assert paint["format"] == "flakelab.paint/2"
    assert paint["effective"]["eta"] == pytest.approx(1.5, abs=0.01)
    assert mat.flakelab.source == measurement and mat.flakelab.last_error == ""


def test_save_reload_finds_the_same_paint(material, measurement, tmp_path):
    obj, mat = material
    fit(obj, mat, measurement)
    before = mat.flakelab.paint_json
    # A second paint material without a paint: each material keeps its own state.
    bpy.data.materials.new("Other").use_fake_user = True
    blend = str(tmp_path / "paint.blend")
    bpy.ops.wm.save_as_mainfile(filepath=blend)
    bpy.ops.wm.read_homefile(use_empty=True)
    assert "Paint" not in bpy.data.materials
    bpy.ops.wm.open_mainfile(filepath=blend)
    assert bpy.data.materials["Paint"].flakelab.paint_json == before
    assert bpy.data.materials["Other"].flakelab.paint_json == ""


def test_bad_file_reports_and_keeps_the_paint(material, measurement, tmp_path):
    obj, mat = material
    fit(obj, mat, measurement)
    before = mat.flakelab.paint_json
    bad = tmp_path / "bad.csv"
    bad.write_text("sigma_deg,theta_deg,phi_deg,r,g,b\n30,0,0,1,nan,3\n")
    with pytest.raises(RuntimeError, match="bad.csv:2"):
        fit(obj, mat, str(bad))
    assert mat.flakelab.paint_json == before
    assert "bad.csv:2" in mat.flakelab.last_error and os.path.exists(bad)


def test_built_zip_installs_and_enables(tmp_path):
    """The zip made by addon/build.py passes Blender's validator, installs with its wheel, and enables."""
    import subprocess
    import sys

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = tmp_path / "dist"
    wheels = sorted(p for p in os.listdir(os.path.join(root, "dist")) if p.startswith("flakelab-") and p.endswith(".whl"))
    assert len(wheels) == 1, wheels
    b = subprocess.run([sys.executable, os.path.join(root, "addon", "build.py"), "--wheel", os.path.join(root, "dist", wheels[0]), "--out", str(out)],
                       capture_output=True, text=True)
    assert b.returncode == 0, b.stdout + b.stderr
    zips = [p for p in os.listdir(out) if p.endswith(".zip")]
    r = subprocess.run([sys.executable, os.path.join(root, "blender_tests", "install_zip.py"), str(out / zips[0])],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    report = json.loads(r.stdout.strip().splitlines()[-1])
    assert report == {"result": ["FINISHED"], "enabled": True, "operator": True, "native_installed_by_blender": True}, report
