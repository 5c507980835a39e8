"""The add-on in real Blender: registration, import + fit, save/reload, bad input."""

import json
import math
import os
import sys
import types

import bpy
import flakelab
import pytest
from conftest import closure_groups, disable, enable, tree_nodes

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


def test_the_panel_opens_inside_the_engines_surface_panel(material):
    """Blender orders an add-on's panel below its own (Volume, Displacement, Settings), whatever
    its bl_order; inside the Surface panel of the scene's engine it sits right under the
    material's one node. Exactly one of the three classes polls true for each engine."""
    from bl_ext.flakelab_src.flakelab import panels

    obj, mat = material
    assert hasattr(bpy.types, "FLAKELAB_PT_paint_in_cycles") and hasattr(bpy.types, "FLAKELAB_PT_paint_in_eevee")
    cycles, eevee = (next(c for c in panels.classes if c.__name__ == f"FLAKELAB_PT_paint_in_{e}") for e in ("cycles", "eevee"))
    assert (cycles.surface_parent, eevee.surface_parent) == ("CYCLES_MATERIAL_PT_surface", "EEVEE_MATERIAL_PT_surface")
    alone = panels.FLAKELAB_PT_paint
    for engine, shown in (("CYCLES", cycles), (bpy.types.EEVEE_MATERIAL_PT_surface.COMPAT_ENGINES, eevee), ("BLENDER_WORKBENCH", alone)):
        engine = engine if isinstance(engine, str) else sorted(engine)[-1]
        ctx = types.SimpleNamespace(material=mat, engine=engine)
        polls = {c.__name__: bool(c.poll(ctx)) for c in (alone, cycles, eevee)}
        assert polls == {c.__name__: c is shown for c in (alone, cycles, eevee)}, (engine, polls)
    disable()
    assert not hasattr(bpy.types, "FLAKELAB_PT_paint_in_cycles") and not hasattr(bpy.types, "FLAKELAB_PT_paint_in_eevee")
    enable()
    assert hasattr(bpy.types, "FLAKELAB_PT_paint_in_cycles")


def test_import_and_fit(material, measurement):
    obj, mat = material
    assert fit(obj, mat, measurement) == {"FINISHED"}
    paint = json.loads(mat.flakelab.paint_json)
    assert paint["format"] == "flakelab.paint/2"
    # 0.01: the README's η tolerance for a fit at 1 % noise ("The fit"; measured 1.4e-4).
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


def native_calls(action):
    """The native module's functions and methods called while `action()` runs: every crossing,
    whichever path the add-on takes (a profile hook sees each call of a built-in)."""
    from flakelab import _native

    calls = []

    def hook(frame, event, arg):
        if event == "c_call":
            owner = getattr(arg, "__self__", None)
            if getattr(arg, "__module__", None) == "flakelab._native" or owner is _native or type(owner).__module__ == "flakelab._native":
                calls.append(getattr(arg, "__name__", repr(arg)))

    sys.setprofile(hook)
    try:
        action()
    finally:
        sys.setprofile(None)
    return calls


