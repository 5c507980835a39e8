"""The paint material and the appearance sliders in real Blender: presets, sliders that
move only their attribute, clamping at a limit, undo, save/reload, and the fidelity of the Cycles
material against the model (ΔE00 of π·BRDF on a flat patch under a sun)."""

import json
import math
import os

import bpy
import flakelab
import pytest
from conftest import closure_groups, geometries, percentile, render_pixels, render_reflectance, tree_nodes
from flakelab import _native

PRESETS = flakelab.preset_names()


def load_preset(obj, mat, name):
    with bpy.context.temp_override(object=obj, active_object=obj, material=mat):
        return bpy.ops.flakelab.load_preset(preset=name)


def attributes(mat):
    return json.loads(mat.flakelab.paint_json)["attributes"]


def test_preset_builds_the_material(material):
    obj, mat = material
    assert load_preset(obj, mat, "blue-metallic") == {"FINISHED"}
    types = {n.bl_idname for n in tree_nodes(mat)}
    assert {"ShaderNodeGroup", "ShaderNodeTexImage", "ShaderNodeNewGeometry", "ShaderNodeOutputMaterial"} <= types
    group = closure_groups(mat)[0].node_tree
    glossy = [n for n in group.nodes if n.type == "BSDF_GLOSSY"]
    assert len(glossy) == 5 and all(n.distribution == "BECKMANN" for n in glossy)  # gloss, flake, broad, glint, sharp
    img = next(n for n in tree_nodes(mat) if n.bl_idname == "ShaderNodeTexImage").image
    w, h, px = _native.material_table(mat.flakelab.paint_json)
    assert tuple(img.size) == (w, h) and img.colorspace_settings.name == "Non-Color"
    assert list(img.pixels[:8]) == pytest.approx(px[:8], rel=1e-6)  # float32 both (measured: equal)
    for name, value in attributes(mat).items():
        # 1e-6: the sliders are float32 (measured 5.4e-8 relative).
        assert getattr(mat.flakelab, name) == pytest.approx(value, rel=1e-6, abs=1e-6), name


@pytest.mark.parametrize("name", [n for n, _ in flakelab.attribute_names()])
def test_every_slider_moves_only_its_attribute(material, name):
    obj, mat = material
    load_preset(obj, mat, "silver-metallic")
    before = attributes(mat)
    r = json.loads(mat.flakelab.design_json)["ranges"][name]
    target = before[name] + 0.3 * (r["hi"] - before[name]) if r["hi"] > before[name] else before[name] + 0.3 * (r["lo"] - before[name])
    setattr(mat.flakelab, name, target)
    after = attributes(mat)
    assert after[name] == pytest.approx(target, rel=1e-6)  # the float32 slider's value (measured 4.7e-8)
    for k, v in before.items():
        if k != name:
            # 1e-6: the README's "keeps every other one (tested to 1e-6)" (measured 1.3e-15).
            assert after[k] == pytest.approx(v, rel=1e-6, abs=1e-9), f"moving {name} changed {k}"
    # The material followed: its table is the new paint's.
    img = next(n for n in tree_nodes(mat) if n.bl_idname == "ShaderNodeTexImage").image
    _, _, px = _native.material_table(mat.flakelab.paint_json)
    assert list(img.pixels[:64]) == pytest.approx(px[:64], rel=1e-6, abs=0)  # float32 both (measured: equal; was 1e-5)


def test_a_slider_past_a_limit_stops_there_and_says_which(material):
    obj, mat = material
    load_preset(obj, mat, "silver-metallic")
    mat.flakelab.glitter_intensity = 0.99
    design = json.loads(mat.flakelab.design_json)
    move = design["moves"][0]
    assert move["binding"]["parameter"].startswith("flake_reflectance")
    # 1e-6: the float32 slider (measured 1.3e-8); 1e-9: the range is the stop (measured: equal).
    assert mat.flakelab.glitter_intensity == pytest.approx(move["after"], rel=1e-6) and move["after"] < 0.99
    assert design["ranges"]["glitter_intensity"]["hi"] == pytest.approx(move["after"], rel=1e-9)


