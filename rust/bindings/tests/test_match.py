"""`python -m flakelab match` (README "Match a target"): a target's readings met by a paint
inside the limits, checked through `measure --at` (the file comparison, not the matcher's own
numbers); bad input exits 2 with one line naming the file and writes nothing."""

import json
import subprocess
import sys

import flakelab


def cli(*args):
    return subprocess.run([sys.executable, "-m", "flakelab", *args], capture_output=True, text=True)


def one_line(r, *needles):
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    for n in needles:
        assert n in lines[0], (n, lines[0])


def variant(tmp_path):
    """The silver preset with moved attributes (inside the limits), and its MA-T12 readings CSV."""
    paint, report = flakelab.design(flakelab.preset("silver-metallic"), ["shade_hsl=200,0.3,0.25", "glitter_spread=5"])
    assert all(m["binding"] is None for m in report["moves"])
    path = tmp_path / "variant.json"
    flakelab.write_paint(paint, path)
    readings = tmp_path / "variant.csv"
    assert cli("measure", str(path), "--geometries", "ma-t12", "--csv", str(readings)).returncode == 0
    return path, readings


def test_match_meets_a_variant_of_the_start_at_every_geometry(tmp_path):
    path, readings = variant(tmp_path)
    before = json.loads(cli("measure", "preset:silver-metallic", "--at", str(readings), "--json").stdout)
    assert before["max_delta_e00"] > 5.0  # far from the start (measured 28.9)
    for target in (path, readings):
        out = tmp_path / f"matched-{target.suffix[1:]}.json"
        r = cli("match", str(target), "--from", "preset:silver-metallic", "-o", str(out))
        assert r.returncode == 0, r.stderr
        assert "ΔE00 total" in r.stdout and "45as15" in r.stdout and f"wrote {out}" in r.stdout, r.stdout
        after = json.loads(cli("measure", str(out), "--at", str(readings), "--json").stdout)
        # 1e-3: the README measures max ΔE00 0.0001 for this match (measured here 1.6e-4; was 0.5).
        assert after["max_delta_e00"] <= 1e-3, after
        paint = json.loads(out.read_text())
        assert paint["design"][0].startswith("matched to"), paint["design"]
        assert paint["provenance"]["input"] == str(target)


def test_without_from_the_better_of_the_readings_fit_and_the_nearest_preset(tmp_path):
    _, readings = variant(tmp_path)
    out = tmp_path / "m.json"
    r = cli("match", str(readings), "-o", str(out))
    assert r.returncode == 0, r.stderr
    paint = json.loads(out.read_text())
    assert any(" from the fit from the readings" in d or " from preset:" in d for d in paint["design"]), paint["design"]
    # The fit holds η = 1.5 where the variant has the preset's 1.40; a preset of its family meets it.
    after = json.loads(cli("measure", str(out), "--at", str(readings), "--json").stdout)
    # 1e-3: as from the start (measured 1.6e-4; was 0.5).
    assert after["max_delta_e00"] <= 1e-3, (after, paint["design"])


def test_a_target_outside_the_limits_names_the_limit(tmp_path):
    # A base far lighter than rutile white allows: a_eff that needs a > 0.95.
    white = flakelab.paint_from_effective("white", (1.0, 1.0, 1.0), (0.2, 0.2, 0.2), 6.0, 1.4, 0.02)
    path = tmp_path / "white.json"
    flakelab.write_paint(white, path)
    out = tmp_path / "m.json"
    r = cli("match", str(path), "--from", "preset:silver-metallic", "-o", str(out))
    assert r.returncode == 0, r.stderr
    assert "limit: the base cannot be lighter" in r.stdout, r.stdout


def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path):
    good, readings = variant(tmp_path)
    out = tmp_path / "out.json"
    bad = tmp_path / "bad.csv"
    bad.write_text("geometry,r,g,b\n45as15,0.1,x,0.2\n")
    one_line(cli("match", str(bad), "-o", str(out)), str(bad), ":2", "not a number")
    broken = tmp_path / "broken.json"
    broken.write_text('{"format": "flakelab.paint/2", "name": ')
    one_line(cli("match", str(broken), "-o", str(out)), str(broken), "not valid JSON")
    one_line(cli("match", str(readings), "--from", "preset:no-such", "-o", str(out)), "no such preset")
    missing = tmp_path / "missing.json"
    one_line(cli("match", str(readings), "--from", str(missing), "-o", str(out)), str(missing))
    one_line(cli("match", str(good), "--geometries", "ma-t99", "-o", str(out)), str(good), "ma-t99")
    one_line(cli("match", str(tmp_path / "absent.cxf"), "-o", str(out)), "absent.cxf")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv", "broken.json", "variant.csv", "variant.json"]
