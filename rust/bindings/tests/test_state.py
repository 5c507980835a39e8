"""PaintState: one call of the native module per user action, holding what the separate calls
(design, measure, material_table, material_sparkle) give — the same values, not recomputed ones."""

import array
import json
import math

import pytest

import flakelab
from flakelab import _native


@pytest.fixture(scope="module")
def silver():
    return flakelab.PaintState.of_preset("silver-metallic")


def test_a_preset_state_is_what_the_separate_calls_give(silver):
    text = _native.preset("silver-metallic")
    assert silver.text == text
    _, report = _native.design(text, [])
    assert silver.report == json.loads(report)
    assert silver.readings == json.loads(_native.measure(text))
    w, h, pixels = _native.material_table(text)
    assert (silver.table["width"], silver.table["height"]) == (w, h) == (32, 8)
    got = array.array("f", silver.table["pixels"])
    assert len(got) == w * h * 4
    assert list(got) == list(array.array("f", pixels))  # the same f32 values, bit for bit
    assert silver.sparkle == json.loads(_native.material_sparkle(text))
    assert silver.sparkle_error is None and silver.design_error is None
    assert silver.paint["name"] == json.loads(text)["name"]


def test_a_move_is_the_design_move(silver):
    moved = silver.moved([("glitter_spread", 6.0)])
    text, report = _native.design(silver.text, ["glitter_spread=6.0"])
    assert moved.text == text
    assert moved.report == json.loads(report)
    assert moved.attributes["glitter_spread"] == pytest.approx(6.0, abs=1e-9)  # 1e-9: float64 solve (measured 0)
    assert moved.readings == json.loads(_native.measure(text))
    # The state moved from is unchanged (a move makes a new state).
    assert silver.attributes["glitter_spread"] != pytest.approx(6.0, abs=1e-3)  # silver's own spread is 3.48° (2.52 away)


@pytest.mark.parametrize(
    "move, words",
    [
        (("shade_hue", 400.0), "shade_hue"),
        (("shade_hue", math.nan), "not a finite number"),
        (("sparkle", 1.0), "unknown attribute"),
    ],
)
def test_a_refused_move_says_why_and_changes_nothing(silver, move, words):
    before = silver.text
    with pytest.raises(flakelab.ParameterError, match=words):
        silver.moved([move])
    assert silver.text == before


def test_a_fit_state_is_the_fitted_paint(tmp_path):
    paint = flakelab.paint_from_effective("ref", (0.30, 0.08, 0.05), (0.20, 0.12, 0.05), 6.0, 1.5, 0.05)
    meas = tmp_path / "m.csv"
    flakelab.write_paper_grid(paint, meas, noise=0.0)
    st = flakelab.PaintState.of_fit(meas)
    assert st.text == _native.fit_file(str(meas))
    # 1e-9: a noise-free grid fits back to the solver's convergence (measured 1.6e-14; was 0.01).
    assert st.paint["effective"]["eta"] == pytest.approx(1.5, abs=1e-9)
    assert st.report is not None and set(st.ranges) == {n for n, _ in flakelab.attribute_names()}


def test_a_paint_without_composition_has_a_state_that_says_why():
    # R_eff at 0.49 with a dark a_eff: the translucent flakes' Eq. 5 needs a substrate a > 1.
    paint = flakelab.paint_from_effective("bright", (0.9, 0.9, 0.9), (0.49, 0.49, 0.49), 6.0, 1.5, 0.05)
    if paint.get("composition"):
        pytest.skip("this paint has a composition")  # pragma: no cover (documents the premise)
    st = flakelab.PaintState.of_text(json.dumps(paint))
    assert st.report is None and "no composition" in st.design_error
    assert st.sparkle is None and "no composition" in st.sparkle_error
    assert st.ranges == {}
    # The readings are still made: X-Rite's flop index of its own L* (measured 4.87; was > 0).
    ls = {a["aspecular_deg"]: a["lab"]["l"] for a in st.readings["multi_angle"]}
    assert st.readings["flop_index"] == pytest.approx(2.69 * (ls[15] - ls[110]) ** 1.11 / ls[45] ** 0.86, rel=1e-12)  # float64
    assert st.readings == flakelab.measure(paint)


def test_the_attribute_table_is_the_attribute_list():
    table = flakelab.attribute_table()
    assert [(a["name"], a["unit"]) for a in table] == flakelab.attribute_names()
    for a in table:
        assert a["slider_min"] < a["slider_max"], a
        assert a["label"] and len(a["description"]) > 20, a
    hue = next(a for a in table if a["name"] == "shade_hue")
    assert (hue["symbol"], hue["slider_min"], hue["slider_max"], hue["min"], hue["max"]) == ("°", 0.0, 360.0, 0.0, 360.0)
    for a in table:  # the slider's default span lies within what any paint allows
        assert a["min"] <= a["slider_min"] < a["slider_max"] <= a["max"], a


def test_the_table_axes_read_texel_centres():
    ax = flakelab.table_axes()
    w, h = ax["width"], ax["height"]
    assert ax["rows"] == ["gloss", "flake", "broad", "shade", "roughness", "anisotropy", "sharp", "sharp_roughness"] and h == 8
    # cos ϑ = 0 reads the first texel's centre, cos ϑ = 1 the last one's (1e-15: float64 of
    # (k + 0.5)/n, measured equal).
    assert ax["u_offset"] == pytest.approx(0.5 / w, abs=1e-15)
    assert ax["u_scale"] + ax["u_offset"] == pytest.approx(1 - 0.5 / w, abs=1e-15)
    assert ax["column_cos"][0] == 0.0 and ax["column_cos"][-1] == 1.0 and len(ax["column_cos"]) == w
    assert ax["row_v"] == pytest.approx([(r + 0.5) / h for r in range(h)], abs=1e-15)