def test_a_slider_move_calls_the_native_module_once(material):
    obj, mat = material
    with bpy.context.temp_override(object=obj, active_object=obj, material=mat):
        calls = native_calls(lambda: bpy.ops.flakelab.load_preset(preset="blue-metallic"))
    # One call for the preset's state; the table's axes are read once per session, at the first tree built.
    assert [c for c in calls if c != "table_axes"] == ["preset_state"] and calls.count("table_axes") <= 1, calls
    img = next(i for i in bpy.data.images if i.name.startswith("Flakelab LUT "))
    before = list(img.pixels[:])
    calls = native_calls(lambda: setattr(mat.flakelab, "glitter_spread", 6.0))
    assert calls == ["paint_state"], calls
    paint = json.loads(mat.flakelab.paint_json)
    assert paint["attributes"]["glitter_spread"] == pytest.approx(6.0, abs=1e-12)  # 6.0 is exact in float32 (measured 8.9e-16; was 1e-6)
    # What the one call returned reached the material, the readings and the ranges.
    w, h, pixels = flakelab._native.material_table(mat.flakelab.paint_json)
    assert list(img.pixels[:]) == pytest.approx(pixels, abs=0) and list(img.pixels[:]) != before  # float32 both: equal
    assert json.loads(mat.flakelab.readings_json) == flakelab.measure(paint)
    assert json.loads(mat.flakelab.design_json)["ranges"]["glitter_spread"]["lo"] <= 6.0
    # A typed value beyond what any paint allows is clamped by the slider itself, as a drag is
    # (hue 400° → 360°), and then moves like any value: one call, no error.
    calls = native_calls(lambda: setattr(mat.flakelab, "shade_hue", 400.0))
    assert calls == ["paint_state"], calls
    assert mat.flakelab.last_error == "" and mat.flakelab.shade_hue <= 360.0
    hue = json.loads(mat.flakelab.paint_json)["attributes"]["shade_hue"]
    assert min(hue, 360.0 - hue) == pytest.approx(0.0, abs=1e-9), hue  # 360° is 0° (measured 1.5e-14; was 0.5)
    # The sparkle checkbox switches the node tree only: no call at all.
    assert native_calls(lambda: setattr(mat.flakelab, "sparkle", True)) == []
    assert [g.inputs["Sparkle"].default_value for g in closure_groups(mat)] == [1.0, 1.0]


class RecordingLayout:
    """Stands in for the panel's layout and records every text the panel would show."""

    def __init__(self):
        self.texts, self.alert, self.bars = [], False, []

    def label(self, text="", icon="NONE"):
        self.texts.append(text)

    def progress(self, text="", factor=0.0, type="BAR"):
        self.texts.append(text)
        self.bars.append((text, factor))

    def split(self, factor=0.0, align=False):
        return self

    def box(self):
        return self

    row = column = lambda self, align=False: self

    def operator(self, *args, **kwargs):
        return types.SimpleNamespace()

    def panel(self, idname, default_closed=False):
        return self, self  # every section unfolded: all its text recorded

    def prop(self, *args, **kwargs):
        pass

    operator_menu_enum = prop_search = template_icon = prop


def panel_layout(mat):
    from bl_ext.flakelab_src.flakelab import panels

    layout = RecordingLayout()
    ctx = types.SimpleNamespace(material=mat, scene=bpy.context.scene, region=None, preferences=None)
    panels.FLAKELAB_PT_paint.draw(types.SimpleNamespace(layout=layout), ctx)
    return layout


def panel_texts(mat):
    return " ".join(panel_layout(mat).texts)


def tree_of(mat):
    img = next(i for i in bpy.data.images if i.name == "Flakelab LUT " + mat.name)
    return [n.bl_idname for n in tree_nodes(mat)], list(img.pixels[:])


@pytest.mark.parametrize(
    "edit, words",
    [
        (lambda t: t[:200], "not valid JSON"),
        (lambda t: t.replace("flakelab.paint/2", "flakelab.paint/9"), "format is 'flakelab.paint/9'"),
    ],
    ids=["broken-json", "another-version"],
)
def test_a_hand_edited_stored_paint_is_a_message_and_touches_nothing(material, edit, words):
    obj, mat = material
    other = bpy.data.materials.new("Other paint")
    for m in (mat, other):
        with bpy.context.temp_override(object=obj, active_object=obj, material=m):
            assert bpy.ops.flakelab.load_preset(preset="gold-metallic") == {"FINISHED"}
    trees, other_text = (tree_of(mat), tree_of(other)), other.flakelab.paint_json
    mat.flakelab.paint_json = edit(mat.flakelab.paint_json)
    shown = panel_texts(mat)
    assert "The stored paint is invalid" in shown and words in shown and "'Paint'" in shown, shown
    # A slider move on it says why and changes nothing; the other material is untouched.
    mat.flakelab.glitter_spread = 7.0
    assert words in mat.flakelab.last_error
    assert (tree_of(mat), tree_of(other)) == trees and other.flakelab.paint_json == other_text
    assert "Readings" in panel_texts(other)