def test_undo_restores_the_previous_paint(material):
    obj, mat = material
    load_preset(obj, mat, "gold-metallic")
    before = mat.flakelab.paint_json
    bpy.ops.ed.undo_push(message="before the move")
    mat.flakelab.glitter_spread = 12.0
    bpy.ops.ed.undo_push(message="glitter spread")
    assert json.loads(bpy.data.materials["Paint"].flakelab.paint_json)["attributes"]["glitter_spread"] == pytest.approx(12.0, rel=1e-12)  # exact in float32 (measured 1.5e-16)
    bpy.ops.ed.undo()
    restored = bpy.data.materials["Paint"]
    assert restored.flakelab.paint_json == before
    assert restored.flakelab.glitter_spread == pytest.approx(json.loads(before)["attributes"]["glitter_spread"], rel=1e-6)  # float32 (measured 8.2e-9)


def test_several_paint_materials_save_and_reload(material, tmp_path):
    obj, mat = material
    load_preset(obj, mat, "white-pearl")
    other = bpy.data.materials.new("Other")
    obj.data.materials.append(other)
    load_preset(obj, other, "red-metallic")
    other.flakelab.glitter_spread = 5.0
    texts = {m.name: m.flakelab.paint_json for m in (mat, other)}
    path = str(tmp_path / "two.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    for name, text in texts.items():
        m = bpy.data.materials[name]
        assert m.flakelab.paint_json == text
        img = next(n for n in tree_nodes(m) if n.bl_idname == "ShaderNodeTexImage").image
        assert img.packed_file is not None, "the table travels inside the .blend"
        _, _, px = _native.material_table(text)
        assert list(img.pixels[:32]) == pytest.approx(px[:32], rel=1e-6, abs=0)  # float32 both (measured: equal; was 1e-5)


# ---- fidelity: the Cycles material against the model ------------------------------------------

FIDELITY = {}


def fidelity_in_cycles(patch_scene, paint, label):
    """The paint rendered by Cycles at the core's in-plane and out-of-plane fidelity geometries:
    per set, (median, p95, max) of ΔE00 against the model and the largest ΔE00 against the core's
    reference of the closures; printed under `label`."""
    scene, obj, mat, cam, sun, path = patch_scene
    from bl_ext.flakelab_src.flakelab import material

    material.apply(mat, flakelab.PaintState.of_text(paint))
    rows = {}
    for where, geo in (("in plane", [g[2:] for g in geometries()]), ("out of plane", _native.fidelity_geometries_out_of_plane())):
        cycles = [render_reflectance(scene, cam, sun, path, wi, wo) for wi, wo in geo]
        ref, model = _native.material_eval(paint, [g[0] for g in geo], [g[1] for g in geo])
        de = _native.delta_e_brdf(cycles, model)
        de_ref = _native.delta_e_brdf(cycles, ref)
        rows[where] = (percentile(de, 0.5), percentile(de, 0.95), max(de), max(de_ref))
        med, p95, mx, ref_max = rows[where]
        print(f"\n{label} {where}: ΔE00 Cycles vs model median {med:.2f}, p95 {p95:.2f}, max {mx:.2f}; "
              f"Cycles vs the core's reference of it: max {ref_max:.4f}")
    return rows


@pytest.mark.parametrize("name", PRESETS)
def test_cycles_material_matches_the_model(patch_scene, name):
    """The material's fidelity (README, "The paint material"), in the plane of incidence and out of
    it (the core's out-of-plane set: views rotated about the mirror direction, the instruments'
    out-of-plane geometries): median and p95 of ΔE00 ≤ 1.6 and ≤ 11 in the plane for every
    preset, and out of it the same bar and no worse than the README's table states; and Cycles computes what the
    core's reference says (the anisotropic lobes with the view as the tangent included)."""
    rows = fidelity_in_cycles(patch_scene, _native.preset(name), name)
    FIDELITY[name] = rows["in plane"][:3]
    for where, (_, _, _, ref_max) in rows.items():
        # 0.05: Cycles' float32 against the core's f64 reference of the same BSDF (measured 0.026,
        # solid yellow out of plane; ≤ 0.0031 for the others).
        assert ref_max < 0.05, f"{where}: Cycles does not compute what the reference implementation says"
    med, p95, _, _ = rows["in plane"]
    # The README's fidelity bound (measured in 4.5: medians 0.77–1.23, p95 2.8–8.2).
    assert med <= 1.6 and p95 <= 11.0, rows
    med, p95, _, _ = rows["out of plane"]
    assert med <= OUT_OF_PLANE_BOUND[name][0] and p95 <= OUT_OF_PLANE_BOUND[name][1], rows


#: Polaris Silber (the silver preset's published source) as the default fit finds it:
#: `rust/bindings/bench/preset_refit.py --write DIR` writes it (DIR/silver-metallic.json).
#: Three flake populations, 0.19°, 2.64° and 5.22°: the sharpest needs the sharp flake lobe.
SHARP_PAINT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "polaris-silber-fit.json")


