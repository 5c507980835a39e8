"""The user's file is theirs: the predefined views come from the Flakelab Studio, a scene of its
own, and neither Render Predefined Views nor Add Flakelab Studio changes the user's scene, its
objects, its selection or its settings (every plain setting compared, README "The Blender
extension")."""

import os

import bpy
import pytest

from conftest import scene_settings


def addon(name):
    import importlib

    return importlib.import_module(f"bl_ext.flakelab_src.flakelab.{name}")


def _user_file():
    """Blender's startup file (the Cube, a light, a camera) with settings of the user's own: EEVEE,
    1920×1080, JPEG at 90 %, Filmic/AgX as the build has it, the Cube selected and active."""
    bpy.ops.wm.read_homefile(use_empty=False)
    scene = bpy.context.scene
    scene.render.engine = "BLENDER_EEVEE_NEXT" if bpy.app.version < (5, 0, 0) and bpy.app.version >= (4, 2, 0) else "BLENDER_EEVEE"
    scene.render.resolution_x, scene.render.resolution_y = 1920, 1080
    scene.render.image_settings.file_format = "JPEG"
    scene.render.image_settings.quality = 90
    scene.render.filepath = "//renders/shot_"
    scene.cycles.samples = 777
    cube = bpy.data.objects["Cube"]
    for o in scene.objects:
        o.select_set(o == cube)
    bpy.context.view_layer.objects.active = cube
    mat = bpy.data.materials.new("Paint")
    cube.data.materials.clear()
    cube.data.materials.append(mat)
    return scene, cube, mat


def _file_state(scene):
    """The user's scene as a user sees it: its settings, objects and their selection, the active
    object, the scenes of the file and the window's scene."""
    state = scene_settings(scene)
    state["objects"] = tuple(sorted((o.name, o.select_get(), o.hide_get(), tuple(o.location)) for o in scene.objects))
    state["active"] = bpy.context.view_layer.objects.active.name if bpy.context.view_layer.objects.active else None
    state["collections"] = tuple(sorted(c.name for c in scene.collection.children_recursive))
    state["context scene"] = bpy.context.scene.name
    state.pop("datablocks")  # the studio adds its own objects, meshes and world, and the sheet its image
    return state


def _with_paint(cube, mat, preset="blue-metallic"):
    with bpy.context.temp_override(object=cube, active_object=cube, material=mat):
        assert bpy.ops.flakelab.load_preset(preset=preset) == {"FINISHED"}


def test_render_predefined_views_renders_the_studio_and_leaves_the_user_s_scene_as_it_was(tmp_path):
    scene, cube, mat = _user_file()
    _with_paint(cube, mat)
    users = mat.users
    before = _file_state(scene)
    with bpy.context.temp_override(object=cube, active_object=cube, material=mat):
        r = bpy.ops.flakelab.render_views("EXEC_DEFAULT", directory=str(tmp_path), size="32x24", samples=1)
    assert r == {"FINISHED"}
    after = _file_state(scene)
    changed = {k: (before[k], after.get(k)) for k in before if before[k] != after.get(k)}
    assert not changed, f"the user's scene changed: {changed}"
    assert set(after) == set(before)
    # The views and the sheet are where asked, from the studio's four cameras.
    assert sorted(os.listdir(tmp_path)) == ["close_up.png", "contact_sheet.png", "front.png", "side.png", "three_quarter.png"]
    studio = bpy.data.scenes[addon("scene").STUDIO]
    parts = addon("scene").parts(studio)
    assert parts is not None and all(o.data.materials[0] == mat for o in parts["paint"])
    assert not any(o.get(addon("scene").PART) for o in scene.objects), "a studio object landed in the user's scene"
    # Lit by Blender's bundled studio HDRI by default (the panel's default), its lights off.
    tex = next(n for n in studio.world.node_tree.nodes if n.bl_idname == "ShaderNodeTexEnvironment")
    assert os.path.basename(tex.image.filepath) == "studio.exr" and all(o.hide_render for o in parts["lights"].values())
    # The paint's users: the Cube and the studio's two objects; a second press adds none.
    assert mat.users == users + 2
    with bpy.context.temp_override(object=cube, active_object=cube, material=mat):
        bpy.ops.flakelab.render_views("EXEC_DEFAULT", directory=str(tmp_path), size="32x24", samples=1)
    assert mat.users == users + 2 and _file_state(scene) == before
    # The contact sheet is loaded, to be shown in the Image Editor.
    assert any(os.path.samefile(bpy.path.abspath(i.filepath), tmp_path / "contact_sheet.png") for i in bpy.data.images if i.filepath)


