"""`python -m flakelab design | presets` and the design API: moves, limits, presets,
bad input (exit 2, one line naming what is wrong, nothing written)."""

import json
import os
import subprocess
import sys

import pytest

import flakelab

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.abspath(os.path.join(HERE, "..", "..", ".."))


def run(*args):
    return subprocess.run([sys.executable, "-m", "flakelab", *args], capture_output=True, text=True)


def test_design_cli_moves_one_attribute_and_keeps_the_others(tmp_path):
    out = tmp_path / "new.json"
    r = run("design", "preset:silver-metallic", "--set", "glitter_spread=6", "-o", str(out))
    assert r.returncode == 0, r.stderr
    assert "glitter_spread" in r.stdout and "→ 6" in r.stdout and "feasible now" in r.stdout
    new = json.loads(out.read_text())
    old = flakelab.preset("silver-metallic")
    assert new["attributes"]["glitter_spread"] == pytest.approx(6.0, rel=1e-12)  # 1e-12: float64 (measured 1.5e-16)
    for k, v in old["attributes"].items():
        if k != "glitter_spread":
            # 1e-9: the README's "keeps every other one (tested to 1e-6)", here tighter (measured
            # 2.6e-16 relative, 4.6e-13 absolute on the hue's 360).
            assert new["attributes"][k] == pytest.approx(v, rel=1e-9, abs=1e-12), k
    assert new["design"] and new["fit"] is None  # the history is kept, the old fit report is not


def test_design_cli_reports_the_binding_limit(tmp_path):
    out = tmp_path / "new.json"
    r = run("design", "preset:silver-metallic", "--set", "shade_hsl=210,0.5,0.2", "--set", "glitter_intensity=0.95", "-o", str(out))
    assert r.returncode == 0, r.stderr
    assert "stopped by the upper limit of flake_reflectance" in r.stdout, r.stdout
    new = json.loads(out.read_text())
    a = new["attributes"]
    # 1e-9: the attributes solved back from the paint (measured 4.4e-16).
    assert (a["shade_hue"], a["shade_saturation"], a["shade_lightness"]) == pytest.approx((210, 0.5, 0.2), rel=1e-9)
    # Stopped below the asked 0.95 (measured 0.5607), where a flake reflectance reaches its limit.
    assert a["glitter_intensity"] < 0.95
    limit = {l["parameter"]: l for l in flakelab.limits()}
    # 1e-9: the stop is solved to the limit (measured 2.0e-12).
    assert max(new["composition"]["flake_reflectance"]) == pytest.approx(limit["flake_reflectance"]["hi"], rel=1e-9)


def test_the_api_shows_every_feasible_range():
    paint, report = flakelab.design(flakelab.preset("blue-metallic"), [])
    assert set(report["ranges"]) == {n for n, _ in flakelab.attribute_names()}
    for name, r in report["ranges"].items():
        assert r["lo"] <= report["attributes"][name] <= r["hi"], name
    assert report["ranges"]["glitter_spread"]["hi_binding"]["parameter"] == "delta"


@pytest.mark.parametrize(
    "sets, why",
    [
        (["sparkle=3"], "unknown attribute"),
        (["glitter_spread"], "expected NAME=VALUE"),
        (["glitter_spread=wide"], "'wide' is not a number"),
        (["shade_hsl=210,0.5"], "takes three numbers"),
        (["shade_saturation=1.5"], "must lie in [0, 1]"),
        (["gloss_spread=-2"], "must lie in"),
        (["glitter_spread=nan"], "not a finite number"),
    ],
)
def test_design_bad_input_exits_2_and_writes_nothing(sets, why, tmp_path):
    out = tmp_path / "new.json"
    args = ["design", "preset:gold-metallic", "-o", str(out)]
    for s in sets:
        args += ["--set", s]
    r = run(*args)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert why in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not out.exists()


def test_design_of_a_paint_of_another_format_version(tmp_path):
    paint = flakelab.preset("white-pearl")
    paint["format"] = "flakelab.paint/3"
    src = tmp_path / "future.json"
    src.write_text(json.dumps(paint))
    out = tmp_path / "new.json"
    r = run("design", str(src), "--set", "glitter_spread=6", "-o", str(out))
    assert r.returncode == 2 and "flakelab.paint/3" in r.stderr and str(src) in r.stderr, r.stderr
    assert not out.exists()


def test_unknown_preset_names_the_known_ones():
    r = run("presets", "chartreuse")
    assert r.returncode == 2 and "silver-metallic" in r.stderr


def test_presets_list_and_write(tmp_path):
    r = run("presets")
    assert r.returncode == 0
    for n in flakelab.preset_names():
        assert n in r.stdout
    out = tmp_path / "p.json"
    assert run("presets", "red-metallic", "-o", str(out)).returncode == 0
    assert json.loads(out.read_text())["name"] == "red-metallic"


def test_a_fitted_paint_outside_the_limits_is_projected(tmp_path):
    # A fit with a free η: the design starts from the nearest manufacturable paint and says so.
    p = flakelab.paint_from_effective("low-eta", (0.2, 0.1, 0.05), (0.1, 0.1, 0.1), 5.0, 1.24, 0.02)
    new, report = flakelab.design(p, ["glitter_spread=7"])
    assert [b["parameter"] for b in report["projected"]] == ["eta"]
    assert new["effective"]["eta"] == 1.4
    assert new["design"][0].startswith("projected into the limits: eta")


def test_presets_are_what_the_generator_makes():
    """The committed presets are the fits of the published paints (regenerated here)."""
    script = os.path.join(ROOT, "rust", "core", "presets", "make_presets.py")
    r = subprocess.run([sys.executable, script, "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