def test_cycles_renders_the_sharp_flake_lobe(patch_scene):
    """A paint whose sharpest flake population is a peak no other lobe holds (README "The paint
    material": the sharp flake lobe): the table uses the lobe, Cycles computes what the core's
    reference says of it, and the material meets the presets' bar in the plane and out of it
    (the core measures 0.74 / 5.78 and 1.57 / 7.88)."""
    with open(SHARP_PAINT) as f:
        paint = f.read()
    w, h, px = _native.material_table(paint)
    row = flakelab.table_axes()["rows"].index("sharp")
    # The row's colour channels (its alpha is 1 in every row).
    colours = [px[(row * w + k) * 4 + c] for k in range(w) for c in range(3)]
    assert max(colours) > 0.0, "the sharp flake lobe is used"
    for where, (med, p95, _, ref_max) in fidelity_in_cycles(patch_scene, paint, "Polaris Silber fit").items():
        assert ref_max < 0.05, f"{where}: Cycles does not compute what the reference implementation says"
        # The core's figures with 5 % for Cycles' float32 (the out-of-plane median sits at the bar).
        want = {"in plane": (0.74, 5.78), "out of plane": (1.57, 7.88)}[where]
        assert med <= want[0] * 1.05 and p95 <= want[1] * 1.05, (where, med, p95)


#: The out-of-plane figures the README states (median, p95), with 5 % for Cycles' float32; the
#: in-plane bar (median 1.6, p95 11) holds out of the plane too for every preset, so a figure's
#: 5 % stops at the bar.
OUT_OF_PLANE_BOUND = {
    name: (min(1.6, med * 1.05), min(11.0, p95 * 1.05))
    for name, (med, p95) in {
        "silver-metallic": (1.42, 8.94),
        "blue-metallic": (1.54, 3.94),
        "red-metallic": (1.09, 6.02),
        "white-pearl": (1.33, 3.34),
        "gold-metallic": (1.57, 7.72),
        "dark-grey-metallic": (1.59, 10.70),
        "solid-yellow": (1.08, 3.18),
    }.items()
}


SPARKLE_PX = 192


def render_average(scene, cam, sun, path, wi, wo):
    """Mean reflectance over a sparkling patch: many flakes per image, one sample per pixel."""
    px = render_pixels(scene, cam, sun, path, wi, wo)
    n = len(px) // 4
    return [sum(px[c::4]) / n / wi[2] for c in range(3)]


@pytest.mark.parametrize("name", PRESETS)
def test_sparkle_averages_to_the_flake_lobe(patch_scene, name):
    """The material's fidelity with sparkle on: the patch's average stays within the same bounds."""
    scene, obj, mat, cam, sun, path = patch_scene
    from bl_ext.flakelab_src.flakelab import material

    paint = _native.preset(name)
    material.apply(mat, flakelab.PaintState.of_text(paint), sparkle=True)
    scene.render.resolution_x = scene.render.resolution_y = SPARKLE_PX
    old_scale = cam.data.ortho_scale
    cam.data.ortho_scale = 0.02  # 2 cm: hundreds of thousands of flakes, one sample per pixel
    try:
        geo = geometries()
        cycles = [render_average(scene, cam, sun, path, wi, wo) for _, _, wi, wo in geo]
    finally:
        scene.render.resolution_x = scene.render.resolution_y = 2
        cam.data.ortho_scale = old_scale
        material.apply(mat, flakelab.PaintState.of_text(paint), sparkle=False)
    _, model = _native.material_eval(paint, [g[2] for g in geo], [g[3] for g in geo])
    de = _native.delta_e_brdf(cycles, model)
    med, p95, mx = percentile(de, 0.5), percentile(de, 0.95), max(de)
    print(f"\n{name} with sparkle: ΔE00 patch average vs model median {med:.2f}, p95 {p95:.2f}, max {mx:.2f}")
    assert med <= 1.6 and p95 <= 11.0, (med, p95, mx)  # the same bound (measured in 4.5: medians 0.90–1.49, p95 3.3–9.1)


