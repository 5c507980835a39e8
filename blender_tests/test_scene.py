"""The default scene: built by script, rendered in Cycles with three presets; each image
is checked for being neither blank nor uniform and written to out/blender_tests/ (README)."""

import os

import bpy
import flakelab
import pytest

from conftest import ROOT

OUT = os.path.join(ROOT, "out", "blender_tests")
SHOWN = ("silver-metallic", "red-metallic", "white-pearl")


@pytest.fixture(scope="module")
def scene():
    from bl_ext.flakelab_src.flakelab import scene as default_scene

    bpy.ops.wm.read_homefile(use_empty=True)
    mat = bpy.data.materials.new("Paint")
    built = default_scene.build(bpy.context.scene, mat)
    default_scene.configure_render(bpy.context.scene, 160, 120, 16)
    return built, mat


def test_default_scene_has_its_parts(scene):
    built, mat = scene
    assert set(built["cameras"]) == {"front", "side", "three_quarter", "close_up"}
    assert len(built["lights"]) == 3 and bpy.context.scene.camera == built["cameras"]["three_quarter"]
    assert all(o.data.materials[0] == mat for o in built["paint"])
    # The body: a cube with 10 cuts per edge (6 faces of 11 × 11); the sphere: 64 × 32 segments.
    assert sorted(len(o.data.polygons) for o in built["paint"]) == [6 * 11 * 11, 64 * 32]


@pytest.mark.parametrize("name", SHOWN)
def test_default_scene_renders_each_preset(scene, name):
    from bl_ext.flakelab_src.flakelab import paint as paint_ops

    built, mat = scene
    paint_ops.set_paint_text(mat, flakelab._native.preset(name), source=f"preset:{name}")
    os.makedirs(OUT, exist_ok=True)
    path = os.path.join(OUT, f"default_scene_{name}.png")
    bpy.context.scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(path, check_existing=False)
    px = list(img.pixels[:])
    bpy.data.images.remove(img)
    lum = [0.2126 * px[i] + 0.7152 * px[i + 1] + 0.0722 * px[i + 2] for i in range(0, len(px), 4)]
    mean = sum(lum) / len(lum)
    var = sum((v - mean) ** 2 for v in lum) / len(lum)
    print(f"\n{path}: mean {mean:.3f}, std {var ** 0.5:.3f}")
    # A sanity bound, not a value (measured mean 0.33–0.37, std 0.15–0.17 in 4.5; was 0.02–0.95
    # and > 0.03).
    assert 0.2 < mean < 0.6, "blank or blown-out image"
    assert var ** 0.5 > 0.1, "a uniform image"
