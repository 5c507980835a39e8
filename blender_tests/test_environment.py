"""Environments (README "Default scene"): Blender's bundled studio HDRIs by name or the user's own
file, strength and rotation, in the scene, the batch command and the exact preview's pass; bad
names and files refused with the scene untouched."""

import math
import os

import bpy
import numpy as np
import pytest


def _scene_module():
    from bl_ext.flakelab_src.flakelab import scene as default_scene

    return default_scene


def _spot_exr(path, w=64, h=32, at=(48, 20)):
    """An equirectangular image black but for one bright 2 × 2 spot at pixel `at` (x, y from the
    bottom row, Blender's pixel order), saved as an EXR."""
    img = bpy.data.images.new("flakelab_spot", w, h, float_buffer=True, alpha=False)
    px = np.zeros((h, w, 4), dtype=np.float32)
    px[..., 3] = 1.0
    x, y = at
    px[y:y + 2, x:x + 2, :3] = 50.0
    img.pixels.foreach_set(px.ravel())
    img.filepath_raw = path
    img.file_format = "OPEN_EXR"
    img.save()
    bpy.data.images.remove(img)
    return path


def test_a_bundled_environment_lights_the_scene_and_the_sky_comes_back():
    sc = _scene_module()
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    sc.build(scene, bpy.data.materials.new("Paint"))
    world = sc.set_environment(scene, "studio", strength=0.7, rotation_deg=30.0)
    tex = next(n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeTexEnvironment")
    assert os.path.basename(tex.image.filepath) == "studio.exr" and tex.image.size[0] == 2 * tex.image.size[1] > 0  # equirectangular
    bg = next(n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
    assert bg.inputs["Strength"].default_value == pytest.approx(0.7)  # approx's 1e-6: float32 sockets here and below (measured 2.8e-8)
    mapping = next(n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeMapping")
    assert mapping.inputs["Rotation"].default_value[2] == pytest.approx(math.radians(30.0))
    sc.set_environment(scene, sc.SKY)
    assert not any(n.bl_idname == "ShaderNodeTexEnvironment" for n in scene.world.node_tree.nodes)
    bg = next(n for n in scene.world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
    assert tuple(bg.inputs["Color"].default_value) == pytest.approx(sc.SKY_COLOR)


@pytest.mark.parametrize("bad,words", [("sunny", "not one of sky, studio"), ("/nowhere/env.exr", "no such file"), ("notes.txt", "nor an .exr")])
def test_a_bad_environment_is_refused_and_the_world_kept(bad, words, tmp_path):
    sc = _scene_module()
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    sc.build(scene, bpy.data.materials.new("Paint"))
    sc.set_environment(scene, "city")
    before = [n.bl_idname for n in scene.world.node_tree.nodes]
    with pytest.raises(ValueError, match=words):
        sc.set_environment(scene, bad)
    with pytest.raises(ValueError, match="strength"):
        sc.set_environment(scene, "studio", strength=float("nan"))
    assert [n.bl_idname for n in scene.world.node_tree.nodes] == before
    broken = tmp_path / "broken.exr"
    broken.write_bytes(b"not an image")
    with pytest.raises(ValueError, match="cannot read it"):
        sc.set_environment(scene, str(broken))
    assert [n.bl_idname for n in scene.world.node_tree.nodes] == before


def test_the_preview_pass_sees_the_rotated_environment_where_cycles_shows_it(tmp_path):
    """One bright spot in an otherwise black HDRI, turned by 90°: the brightest of the pass's
    environment lights points where a Cycles camera sees the spot (its image centre bright), and
    not where the unturned spot would be."""
    sc = _scene_module()
    from bl_ext.flakelab_src.flakelab import preview_pass
    from mathutils import Vector

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    path = _spot_exr(str(tmp_path / "spot.exr"))
    sc.set_environment(scene, path, strength=1.0, rotation_deg=0.0)
    plain = max(preview_pass._environment_lights(scene.world, 16)[0], key=lambda e: max(e["irradiance"]))["direction"]
    sc.set_environment(scene, path, strength=1.0, rotation_deg=90.0)
    turned = max(preview_pass._environment_lights(scene.world, 16)[0], key=lambda e: max(e["irradiance"]))["direction"]
    # Turned by −90° about z (the texture is looked up at R·d).
    want = (plain[1], -plain[0], plain[2])
    assert np.allclose(turned, want, atol=1e-6), (plain, turned)  # float32 directions (measured 4e-8; was 0.08)
    # Cycles: a narrow camera looking along each direction sees the spot only along `turned`.
    sc.configure_render(scene, 8, 8, 1)
    scene.cycles.use_denoising = False
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    cam.data.lens = 200.0
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.image_settings.file_format = "OPEN_EXR"
    seen = []
    for d in (turned, plain):
        cam.rotation_euler = Vector(d).to_track_quat("-Z", "Y").to_euler()
        scene.render.filepath = str(tmp_path / "look.exr")
        bpy.ops.render.render(write_still=True)
        img = bpy.data.images.load(scene.render.filepath, check_existing=False)
        seen.append(float(np.asarray(img.pixels[:]).reshape(8, 8, 4)[2:6, 2:6, :3].mean()))
        bpy.data.images.remove(img)
    assert seen[0] > 1.0 and seen[1] < 0.05, seen  # the spot's pixels are 50 (measured 4.1 and 0)


def test_the_batch_renders_under_an_environment_and_refuses_a_bad_one(tmp_path, capsys):
    from bl_ext.flakelab_src.flakelab import batch

    out = tmp_path / "views"
    args = ["render", "preset:silver-metallic", "--views", "three_quarter", "--size", "48x36", "--samples", "4", "-o", str(out)]
    assert batch.main(args + ["--environment", "studio", "--environment-rotation", "45"]) == 0
    assert os.path.isfile(out / "silver-metallic" / "three_quarter.png")
    capsys.readouterr()
    assert batch.main(args + ["--environment", "sunny"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "sunny" in err[0] and "studio" in err[0], err
    assert batch.main(args + ["--environment", "studio", "--environment-strength", "-1"]) == 2


def test_every_bundled_environment_gives_the_exact_preview_its_lights(tmp_path):
    """Seven of Blender's eight bundled HDRIs hold a few pixels just below zero (filtering and
    compression: down to −0.0022 in forest.exr), which the pass once refused, so the exact
    preview failed under the panel's default `studio`. Each now gives 16 lights of non-negative
    irradiance, and the batch previews a view under `studio`."""
    sc = _scene_module()
    from bl_ext.flakelab_src.flakelab import batch, preview_pass

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    negative = 0
    for name in sc.BUNDLED_ENVIRONMENTS:
        world = sc.set_environment(scene, name, strength=1.0)
        tex = next(n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeTexEnvironment")
        negative += int((np.asarray(tex.image.pixels[:]) < 0.0).any())
        lights, _ = preview_pass._environment_lights(world, 16)
        assert 0 < len(lights) <= 16 and all(min(e["irradiance"]) >= 0.0 for e in lights), name
    assert negative >= 1  # the case this guards (measured: 7 of the 8)
    out = tmp_path / "preview"
    args = ["preview", "preset:silver-metallic", "--views", "three_quarter", "--size", "48x36", "--environment", "studio", "-o", str(out)]
    assert batch.main(args) == 0
    assert os.path.isfile(out / "silver-metallic" / "three_quarter.png")


def test_the_panel_s_environment_is_set_by_its_operator_and_a_bad_file_changes_nothing(tmp_path):
    sc = _scene_module()
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    studio, _parts = sc.studio(bpy.data.materials.new("Paint"))  # the operator lights the studio
    env = scene.flakelab_environment
    env.environment, env.strength, env.rotation = "city", 0.5, -30.0
    assert bpy.ops.flakelab.set_environment() == {"FINISHED"}
    tex = next(n for n in studio.world.node_tree.nodes if n.bl_idname == "ShaderNodeTexEnvironment")
    assert os.path.basename(tex.image.filepath) == "city.exr"
    assert next(n for n in studio.world.node_tree.nodes if n.bl_idname == "ShaderNodeMapping").inputs["Rotation"].default_value[2] == pytest.approx(math.radians(-30.0))  # float32 socket (measured 2.8e-8)
    env.environment, env.file = "FILE", str(tmp_path / "missing.hdr")
    with pytest.raises(RuntimeError, match="no such file"):
        bpy.ops.flakelab.set_environment()
    tex = next(n for n in studio.world.node_tree.nodes if n.bl_idname == "ShaderNodeTexEnvironment")
    assert os.path.basename(tex.image.filepath) == "city.exr"


def test_automatic_strength_gives_the_upward_irradiance_and_the_studio_lights_follow(tmp_path):
    """A uniform HDRI of radiance L gives an upward surface πL per unit strength (the closed form
    of a uniform sky), so the automatic strength is AUTO_IRRADIANCE/(πL); the key, fill and rim
    lights are off under it, on again under the sky, and on under it when asked."""
    sc = _scene_module()
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    built = sc.build(scene, bpy.data.materials.new("Paint"))
    radiance = 0.4
    img = bpy.data.images.new("flakelab_uniform", 64, 32, float_buffer=True, alpha=False)
    px = np.full((32, 64, 4), radiance, dtype=np.float32)
    px[..., 3] = 1.0
    img.pixels.foreach_set(px.ravel())
    img.filepath_raw = str(tmp_path / "uniform.exr")
    img.file_format = "OPEN_EXR"
    img.save()
    bpy.data.images.remove(img)
    world = sc.set_environment(scene, str(tmp_path / "uniform.exr"), strength=None)
    bg = next(n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
    # The radiance Blender renders with is what the loaded image holds (its save may encode it).
    tex = next(n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeTexEnvironment")
    held = np.asarray(tex.image.pixels[:]).reshape(-1, 4)[:, :3]
    assert np.ptp(held) < 1e-6, "not uniform"  # measured 0
    radiance = float(held[0] @ np.array([0.2126, 0.7152, 0.0722]))
    want = sc.AUTO_IRRADIANCE / (math.pi * radiance)
    # 0.5 %: the core's quadrature of π·L over the image's 16 upper rows (measured 0.16 %; was 3 %).
    assert bg.inputs["Strength"].default_value == pytest.approx(want, rel=0.005)
    assert all(light.hide_render for light in built["lights"].values())
    sc.set_environment(scene, sc.SKY)
    assert not any(light.hide_render for light in built["lights"].values())
    sc.set_environment(scene, "studio", strength=None, studio_lights=True)
    assert not any(light.hide_render for light in built["lights"].values())