EXPORT_ERROR = {}
#: The exports' error per preset as the README states it (ΔE00 median, p95, measured in 4.5; the
#: fitted parameters: OpenPBR, then UsdPreviewSurface as Blender's USD import makes it), and how far
#: below / above it a version may measure (EXPORT_TOL): 6 % (5.0 renders them alike, 5.3 within
#: 3.5 %), 12 % below in 4.2, whose coat layering (the smooth Fresnel, no energy compensation)
#: renders the pearl's and yellow's p95 8–9 % lower. A wrong parameter moves them by far more
#: (the fit's start, before the fit, measures silver 5.4 / 10.8, blue 5.1 / 33.1).
EXPORT_STATED = {
    "silver-metallic": (4.65, 9.06), "blue-metallic": (5.46, 15.99), "red-metallic": (2.98, 7.88), "white-pearl": (4.10, 13.44),
    "gold-metallic": (3.27, 12.57), "dark-grey-metallic": (4.83, 13.67), "solid-yellow": (2.45, 7.45),
}
EXPORT_STATED_USD = {
    "silver-metallic": (4.82, 15.44), "blue-metallic": (5.06, 22.73), "red-metallic": (3.08, 19.12), "white-pearl": (3.60, 14.13),
    "gold-metallic": (5.07, 18.90), "dark-grey-metallic": (5.82, 17.05), "solid-yellow": (2.82, 7.35),
}
EXPORT_TOL = (0.12 if bpy.app.version < (4, 5, 0) else 0.06, 0.06)