def test_views_of_the_user_s_own_cameras_put_every_setting_back(tmp_path):
    """With a collection of the user's cameras the user's scene is rendered: the engine,
    resolution, samples, format, camera and output path are set for the views and put back."""
    scene, cube, mat = _user_file()
    _with_paint(cube, mat)
    coll = bpy.data.collections.new("Shots")
    scene.collection.children.link(coll)
    cam = bpy.data.objects.new("Shot A", bpy.data.cameras.new("Shot A"))
    cam.location = (0, -6, 1)
    coll.objects.link(cam)
    before = _file_state(scene)
    with bpy.context.temp_override(object=cube, active_object=cube, material=mat):
        assert bpy.ops.flakelab.render_views("EXEC_DEFAULT", directory=str(tmp_path), collection="Shots", size="32x24", samples=1) == {"FINISHED"}
    after = _file_state(scene)
    assert {k: (before[k], after[k]) for k in before if before[k] != after[k]} == {}
    assert sorted(os.listdir(tmp_path)) == ["Shot_A.png", "contact_sheet.png"]
    assert bpy.data.scenes.get(addon("scene").STUDIO) is None, "the studio is made only for its own views"


def test_add_studio_is_a_scene_of_its_own_and_set_environment_lights_it(tmp_path):
    scene, cube, mat = _user_file()
    _with_paint(cube, mat)
    world = scene.world
    before = _file_state(scene)
    scene.flakelab_environment.environment = "city"
    scene.flakelab_views.samples = 48
    with bpy.context.temp_override(object=cube, active_object=cube, material=mat):
        assert bpy.ops.flakelab.add_studio() == {"FINISHED"}
    studio = bpy.data.scenes[addon("scene").STUDIO]
    # The window shows the studio, whose panel has the settings of the scene it was added from.
    assert bpy.context.window is None or bpy.context.window.scene == studio
    assert studio.flakelab_environment.environment == "city" and studio.flakelab_views.samples == 48
    tex = next(n for n in studio.world.node_tree.nodes if n.bl_idname == "ShaderNodeTexEnvironment")
    assert os.path.basename(tex.image.filepath) == "city.exr"
    # Set Environment lights the studio, also when pressed in the user's scene.
    if bpy.context.window is not None:
        bpy.context.window.scene = scene
    scene.flakelab_environment.environment = "forest"
    with bpy.context.temp_override(object=cube, active_object=cube, material=mat):
        assert bpy.ops.flakelab.set_environment() == {"FINISHED"}
    tex = next(n for n in studio.world.node_tree.nodes if n.bl_idname == "ShaderNodeTexEnvironment")
    assert os.path.basename(tex.image.filepath) == "forest.exr"
    assert scene.world == world, "Set Environment replaced the user's world"
    scene.flakelab_environment.environment = "studio"
    scene.flakelab_views.samples = 64
    after = _file_state(scene)
    assert {k: (before[k], after[k]) for k in before if before[k] != after[k]} == {}
    # Pressed again: the same objects (nothing rebuilt, so nothing a user selected there vanishes).
    names = sorted(o.name for o in studio.objects)
    with bpy.context.temp_override(object=cube, active_object=cube, material=mat):
        bpy.ops.flakelab.add_studio()
    assert sorted(o.name for o in studio.objects) == names and len(names) == 10


def test_the_output_folder_is_next_to_the_blend_or_at_home_and_refused_with_its_full_path(tmp_path, monkeypatch):
    ops = addon("operators")
    bpy.ops.wm.read_homefile(use_empty=True)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert ops.views_folder("") == str(tmp_path / "home" / "flakelab_views")
    with pytest.raises(OSError, match=r"relative to the \.blend, and this file is not saved"):
        ops.views_folder("//views")
    blocker = tmp_path / "a file"
    blocker.write_text("not a folder")
    with pytest.raises(OSError, match="cannot make the output folder " + str(blocker / "views")):
        ops.views_folder(str(blocker / "views"))
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "shot.blend"))
    assert ops.views_folder("") == str(tmp_path / "flakelab_views")
    assert ops.views_folder("//out") == str(tmp_path / "out")


def test_exact_preview_leaves_the_user_s_scene_as_it_was():
    """The exact preview of the user's own camera: its pass sets Cycles, the resolution, the
    passes and a black world for a moment and puts every one back."""
    scene, cube, mat = _user_file()
    _with_paint(cube, mat)
    scene.flakelab_preview.percent = 5  # 96 × 54 of the user's 1920 × 1080
    before = _file_state(scene)
    with bpy.context.temp_override(object=cube, active_object=cube, material=mat):
        assert bpy.ops.flakelab.preview() == {"FINISHED"}
    after = _file_state(scene)
    assert {k: (before[k], after[k]) for k in before if before[k] != after[k]} == {}
    assert bpy.data.images["Flakelab Preview"].size[:] == (96, 54)
