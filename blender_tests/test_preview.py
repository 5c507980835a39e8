"""The exact fast preview in real Blender: the G-buffer pass in the layout of this
Blender (4.5: one part, short names; 5.0: a part per pass, long names), the preview on the
fidelity test's flat patch against Eq. 1 × cos × light, the default scene against a Cycles render
of the same view and lights (the difference split into the material's and the lighting's),
Blender's Standard view transform, the cache's faults, the slider → preview path, the batch and
the CLI. Images go to out/blender_tests/ (README)."""

import math
import os
import subprocess
import sys

import bpy
import flakelab
import numpy as np
import pytest
from conftest import scene_settings
from flakelab import _native

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "out", "blender_tests")
BV = f"{bpy.app.version[0]}.{bpy.app.version[1]}"


def addon(name):
    import importlib

    return importlib.import_module(f"bl_ext.flakelab_src.flakelab.{name}")


def _look_at(obj, target):
    from mathutils import Vector

    d = (Vector(target) - obj.location).normalized()
    obj.rotation_euler = d.to_track_quat("-Z", "Y").to_euler()


def _black_world(scene):
    world = bpy.data.worlds.new("black")
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    bg = next(n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
    bg.inputs[0].default_value = (0, 0, 0, 1)
    scene.world = world


def _image(data, w, h, channels=4, dtype=np.float32):
    return np.frombuffer(data, dtype=dtype).reshape(h, w, channels)


# ---- 1. the flat patch: the preview is Eq. 1 × cos × light ----------------------------------

@pytest.mark.parametrize("tracer", ["core", "cycles"])
@pytest.mark.parametrize("sigma,gamma", [(0, 15), (30, 25), (45, 75), (60, -15), (75, 110)])
def test_flat_patch_preview_equals_brdf_times_cos_times_light(tmp_path, sigma, gamma, tracer):
    """A patch under a sun of 2.5 W/m² (angle 0), orthographic camera: every paint pixel of the
    preview equals f(wi, wo)·2.5·cos σ to 1e-4 — which checks the pass (the core's traced one,
    or Cycles': π·pass = E cos σ) and the core's kernel together."""
    preview = addon("preview")
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    _black_world(scene)
    scene.render.resolution_x, scene.render.resolution_y = 12, 8
    mesh = bpy.data.meshes.new("patch")
    mesh.from_pydata([(-50, -50, 0), (50, -50, 0), (50, 50, 0), (-50, 50, 0)], [], [(0, 1, 2, 3)])
    obj = bpy.data.objects.new("patch", mesh)
    scene.collection.objects.link(obj)
    mat = bpy.data.materials.new("Paint")
    mesh.materials.append(mat)
    s, v = math.radians(sigma), math.radians(sigma - gamma)
    wi, wo = (-math.sin(s), 0.0, math.cos(s)), (math.sin(v), 0.0, math.cos(v))
    cam = bpy.data.objects.new("cam", bpy.data.cameras.new("cam"))
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = 0.5
    cam.location = tuple(10 * c for c in wo)
    scene.collection.objects.link(cam)
    _look_at(cam, (0, 0, 0))
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    sun.data.energy, sun.data.angle = 2.5, 0.0
    sun.location = wi
    scene.collection.objects.link(sun)
    _look_at(sun, (0, 0, 0))
    text = flakelab.paint_text(flakelab.preset("blue-metallic"))
    path, summary = preview.render_pass(scene, cam, mat, "patch", (12, 8), path=str(tmp_path / "patch.exr"), samples=1, backdrop_samples=1,
                                      tracer=tracer)
    assert summary["paint_pixels"] == 96 and summary["lights"] == 1 and summary["tracer"] == tracer
    pv = _native.Preview(path)
    img = _image(pv.shade_linear(text), 12, 8)
    f = np.array(flakelab.brdf(flakelab.paint_from_text(text), [wi], [wo])[0])
    want = f * 2.5 * wi[2]
    rel = np.abs(img[:, :, :3] / want - 1)
    # 1e-4: the README's "to 1e-4 relative" (measured 1.5e-6 worst, at σ 60° γ −15°).
    assert rel.max() < 1e-4, f"σ {sigma} γ {gamma}: preview {img[0, 0, :3]}, model {want}"
    assert np.all(img[:, :, 3] == 1)


# ---- 2. the default scene against Cycles ----------------------------------------------------

def _delta_e(a, b):
    """CIEDE2000 per pixel of linear RGB radiances (white = 1), by the core."""
    return np.array(_native.delta_e_brdf((a / math.pi).tolist(), (b / math.pi).tolist()))


def _heat(de, top=10.0):
    """ΔE00 as a colour ramp: black 0, red 5, yellow 10."""
    t = np.clip(de / top, 0, 1)[..., None]
    return np.concatenate([np.clip(2 * t, 0, 1), np.clip(2 * t - 1, 0, 1), np.zeros_like(t)], axis=-1)


def _write_png(path, rgb_linear_or_display, display=False):
    h, w, _ = rgb_linear_or_display.shape
    img = bpy.data.images.new("out", w, h, alpha=False, float_buffer=not display)
    if display:
        img.colorspace_settings.name = "sRGB"
    px = np.concatenate([rgb_linear_or_display, np.ones((h, w, 1))], axis=-1)[::-1].astype(np.float32)
    img.pixels.foreach_set(px.ravel())
    img.filepath_raw = path
    img.file_format = "PNG"
    img.save()
    bpy.data.images.remove(img)


COMPARISON = {}
#: The README's preview-vs-Cycles figures (ΔE00 median, p95; "Exact preview").
PREVIEW_STATED = {"blue-metallic": (0.92, 3.5), "white-pearl": (1.16, 3.8), "silver-metallic": (1.06, 6.8)}


@pytest.mark.parametrize("paint", ["blue-metallic", "white-pearl", "silver-metallic"])
def test_default_scene_preview_against_a_cycles_render(tmp_path, paint):
    """The three-quarter view at 160×120: the preview against Cycles rendering the same view with
    the same lights, direct light only, sparkle off. ΔE00 over the paint's inner pixels (the
    silhouette averages paint and floor in Cycles' passes), split in two by shading the G-buffer
    plainly with the Cycles material's own BSDF (the core's reference of it):
      lighting = Cycles vs that shading (the pass, the 16 environment directions, area lights by
                 their centre), material = that shading vs the model (the material's measured
                 approximation)."""
    preview, default_scene, paint_ops = addon("preview"), addon("scene"), addon("paint")
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    mat = bpy.data.materials.new("Paint")
    built = default_scene.build(scene, mat)
    if os.environ.get("FLAKELAB_EXP_BLACK"):
        _black_world(scene)
    if os.environ.get("FLAKELAB_EXP_NOLIGHTS"):
        for n in os.environ["FLAKELAB_EXP_NOLIGHTS"].split(","):
            built["lights"][n].hide_render = True
    text = _native.preset(paint)
    paint_ops.set_paint_text(mat, text)
    cam = built["cameras"]["three_quarter"]
    size = (160, 120)
    path, _ = preview.render_pass(scene, cam, mat, "three_quarter", size, path=str(tmp_path / "tq.exr"), samples=64, backdrop_samples=16)
    pv = _native.Preview(path)
    fast = _image(pv.shade_linear(text), *size)[:, :, :3].astype(np.float64)
    mask = _image(pv.mask(), *size, channels=1)[:, :, 0]
    model = _image(_native.shade_reference(path, text, "model"), *size, 3, np.float64)
    material = _image(_native.shade_reference(path, text, "material"), *size, 3, np.float64)
    # The kernel against its plain definition: the widening of the area lights is the only
    # difference, and it is small away from the highlights.
    # Cycles: the same view, direct light only, the paint's material without sparkle.
    default_scene.configure_render(scene, size[0], size[1], 256)
    scene.camera = cam
    scene.cycles.max_bounces = 0
    scene.cycles.pixel_filter_type = "BOX"
    scene.cycles.filter_width = 0.01
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.render.filepath = str(tmp_path / "cycles.exr")
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(scene.render.filepath, check_existing=False)
    cycles = np.array(img.pixels[:], dtype=np.float64).reshape(size[1], size[0], 4)[::-1, :, :3]
    bpy.data.images.remove(img)
    inner = mask == 1.0
    # Leave out a pixel next to the silhouette too (its neighbours' footprint in Cycles' filter).
    inner[1:-1, 1:-1] &= (mask[:-2, 1:-1] == 1) & (mask[2:, 1:-1] == 1) & (mask[1:-1, :-2] == 1) & (mask[1:-1, 2:] == 1)
    d_total = _delta_e(cycles[inner], fast[inner])
    d_light = _delta_e(cycles[inner], material[inner])
    d_mat = _delta_e(material[inner], model[inner])
    d_widen = _delta_e(model[inner], fast[inner])
    stats = {k: (float(np.median(v)), float(np.percentile(v, 95))) for k, v in
             {"cycles_vs_preview": d_total, "lighting": d_light, "material": d_mat, "widening": d_widen}.items()}
    COMPARISON[paint] = stats
    print(f"\n{paint} (Blender {BV}), {int(inner.sum())} inner paint pixels, ΔE00 median / p95: " +
          ", ".join(f"{k} {m:.2f} / {p:.2f}" for k, (m, p) in stats.items()))
    # The comparison as an image: Cycles | preview | ΔE00 (black 0, red 5, yellow 10).
    os.makedirs(OUT, exist_ok=True)
    heat = np.zeros((size[1], size[0], 3))
    de_full = np.zeros(size[::-1])
    de_full[inner] = d_total
    heat[:] = _heat(de_full)
    def disp(x):
        return np.frombuffer(_native.standard_view_transform(np.ascontiguousarray(x, dtype=np.float32).ravel()), dtype=np.uint8).reshape(x.shape) / 255.0

    sheet = np.concatenate([disp(cycles), disp(fast), heat], axis=1)
    _write_png(os.path.join(OUT, f"preview_vs_cycles_{paint}_{BV}.png"), sheet, display=True)
    # Bounds: the preview differs from Cycles by about the material's own approximation error
    # (the material's fidelity bound, median 1.6): it adds at most 0.6 ΔE00 to it in the median
    # (measured, blue / pearl / silver: +0.07 / +0.13 / +0.13, with the environment's reflection
    # in the gloss and flakes). And the README's table: median within 0.1 of it, p95 within 5 %
    # (measured in 4.5: 0.92 / 3.50, 1.16 / 3.78, 1.06 / 6.84; with the reflection looked up at the
    # lobe's first bend, before its moments were matched, 0.83 / 3.53, 1.15 / 3.68, and silver
    # 1.13 / 7.33 before its sharp gloss lobe's energy was fitted; before that reflection 0.93 / 3.5,
    # 1.12 / 3.7, 1.16 / 7.6, within the same bounds in 4.2, 4.5, 5.0 and 5.3). Was: median < 2.0,
    # p95 < 12.
    stated_med, stated_p95 = PREVIEW_STATED[paint]
    assert stats["cycles_vs_preview"][0] < stats["material"][0] + 0.6, stats
    assert stats["cycles_vs_preview"][0] <= stated_med + 0.1 and stats["cycles_vs_preview"][1] <= 1.05 * stated_p95, (stats, PREVIEW_STATED[paint])


# ---- 3. Blender's Standard view transform ---------------------------------------------------

def test_standard_view_transform_matches_blender(tmp_path):
    """A float image of 4096 linear values from 1e-5 to 2 saved by Blender through the scene's
    Standard view transform (no dither): our 8-bit codes equal Blender's."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    scene.render.dither_intensity = 0.0
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_depth = "8"
    scene.render.image_settings.color_mode = "RGB"
    w, h = 64, 64
    vals = np.geomspace(1e-5, 2.0, w * h).astype(np.float32)
    img = bpy.data.images.new("ramp", w, h, alpha=False, float_buffer=True)
    px = np.stack([vals, vals[::-1], np.roll(vals, 1000), np.ones_like(vals)], axis=1).astype(np.float32)
    img.pixels.foreach_set(px.ravel())
    path = str(tmp_path / "ramp.png")
    img.save_render(path, scene=scene)
    back = bpy.data.images.load(path, check_existing=False)
    got = np.round(np.array(back.pixels[:], dtype=np.float64).reshape(-1, 4)[:, :3] * 255).astype(int)
    ours = np.frombuffer(_native.standard_view_transform(np.ascontiguousarray(px[:, :3]).ravel()), dtype=np.uint8).reshape(-1, 3).astype(int)
    diff = np.abs(got - ours)
    print(f"\nStandard view transform: {int((diff > 0).sum())} of {diff.size} codes differ, max {diff.max()}")
    # The README: "against Blender's own save of 12 288 values, 6 codes differ by 1" (measured 6;
    # was: under 1 % of the codes, i.e. 122).
    assert diff.max() <= 1 and int((diff > 0).sum()) <= 6


# ---- 4. the cache: missing, damaged, stale --------------------------------------------------

@pytest.fixture
def small_scene():
    default_scene, paint_ops, preview = addon("scene"), addon("paint"), addon("preview")
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 64, 48
    mat = bpy.data.materials.new("Paint")
    built = default_scene.build(scene, mat)
    paint_ops.set_paint_text(mat, _native.preset("red-metallic"))
    preview.state.follow()
    return scene, mat, built


def _shade(preview, scene, mat, cam):
    img = preview.refresh(bpy.context, mat, cam, 100)
    return np.array(img.pixels[:], dtype=np.float32)


@pytest.mark.parametrize("tracer", ["core", "cycles"])
def test_a_pass_puts_back_every_setting_it_touches(small_scene, tmp_path, tracer):
    """Every render setting before and after an exact-preview pass, traced by the core or
    rendered by Cycles, compared one by one (the colour depth once stayed at 16 bits after a
    Cycles pass: EXR refused 8 while it was restored)."""
    scene, mat, built = small_scene
    preview = addon("preview")
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_depth = "8"
    scene.render.filepath = "//renders/shot_"
    before = scene_settings(scene)
    _, summary = preview.render_pass(scene, built["cameras"]["front"], mat, "front", (32, 24), path=str(tmp_path / "front.exr"), samples=1,
                                     backdrop_samples=1, tracer=tracer)
    assert summary["tracer"] == tracer
    after = scene_settings(scene)
    changed = {k: (before[k], after.get(k)) for k in before if before[k] != after.get(k)}
    assert not changed and set(after) == set(before), changed
    assert scene.render.image_settings.color_depth == "8"


def test_cache_faults_are_detected_and_rebuilt(small_scene, tmp_path, monkeypatch, capsys):
    preview = addon("preview")
    scene, mat, built = small_scene
    monkeypatch.setattr(preview, "cache_dir", lambda: str(tmp_path / "cache"))
    cam = built["cameras"]["front"]
    path = preview.cache_path("front")
    settings_before = (scene.render.engine, scene.cycles.samples, scene.world.name, len(bpy.context.view_layer.lightgroups),
                       bpy.context.view_layer.material_override, bpy.context.view_layer.use_pass_position)
    # Missing: built, with the reason. The status says it while the pass renders (printed then);
    # once shown, the status is the view's summary.
    capsys.readouterr()
    first = _shade(preview, scene, mat, cam)
    assert preview.state.rebuild_reason == f"{path}: no G-buffer yet", preview.state.rebuild_reason
    assert f"Flakelab preview: rebuilding the pass: {path}: no G-buffer yet\n" in capsys.readouterr().out
    assert preview.state.status.startswith("front: 64×48, "), preview.state.status
    assert os.path.exists(path) and _native.Preview(path).width == 64
    assert settings_before == (scene.render.engine, scene.cycles.samples, scene.world.name, len(bpy.context.view_layer.lightgroups),
                               bpy.context.view_layer.material_override, bpy.context.view_layer.use_pass_position), "the pass left the scene changed"
    assert not any(o.name.startswith("Flakelab Env") for o in bpy.data.objects)
    # From memory and from the file: the same image.
    preview.state.loaded.clear()
    assert np.array_equal(_shade(preview, scene, mat, cam), first)
    # Truncated: detected, rebuilt, never shown.
    from pathlib import Path

    data = Path(path).read_bytes()
    Path(path).write_bytes(data[: len(data) // 2])
    preview.state.loaded.clear()
    messages = []
    monkeypatch.setattr(preview, "render_pass", _recording(preview.render_pass, messages))
    again = _shade(preview, scene, mat, cam)
    assert messages and "not a readable EXR" in preview.state.rebuild_reason, preview.state.rebuild_reason
    # A new pass (same seed): the same image within render noise (1e-4; measured: identical;
    # was 0.02).
    assert np.allclose(again, first, atol=1e-4, rtol=0)
    # Not an EXR at all.
    Path(path).write_bytes(b"not an image")
    preview.state.loaded.clear()
    _shade(preview, scene, mat, cam)
    assert "not a readable EXR" in preview.state.rebuild_reason
    # Stale: the key light moves; the cached file is refused and rebuilt, and the image changes.
    key = built["lights"]["key"]
    key.location.x += 2.0
    bpy.context.view_layer.update()
    preview.state.dirty = True
    moved = _shade(preview, scene, mat, cam)
    assert "stale" in preview.state.rebuild_reason, preview.state.rebuild_reason
    assert np.abs(moved - first).max() > 0.05, "the preview did not follow the moved light"  # measured 1.75
    assert len(messages) == 3


def _recording(render_pass, messages):
    def wrapper(*args, **kwargs):
        messages.append(args[3])
        return render_pass(*args, **kwargs)

    return wrapper


def test_slider_move_reshades_the_preview(small_scene, tmp_path, monkeypatch):
    """A slider moves → the preview image is the new paint's shading (no pass rendered)."""
    preview = addon("preview")
    scene, mat, built = small_scene
    monkeypatch.setattr(preview, "cache_dir", lambda: str(tmp_path / "cache"))
    cam = built["cameras"]["three_quarter"]
    before = _shade(preview, scene, mat, cam)
    calls = []
    monkeypatch.setattr(preview, "render_pass", lambda *a, **k: calls.append(a))
    mat.flakelab.shade_hue = (mat.flakelab.shade_hue + 120.0) % 360.0
    img = bpy.data.images[preview.IMAGE]
    after = np.array(img.pixels[:], dtype=np.float32)
    assert not calls, "a slider move rendered a pass"
    assert np.abs(after - before).max() > 0.01  # it changed (measured 0.041); its value is checked next
    pv = _native.Preview(preview.cache_path("three_quarter"))
    want = np.frombuffer(pv.shade_linear(mat.flakelab.paint_json, bottom_up=True), dtype=np.float32)
    assert np.array_equal(after, want)
    # The operator in the UI path too.
    with bpy.context.temp_override(material=mat):
        scene.flakelab_preview.camera = cam
        scene.flakelab_preview.percent = 100  # the size of the pass above (another size is another pass)
        assert bpy.ops.flakelab.preview() == {"FINISHED"}
    # The view list offers cameras only; a mesh put there by a script is no view (nothing
    # raises, the preview stays), and the operator falls back to the scene's camera.
    prop = type(scene.flakelab_preview).bl_rna.properties["camera"]
    assert prop.fixed_type.identifier == "Object"
    mesh = next(o for o in scene.objects if o.type == "MESH")
    status = preview.state.status
    scene.flakelab_preview.camera = mesh
    assert preview.state.status == status
    with bpy.context.temp_override(material=mat):
        assert bpy.ops.flakelab.preview() == {"FINISHED"}



def test_size_and_sparkle_re_shade_the_same_image(small_scene, tmp_path, monkeypatch):
    """Changing Size gives a pass of the new size in the same image (an Image Editor showing it
    keeps showing it; it was replaced, and the editor went empty); ticking Sparkle re-shades it
    with the glints (the core's shading with sparkle on), no pass rendered."""
    preview = addon("preview")
    scene, mat, built = small_scene
    monkeypatch.setattr(preview, "cache_dir", lambda: str(tmp_path / "cache"))
    cam = built["cameras"]["close_up"]
    scene.flakelab_preview.camera = cam
    with bpy.context.temp_override(material=mat):
        assert bpy.ops.flakelab.preview() == {"FINISHED"}
    img = bpy.data.images[preview.IMAGE]
    pointer = img.as_pointer()
    scene.flakelab_preview.percent = 25  # the update builds the new size's pass and shows it
    img = bpy.data.images[preview.IMAGE]
    assert img.as_pointer() == pointer and tuple(img.size) == (16, 12), preview.state.status
    calls = []
    monkeypatch.setattr(preview, "render_pass", lambda *a, **k: calls.append(a))
    plain = np.array(img.pixels[:], dtype=np.float32)
    mat.flakelab.sparkle = True
    glints = np.array(bpy.data.images[preview.IMAGE].pixels[:], dtype=np.float32)
    pv = _native.Preview(preview.cache_path("close_up"))
    want = np.frombuffer(pv.shade_linear(mat.flakelab.paint_json, sparkle=True, bottom_up=True), dtype=np.float32)
    assert not calls and np.array_equal(glints, want) and not np.array_equal(glints, plain)
    assert bpy.data.images[preview.IMAGE].as_pointer() == pointer
    # Not "modified" (packed, losslessly): Revert and Quit do not ask to save the preview or the
    # material's table (they did: generated images written to are dirty).
    from bl_ext.flakelab_src.flakelab import material

    assert not bpy.data.images[preview.IMAGE].is_dirty and not material.tree_image(mat).is_dirty


# ---- 5. batch and CLI ----------------------------------------------------------------------

def _png_codes(path):
    """An 8-bit PNG's RGB codes, top row first."""
    img = bpy.data.images.load(str(path), check_existing=False)
    w, h = img.size
    px = np.array(img.pixels[:], dtype=np.float64).reshape(h, w, 4)[::-1, :, :3]
    bpy.data.images.remove(img)
    return np.round(px * 255).astype(int)


def test_batch_preview_reuses_the_passes_and_the_cli_shades_a_gbuffer(tmp_path):
    out = tmp_path / "out"
    cmd = [sys.executable, os.path.join(ROOT, "addon", "run_batch.py"), "preview", "preset:blue-metallic", "preset:gold-metallic",
           "-o", str(out), "--views", "front,close_up", "--size", "48x36"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr + r.stdout
    # The contact sheet: the views side by side, in the order asked, each the view's own pixels.
    for paint in ("blue-metallic", "gold-metallic"):
        sheet, front, close_up = (_png_codes(out / paint / f"{v}.png") for v in ("contact_sheet", "front", "close_up"))
        assert sheet.shape == (36, 96, 3) and front.shape == close_up.shape == (36, 48, 3), sheet.shape
        assert np.array_equal(sheet[:, :48], front) and np.array_equal(sheet[:, 48:], close_up), paint
        assert not np.array_equal(front, close_up)
    assert r.stdout.count("building the G-buffer") == 2 and r.stdout.count("s, traced by the core") == 2, r.stdout
    # A second run (another paint) renders no pass.
    r2 = subprocess.run(cmd[:3] + ["preset:white-pearl"] + cmd[5:], capture_output=True, text=True, timeout=600)
    assert r2.returncode == 0, r2.stderr
    assert "building the G-buffer" not in r2.stdout and r2.stdout.count("are current: ") == 1
    # The CLI: the same image as the batch wrote.
    g = out / "gbuffers" / "front.exr"
    png = tmp_path / "front.png"
    r3 = subprocess.run([sys.executable, "-m", "flakelab", "preview", str(g), "preset:blue-metallic", "-o", str(png)], capture_output=True, text=True)
    assert r3.returncode == 0, r3.stderr
    assert png.read_bytes() == (out / "blue-metallic" / "front.png").read_bytes()
    # Bad input: exit 2, one line, nothing written.
    bad = tmp_path / "bad.exr"
    bad.write_bytes(g.read_bytes()[:1000])
    for args, words in [([str(bad), "preset:blue-metallic"], "not a readable EXR"),
                        ([str(tmp_path / "none.exr"), "preset:blue-metallic"], "none.exr"),
                        ([str(g), "preset:nope"], "nope"),
                        ([str(g), "preset:blue-metallic", "-o", str(tmp_path / "no" / "x.png")], "no")]:
        o = [] if "-o" in args else ["-o", str(tmp_path / "x.png")]
        r = subprocess.run([sys.executable, "-m", "flakelab", "preview", *args, *o], capture_output=True, text=True)
        assert r.returncode == 2 and words in r.stderr and "Traceback" not in r.stderr, (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.png").exists()