@pytest.mark.parametrize("name", PRESETS)
def test_export_error_against_the_model(patch_scene, name):
    """The error of the MaterialX and USD exports (the core's fitted OpenPBR and UsdPreviewSurface
    parameters, rendered as the Principled BSDF v2 each becomes in Blender) against the model,
    measured as the material's fidelity is. Printed; asserted to be the README's figures and worse
    than the material's own, rendered here on the same geometries (the export cannot follow the
    view dependence)."""
    scene, obj, mat, cam, sun, path = patch_scene
    from bl_ext.flakelab_src.flakelab import batch

    from bl_ext.flakelab_src.flakelab import export_error, material

    paint = _native.preset(name)
    fits = batch.standard_parameters(paint)
    p = fits["openpbr"]["parameters"]
    usd = export_error.measure(paint, fits["usd_preview_surface"]["parameters"])
    pm = export_error.principled("Export", p)
    obj.data.materials[0] = pm
    geo = geometries()
    try:
        cycles = [render_reflectance(scene, cam, sun, path, wi, wo) for _, _, wi, wo in geo]
    finally:
        obj.data.materials[0] = mat
    _, model = _native.material_eval(paint, [g[2] for g in geo], [g[3] for g in geo])
    de = _native.delta_e_brdf(cycles, model)
    med, p95, mx = percentile(de, 0.5), percentile(de, 0.95), max(de)
    EXPORT_ERROR[name] = (med, p95, mx)
    # The Flakelab material itself on the same geometries (not FIDELITY: this test runs alone too).
    material.apply(mat, flakelab.PaintState.of_text(paint))
    own = [render_reflectance(scene, cam, sun, path, wi, wo) for _, _, wi, wo in geo]
    own_med = percentile(_native.delta_e_brdf(own, model), 0.5)
    print(f"\n{name} export (OpenPBR as Principled v2): ΔE00 vs model median {med:.2f}, p95 {p95:.2f}, max {mx:.2f}; "
          f"UsdPreviewSurface {usd[0]:.2f} / {usd[1]:.2f} / {usd[2]:.2f}; the material's own median {own_med:.2f} ({med / own_med:.1f}×)")
    assert all(math.isfinite(v) for v in de)
    below, above = EXPORT_TOL
    for what, (m_, q_), (stated_med, stated_p95) in (("OpenPBR", (med, p95), EXPORT_STATED[name]), ("USD", usd[:2], EXPORT_STATED_USD[name])):
        assert (1 - below) * stated_med <= m_ <= (1 + above) * stated_med and (1 - below) * stated_p95 <= q_ <= (1 + above) * stated_p95, (
            f"{what} export ΔE00 median {m_:.2f} / p95 {q_:.2f}, the README states {stated_med} / {stated_p95}")
    # Worse than the material's own: by 2.5× (solid yellow) to 7.1× (blue) measured in 4.5;
    # 1.5×: Blender 4.2 renders the exports' coats up to 12 % nearer (see EXPORT_TOL).
    assert med >= 1.5 * own_med, (med, own_med)
    # The measurement in a scene of its own (`export_error.measure`) is this one (1e-3: the two
    # scenes' float32 renders differ in the last bits, which moves silver's median, a steep part
    # of its ΔE00, by 2.9e-4 measured; the others by 1.2e-5).
    assert export_error.measure(paint, p) == pytest.approx((med, p95, mx), abs=1e-3)
    # What the export writes into its files and prints is the core's figure, through its reference
    # of this Principled BSDF as Blender 4.5 and 5.0 render it: equal to their Cycles' within 0.02
    # ΔE00 (the reference's 5e-4 in the BRDF; measured 0.0067 at most). 4.2 layers the coat
    # differently (1.9 measured) and 5.3 renders rough coats' layering up to 2.4 % apart (0.31):
    # test_exports_fit.py holds the reference to those versions' renders.
    if (4, 5) <= tuple(bpy.app.version[:2]) <= (5, 0):
        for fit, cycles in ((fits["openpbr"], (med, p95, mx)), (fits["usd_preview_surface"], usd)):
            assert fit["error"] == pytest.approx(cycles, abs=0.02), (name, fit["error"], cycles)
    bsdf = next(n for n in pm.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    ins = {s.identifier: s.default_value for s in bsdf.inputs if hasattr(s, "default_value")}
    assert (ins["Metallic"], ins["Coat IOR"], ins["Coat Roughness"], ins["Specular IOR Level"], ins["Roughness"]) == pytest.approx(
        (p["base_metalness"], p["coat_ior"], p["coat_roughness"], 0.0, p["specular_roughness"]), abs=1e-6)  # float32 sockets (measured 2.4e-8)
    assert list(ins["Specular Tint"])[:3] == pytest.approx(p["specular_color"], abs=1e-6) and list(ins["Coat Tint"])[:3] == pytest.approx(p["coat_color"], abs=1e-6)
    assert bsdf.distribution == "MULTI_GGX"  # what the fit assumes
    # The parameters the export takes from the paint as they are: the coat is the binder.
    effective = json.loads(paint)["effective"]
    assert p["coat_ior"] == effective["eta"] and p["coat_weight"] == 1.0 and p["base_weight"] == 1.0
    assert 0.0 <= p["base_metalness"] <= 1.0 and all(0.0 <= c <= 1.0 for c in p["base_color"])


def test_match_readings_moves_the_paint_to_the_target_and_undo_brings_it_back(material, tmp_path):
    """Match Readings… from the silver preset to MA-T12 readings of a designed variant of it
    (README "Match a target"): the matched paint's readings are within ΔE00 1e-3 of the target at
    every geometry (measured by `measure_at`, not by the matcher), and undo restores the preset."""
    obj, mat = material
    load_preset(obj, mat, "silver-metallic")
    start = mat.flakelab.paint_json
    mat.flakelab.glitter_spread = 9.0
    mat.flakelab.gloss_spread = 1.2
    target = str(tmp_path / "target.csv")
    _native.write_paint_readings(mat.flakelab.paint_json, "ma-t12", target, "variant")
    load_preset(obj, mat, "silver-metallic")
    assert mat.flakelab.paint_json == start
    far = json.loads(_native.measure_at(start, target))
    bpy.ops.ed.undo_push(message="before the match")
    with bpy.context.temp_override(object=obj, active_object=obj, material=mat):
        assert bpy.ops.flakelab.match_readings(filepath=target) == {"FINISHED"}
    near = json.loads(_native.measure_at(mat.flakelab.paint_json, target))
    # 1e-3: the README measures max ΔE00 0.0001 for a match to a designed variant (measured here
    # 9.7e-6; was 0.5); the start is far from it (measured 28.2).
    assert near["max_delta_e00"] <= 1e-3 and far["max_delta_e00"] > 5.0, (near["max_delta_e00"], far["max_delta_e00"])
    bpy.ops.ed.undo_push(message="matched")
    bpy.ops.ed.undo()
    assert bpy.data.materials["Paint"].flakelab.paint_json == start
    bad = tmp_path / "bad.csv"
    bad.write_text("geometry,L,a,b\n45as15,abc,0,0\n")
    with bpy.context.temp_override(object=obj, active_object=obj, material=bpy.data.materials["Paint"]):
        with pytest.raises(RuntimeError, match="bad.csv"):
            bpy.ops.flakelab.match_readings(filepath=str(bad))
    assert bpy.data.materials["Paint"].flakelab.paint_json == start