def test_a_stored_paint_outside_the_limits_loads_projected(material):
    obj, mat = material
    wide = flakelab.paint_from_effective("wide", (0.30, 0.08, 0.05), (0.20, 0.12, 0.05), 30.0, 1.5, 0.05)
    mat.flakelab.paint_json = json.dumps(wide)  # edited by hand: √δ 30° is beyond the 25° limit
    shown = panel_texts(mat)
    assert "Readings" in shown and "The stored paint is invalid" not in shown, shown
    from bl_ext.flakelab_src.flakelab import paint as paint_ops

    st = paint_ops.state_of(mat)
    assert [b["parameter"] for b in st.report["projected"]] == ["delta"], st.report["projected"]
    delta_hi = next(lim["hi"] for lim in flakelab.limits() if lim["parameter"] == "delta")
    assert st.ranges["glitter_spread"]["hi"] == pytest.approx(math.degrees(math.sqrt(delta_hi)), rel=1e-9)  # float64 solve (measured 2.9e-12)


def test_the_panel_says_limits_and_fit_quality_in_words(material, measurement):
    obj, mat = material
    assert fit(obj, mat, measurement) == {"FINISHED"}
    shown = panel_texts(mat)
    assert "Fit: excellent RMS log error 0.010, worst at" in shown, shown  # 1 % noise on the paper's grid: the section's title, then its first line
    # The paint maker's terms: the binder index, the flakes' size and loading, the base coat.
    assert "Clear binder: refractive index 1.50" in shown and "16 µm across, 9.43e+04 per mm³" in shown, shown
    assert "feasible 15.63 – 32.16 µm" in shown and "feasible 0.2292 – 20.05°" in shown, shown
    before = panel_texts(mat).split(" ")
    mat.flakelab.glitter_spread = 40.0  # beyond the 25° limit of flake orientation: clamped there
    shown = panel_texts(mat)
    after = shown.split(" ")
    # Every slider keeps its lines: the last range line is the same number of words down.
    last = lambda words: max(i for i, w in enumerate(words) if w == "feasible")  # noqa: E731
    assert last(before) == last(after), (before, after)
    assert "Glitter Spread stopped: the flakes cannot be more disordered: 25° of spread is a poorly oriented spray" in shown, shown
    # The reason sits below every slider (each slider keeps its one line), so no row moves.
    assert shown.index("stopped: the flakes") > shown.rindex("feasible"), shown
    assert "delta" not in shown.split("Readings")[0], shown


def test_the_material_takes_the_paints_name_and_survives_a_rename(material):
    obj, mat = material
    default = bpy.data.materials.new("Material")  # Blender's name for a new material
    obj.data.materials.append(default)
    for m in (mat, default):
        with bpy.context.temp_override(object=obj, active_object=obj, material=m):
            assert bpy.ops.flakelab.load_preset(preset="red-metallic") == {"FINISHED"}
    assert mat.name == "Paint" and default.name == "Flakelab red-metallic"
    # The user renames it; a slider move still reaches the image its tree reads.
    default.name = "Hood paint"
    img = next(n.image for n in tree_nodes(default) if n.bl_idname == "ShaderNodeTexImage")
    before = list(img.pixels[:])
    default.flakelab.glitter_spread = 9.0
    assert img.name == "Flakelab LUT Hood paint" and list(img.pixels[:]) != before
    assert next(n.image for n in tree_nodes(default) if n.bl_idname == "ShaderNodeTexImage") == img


def test_the_sparkle_parameters_are_no_editable_numbers(material):
    obj, mat = material
    with bpy.context.temp_override(object=obj, active_object=obj, material=mat):
        bpy.ops.flakelab.load_preset(preset="silver-metallic")
    grp = closure_groups(mat)[0]
    hidden = {i.name for i in grp.node_tree.interface.items_tree if getattr(i, "in_out", "") == "INPUT" and i.hide_value}
    assert hidden == {"Sparkle", "Cell Scale", "Flake Radius", "Coverage", "Glint", "View"}, hidden
    mat.flakelab.sparkle = True  # still driven from the paint state, in both engines' closures
    # The core's sparkle parameters of this paint, in float32 sockets (1e-6; was: Cell Scale > 1000).
    want = json.loads(flakelab._native.material_sparkle(mat.flakelab.paint_json))
    for grp in closure_groups(mat):
        got = [grp.inputs[k].default_value for k in ("Sparkle", "Cell Scale", "Flake Radius", "Coverage", "Glint")]
        assert got == pytest.approx([1.0, want["cells_per_m"], want["radius_cells"], want["coverage"], want["glint"]], rel=1e-6), grp.name


