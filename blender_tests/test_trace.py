"""The exact preview's pass traced by the core (`preview::trace`) against the pass Cycles renders
for the same view: the same surface points and normals, the same irradiance per light (Cycles'
units, shadows included); a rig the core does not light goes to Cycles, and says why."""

import json

import bpy
import numpy as np
import pytest
from flakelab import _native


def addon(name):
    import importlib

    return importlib.import_module(f"bl_ext.flakelab_src.flakelab.{name}")


def _channels(path):
    """The G-buffer file's channels (`name` → H × W array) and its header, as the core reads it."""
    meta, channels = _native.gbuffer_read(path)
    meta = json.loads(meta)
    return {n: np.frombuffer(b, dtype=np.float32).reshape(meta["height"], meta["width"]) for n, b in channels.items()}, meta


def _default_scene(paint):
    """An empty file with the default scene, its body and sphere painted with the preset."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    mat = bpy.data.materials.new("Paint")
    built = addon("scene").build(scene, mat)
    addon("paint").set_paint_text(mat, _native.preset(paint))
    return scene, mat, built


def test_the_core_traces_the_pass_cycles_renders(tmp_path):
    """The default scene's three-quarter view at 160 × 120, its 3 area lights and 16 sky
    directions: the core's pass against a 256-sample Cycles pass. Over the pixels both call
    inner paint, positions agree to 1e-4 m (measured median 2.7e-5), normals to 0.02 (4.4e-4),
    each area light's irradiance summed over the paint to 2 % (measured within 1.1 %), and the
    total irradiance per pixel to 1 % in the median (0.997) and 5 % at p5 and p95 (0.973, 1.021:
    Cycles' own noise). The floor, a Principled BSDF (roughness 0.8), is its base colour under a
    GGX specular layer (README "Exact preview"): in the median within 5 % of Cycles' (measured
    1.000; 0.874 while the backdrop was Lambertian, its gloss left out)."""
    preview = addon("preview")
    scene, mat, built = _default_scene("silver-metallic")
    cam = built["cameras"]["three_quarter"]
    size = (160, 120)
    files = {}
    for tracer in ("core", "cycles"):
        files[tracer], summary = preview.render_pass(scene, cam, mat, "three_quarter", size, path=str(tmp_path / f"{tracer}.exr"),
                                                     samples=256, backdrop_samples=8, tracer=tracer)
        assert summary["tracer"] == tracer and summary["lights"] == 19
    a, meta = _channels(files["core"])
    b, _ = _channels(files["cycles"])
    inner = (a["mask"] == 1) & (b["mask"] == 1)
    assert inner.sum() > 2000
    # The silhouettes: the core's edge pixels have a coverage between 0 and 1.
    edge = a["mask"] == 0.5
    assert edge.sum() > 100 and np.all((a["coverage"][edge] > 0) & (a["coverage"][edge] < 1))
    assert np.all(a["coverage"][a["mask"] == 1] == 1) and np.all(a["coverage"][a["mask"] == 0] == 0)

    def vec(d, p):
        return np.stack([d[f"{p}.X"], d[f"{p}.Y"], d[f"{p}.Z"]], -1)[inner]

    dp = np.linalg.norm(vec(a, "P") - vec(b, "P"), axis=-1)
    dn = np.linalg.norm(vec(a, "N") - vec(b, "N"), axis=-1)
    total_a, total_b = 0.0, 0.0
    for k, light in enumerate(meta["lights"]):
        ea, eb = a[f"E{k:02}.G"][inner], b[f"E{k:02}.G"][inner]
        total_a, total_b = total_a + ea, total_b + eb
        if light["kind"] == "area":
            ratio = ea.sum() / eb.sum()
            print(f"\n{light['name']}: core / Cycles irradiance over the paint {ratio:.4f}")
            assert abs(ratio - 1) < 0.02, (light["name"], ratio)
    r = total_a / np.maximum(total_b, 1e-30)
    back = np.median(a["backdrop.G"][(a["mask"] == 0) & (b["mask"] == 0)] / np.maximum(b["backdrop.G"][(a["mask"] == 0) & (b["mask"] == 0)], 1e-9))
    print(f"positions {np.median(dp):.1e} m, normals {np.median(dn):.1e}, total irradiance core / Cycles median {np.median(r):.4f} "
          f"(p5 {np.percentile(r, 5):.3f}, p95 {np.percentile(r, 95):.3f}), backdrop {back:.3f}")
    assert np.median(dp) < 1e-4 and np.median(dn) < 0.02
    assert abs(np.median(r) - 1) < 0.01 and np.percentile(r, 5) > 0.95 and np.percentile(r, 95) < 1.05
    assert 0.95 < back < 1.05


def test_a_rig_the_core_does_not_light_goes_to_cycles(tmp_path):
    """A spot light: the pass is Cycles', and says why; asked for the core, it refuses, naming
    the light."""
    preview = addon("preview")
    scene, mat, built = _default_scene("red-metallic")
    spot = bpy.data.objects.new("Spot", bpy.data.lights.new("Spot", "SPOT"))
    spot.location = (0, -3, 3)
    scene.collection.objects.link(spot)
    cam = built["cameras"]["front"]
    messages = []
    _, summary = preview.render_pass(scene, cam, mat, "front", (32, 24), path=str(tmp_path / "f.exr"), samples=1, backdrop_samples=1,
                                     progress=messages.append)
    assert summary["tracer"] == "cycles" and summary["why"] == "light 'Spot' is a spot light", summary
    assert messages[0] == "front: rendering the pass with Cycles (light 'Spot' is a spot light)", messages
    with pytest.raises(ValueError, match="the core cannot trace this pass: light 'Spot' is a spot light"):
        preview.render_pass(scene, cam, mat, "front", (32, 24), path=str(tmp_path / "g.exr"), tracer="core")
    spot.hide_render = True
    _, summary = preview.render_pass(scene, cam, mat, "front", (32, 24), path=str(tmp_path / "h.exr"))
    # The default scene's triangles: the body's 6 faces of 11 × 11 quads, the 64 × 32 UV
    # sphere (30 rings of quads, two fans at the poles) and the floor's quad.
    assert summary["tracer"] == "core" and summary["triangles"] == 6 * 11 * 11 * 2 + 64 * 30 * 2 + 2 * 64 + 2