def test_each_engine_reads_the_table_with_its_own_view_direction(material):
    """Cycles' output reads Geometry → Incoming; EEVEE's the camera's view vector in world space
    (EEVEE's Incoming is wrong under an orthographic camera: the paint rendered black there)."""
    obj, mat = material
    with bpy.context.temp_override(object=obj, active_object=obj, material=mat):
        bpy.ops.flakelab.load_preset(preset="blue-metallic")
    outs = {n.target: n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"}
    assert set(outs) == {"CYCLES", "EEVEE"}, outs
    assert outs["CYCLES"].is_active_output

    def upstream(sock):
        return sock.links[0].from_node

    for target, source in (("CYCLES", "ShaderNodeNewGeometry"), ("EEVEE", "ShaderNodeCameraData")):
        link = outs[target].inputs["Surface"].links[0]
        inner = link.from_node.node_tree
        k = list(link.from_node.outputs).index(link.from_socket)
        grp = upstream(next(n for n in inner.nodes if n.bl_idname == "NodeGroupOutput").inputs[k])
        assert grp.type == "GROUP" and grp.node_tree.name == "Flakelab Paint Closures", (target, grp.bl_idname)
        node = upstream(grp.inputs["View"])
        while node.bl_idname in ("ShaderNodeVectorMath", "ShaderNodeVectorTransform"):
            node = upstream(node.inputs[0])
        assert node.bl_idname == source, (target, node.bl_idname)
        # The table's column: cos ϑ from the same view direction as the closures.
        reads = [n for n in inner.nodes if n.bl_idname == "ShaderNodeVectorMath" and n.operation == "DOT_PRODUCT"
                 and n.inputs[1].links and n.inputs[1].links[0].from_socket == grp.inputs["View"].links[0].from_socket]
        assert len(reads) == 1, (target, len(reads))


def test_the_surface_panel_shows_one_node_and_copies_keep_their_own_table(material):
    """The material's own tree is one group node of no inputs and the two outputs, so Blender's
    Surface panel shows one line, not the closures' sockets. A copy of the material (Blender shares
    node groups and images between copies) gets its own group and table on its first change, and
    the original keeps its look."""
    obj, mat = material
    with bpy.context.temp_override(object=obj, active_object=obj, material=mat):
        bpy.ops.flakelab.load_preset(preset="blue-metallic")
    nodes = sorted(n.bl_idname for n in mat.node_tree.nodes)
    assert nodes == ["ShaderNodeGroup", "ShaderNodeOutputMaterial", "ShaderNodeOutputMaterial"], nodes
    paint_group = next(n for n in mat.node_tree.nodes if n.type == "GROUP")
    assert len(paint_group.inputs) == 0 and paint_group.node_tree.name == "Flakelab Paint · " + mat.name
    from bl_ext.flakelab_src.flakelab import material as material_mod

    img = material_mod.tree_image(mat)
    before = list(img.pixels[:])
    copy = mat.copy()
    obj.data.materials.append(copy)
    with bpy.context.temp_override(object=obj, active_object=obj, material=copy):
        assert bpy.ops.flakelab.load_preset(preset="gold-metallic") == {"FINISHED"}
    assert material_mod.tree_image(copy) != img and material_mod.tree_image(mat) == img
    assert list(img.pixels[:]) == before, "the original's table changed with its copy's paint"
    assert next(n for n in copy.node_tree.nodes if n.type == "GROUP").node_tree != paint_group.node_tree
    # The original, changed after the copy, keeps the copy's look too.
    copy_pixels = list(material_mod.tree_image(copy).pixels[:])
    mat.flakelab.glitter_spread = 9.0
    assert list(material_mod.tree_image(copy).pixels[:]) == copy_pixels
    assert list(material_mod.tree_image(mat).pixels[:]) != before


def test_an_older_single_output_tree_is_rebuilt(material):
    """A material saved by a Flakelab whose tree held the closures itself, with one output (no
    EEVEE branch), is rebuilt on the next paint change into the paint group with both outputs."""
    obj, mat = material
    with bpy.context.temp_override(object=obj, active_object=obj, material=mat):
        bpy.ops.flakelab.load_preset(preset="silver-metallic")
    nt = mat.node_tree
    nt.nodes.remove(next(n for n in nt.nodes if n.bl_idname == "ShaderNodeOutputMaterial" and n.target == "EEVEE"))
    paint_group = next(n for n in nt.nodes if n.type == "GROUP")
    closures = nt.nodes.new("ShaderNodeGroup")  # the older layout: the closures in the material's tree
    closures.node_tree = bpy.data.node_groups["Flakelab Paint Closures"]
    nt.nodes.remove(paint_group)
    with bpy.context.temp_override(object=obj, active_object=obj, material=mat):
        bpy.ops.flakelab.load_preset(preset="gold-metallic")
    assert sorted(n.target for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial") == ["CYCLES", "EEVEE"]
    assert len(closure_groups(mat)) == 2 and all(n.inputs["View"].is_linked for n in closure_groups(mat))


def test_an_older_closures_group_stays_with_the_materials_that_use_it(material):
    """A .blend of an older Flakelab with two paint materials: changing one paint builds this
    version's closures for it, and the other material keeps its older group with every link into
    it (rebuilt in place, Blender would drop them and the other paint render grey), until its own
    paint changes."""
    from bl_ext.flakelab_src.flakelab import material as material_mod

    obj, mat = material
    other = bpy.data.materials.new("Other")
    obj.data.materials.append(other)
    for m, preset in ((mat, "silver-metallic"), (other, "gold-metallic")):
        with bpy.context.temp_override(object=obj, active_object=obj, material=m):
            bpy.ops.flakelab.load_preset(preset=preset)
    old = bpy.data.node_groups["Flakelab Paint Closures"]
    old["flakelab_version"] = material_mod.GROUP_VERSION - 1  # as an older Flakelab saved it
    linked = sorted((n.name, s.identifier) for n in closure_groups(other) for s in n.inputs if s.is_linked)
    assert len(linked) >= 2 * 8, linked
    with bpy.context.temp_override(object=obj, active_object=obj, material=mat):
        bpy.ops.flakelab.load_preset(preset="blue-metallic")
    assert all(n.node_tree.get("flakelab_version") == material_mod.GROUP_VERSION and n.node_tree != old for n in closure_groups(mat))
    assert all(n.node_tree == old for n in closure_groups(other))
    assert sorted((n.name, s.identifier) for n in closure_groups(other) for s in n.inputs if s.is_linked) == linked
    with bpy.context.temp_override(object=obj, active_object=obj, material=other):
        bpy.ops.flakelab.load_preset(preset="white-pearl")
    assert all(n.node_tree.get("flakelab_version") == material_mod.GROUP_VERSION for n in closure_groups(other))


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


def test_colours_are_picked_in_blender_s_picker_and_the_readings_are_a_flop_strip(material):
    """The shade and glitter swatches are the HSL attributes as linear RGB (colorsys's HLS, the
    same convention as the core's `rgb_to_hsl`); picking a colour is one design move of all three
    attributes, one call of the core; the flop strip holds each aspecular reading's colour."""
    import colorsys

    obj, mat = material
    with bpy.context.temp_override(object=obj, active_object=obj, material=mat):
        assert bpy.ops.flakelab.load_preset(preset="blue-metallic") == {"FINISHED"}
    a = json.loads(mat.flakelab.paint_json)["attributes"]
    want = colorsys.hls_to_rgb(a["shade_hue"] / 360.0, a["shade_lightness"], a["shade_saturation"])
    assert tuple(mat.flakelab.shade_colour) == pytest.approx(want, abs=1e-6)  # float32 storage (measured 3.2e-10)
    # A darker, greener shade picked: hue, saturation and lightness move together.
    pick = (0.02, 0.05, 0.03)
    calls = native_calls(lambda: setattr(mat.flakelab, "shade_colour", pick))
    assert calls == ["paint_state"], calls
    h, lum, s = colorsys.rgb_to_hls(*pick)
    a = json.loads(mat.flakelab.paint_json)["attributes"]
    # 1e-5: the picked colour is stored in float32 before the HSL (measured 1.2e-6 on the hue's 360).
    assert (a["shade_hue"], a["shade_saturation"], a["shade_lightness"]) == pytest.approx((360.0 * h, s, lum), abs=1e-5)
    # The glitter's lightness is its intensity; the other attributes stay.
    spread = a["glitter_spread"]
    mat.flakelab.glitter_colour = colorsys.hls_to_rgb(0.6, 0.12, 0.4)
    a = json.loads(mat.flakelab.paint_json)["attributes"]
    assert (a["glitter_hue"], a["glitter_saturation"], a["glitter_intensity"]) == pytest.approx((216.0, 0.4, 0.12), abs=1e-5)  # as above (measured 9.3e-7)
    assert a["glitter_spread"] == pytest.approx(spread, abs=1e-9)  # kept (measured: equal)
    readings = json.loads(mat.flakelab.readings_json)["multi_angle"]
    for k, r in enumerate(readings):
        # 1e-6: float32 swatches (measured 4.4e-8).
        assert tuple(getattr(mat.flakelab, f"flop_{k}")) == pytest.approx([max(v, 0.0) for v in r["reflectance"]], rel=1e-6)


@pytest.mark.parametrize("preset, scale", [("silver-metallic", 160.0), ("solid-yellow", 100.0)])
def test_the_readings_plot_l_star_against_the_angle_in_the_panel(material, preset, scale):
    """The Readings section's small plot: a bar per aspecular angle whose length is that reading's
    L* over one axis (0 – 100, or up in steps of 20 where a metallic's L* passes 100: the silver's
    157 at −15°), labelled with the L*."""
    obj, mat = material
    with bpy.context.temp_override(object=obj, active_object=obj, material=mat):
        assert bpy.ops.flakelab.load_preset(preset=preset) == {"FINISHED"}
    readings = json.loads(mat.flakelab.readings_json)["multi_angle"]
    layout = panel_layout(mat)
    assert f"L* against the aspecular angle (bars 0 – {scale:.0f})" in layout.texts
    # One bar per reading, in the readings' order, at L*/scale (the text rounds L* to a unit).
    assert [t for t, _ in layout.bars] == [f"L* {r['lab']['l']:.0f}" for r in readings]
    assert [f for _, f in layout.bars] == pytest.approx([r["lab"]["l"] / scale for r in readings], abs=1e-12)
    assert max(f for _, f in layout.bars) <= 1.0


def test_the_readings_and_the_fit_are_shown_as_plots(material, measurement):
    """Show L* Plot and Show Fit Plot write the core's plots (plotters, png) and load them as
    images; a preset has no measurement to plot its fit against, and says so."""
    obj, mat = material
    assert fit(obj, mat, measurement) == {"FINISHED"}
    with bpy.context.temp_override(object=obj, active_object=obj, material=mat):
        assert bpy.ops.flakelab.show_plot(which="READINGS") == {"FINISHED"}
        assert bpy.ops.flakelab.show_plot(which="FIT") == {"FINISHED"}
    sizes = {os.path.basename(i.filepath): tuple(i.size) for i in bpy.data.images if i.filepath}
    stem = mat.name.replace(" ", "_")
    assert sizes[f"{stem}_readings.png"] == (480, 300) and sizes[f"{stem}_fit.png"] == (1080, 460), sizes
    with bpy.context.temp_override(object=obj, active_object=obj, material=mat):
        assert bpy.ops.flakelab.load_preset(preset="gold-metallic") == {"FINISHED"}
        with pytest.raises(RuntimeError, match="no measurement to plot the fit against: the paint came from preset:gold-metallic"):
            bpy.ops.flakelab.show_plot(which="FIT")


def test_a_refused_action_is_said_below_the_sliders(material):
    """The "Not done" box sits under the Appearance sliders, not above them: when it comes or goes,
    nothing under the mouse moves (it used to push the panel three rows down from the top)."""
    obj, mat = material
    with bpy.context.temp_override(object=obj, active_object=obj, material=mat):
        assert bpy.ops.flakelab.load_preset(preset="blue-metallic") == {"FINISHED"}
    mat.flakelab.last_error = "an action the core refused"
    shown = panel_texts(mat)
    last_slider = shown.rindex("feasible")
    assert last_slider < shown.index("Not done; the paint was kept as it was: an action the core refused") < shown.index("Readings"), shown
