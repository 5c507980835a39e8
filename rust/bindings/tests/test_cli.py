"""The `flakelab` package and `python -m flakelab` on real files: round trips, bad input.

Each bad input must give exit status 2, one line on stderr naming the file (and line or byte)
and the reason, no traceback, and no output file.
"""

import csv
import hashlib
import json
import math
import os
import subprocess
import sys

import pytest

import flakelab

REF = dict(name="ref", a_eff=(0.30, 0.08, 0.05), r_eff=(0.20, 0.12, 0.05), spread_deg=6.0, eta=1.5, w=0.05)
HEADER = "sigma_deg,theta_deg,phi_deg,r,g,b\n"


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "flakelab", *args], capture_output=True, text=True, cwd=cwd)


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    d = tmp_path_factory.mktemp("sample")
    ref = flakelab.paint_from_effective(**REF)
    path = d / "meas.csv"
    n = flakelab.write_paper_grid(ref, path, noise=0.01, seed=7)
    assert n == 733  # 980 grid directions less σ = 90 and those below the horizon
    return path


def assert_fit_tolerances(e):
    """The README's fixed tolerances for a fit of REF at 1 % noise on the paper's grid ("The fit"):
    a_eff and R_eff 3 % or 0.003, δ and w 5 %, η 0.01 — the claim, kept as stated (measured at
    seeds 7 and 2004: a_eff/R_eff 1.6e-4 absolute, δ 2.6e-4 and w 1.6e-4 relative, η 2.4e-4)."""
    for k in ("a_eff", "r_eff"):
        for c in range(3):
            assert abs(e[k][c] - REF[k][c]) <= max(0.03 * REF[k][c], 0.003), (k, c, e[k][c])
    assert e["delta"] == pytest.approx(math.radians(REF["spread_deg"]) ** 2, rel=0.05)
    assert e["w"] == pytest.approx(REF["w"], rel=0.05) and e["eta"] == pytest.approx(REF["eta"], abs=0.01)


def directions(sigma_deg, theta_deg, phi_deg):
    """The paper's grid angles (degrees) as unit vectors wi, wo (the CSV's convention)."""
    s, t, p = (math.radians(x) for x in (sigma_deg, theta_deg, phi_deg))
    wi = (math.sin(s), 0.0, math.cos(s))
    wo = (-math.cos(t) * math.sin(s) + math.sin(t) * math.cos(p) * math.cos(s), math.sin(t) * math.sin(p),
          math.cos(t) * math.cos(s) + math.sin(t) * math.cos(p) * math.sin(s))
    return wi, wo


def test_fresnel_closed_forms_through_the_binding():
    # 1e-15: float64 rounding of ((1.5 − 1)/(1.5 + 1))² (measured 7e-18).
    assert flakelab.fresnel(1.0, 1.5) == pytest.approx(0.04, abs=1e-15)
    # 5e-5: the README's F(1.45) ≈ 0.5645 has four decimals (measured 2.7e-6; was 5e-4).
    assert flakelab.average_fresnel(1.45) == pytest.approx(0.5645, abs=5e-5)


def test_fit_then_eval_round_trip(sample, tmp_path):
    out = tmp_path / "paint.json"
    r = run("fit", str(sample), "-o", str(out))
    assert r.returncode == 0, r.stderr
    assert "RMS log error" in r.stdout and "time" in r.stdout
    # 1 % noise on the paper's grid: the judgement's first word (README "The fit").
    assert "(excellent; worst at " in r.stdout, r.stdout
    paint = json.loads(out.read_text())
    assert paint["format"] == "flakelab.paint/2"
    assert paint["provenance"]["sha256"] == hashlib.sha256(sample.read_bytes()).hexdigest() and paint["provenance"]["input"] == str(sample)
    e = paint["effective"]
    # The README's fixed tolerances for a fit at 1 % noise (was: η and √δ only, √δ to 5 %).
    assert_fit_tolerances(e)
    model = tmp_path / "model.csv"
    r = run("eval", str(out), "--at", str(sample), "-o", str(model))
    assert r.returncode == 0, r.stderr
    rows = [l for l in model.read_text().splitlines() if not l.startswith("#")]
    meas = [l for l in sample.read_text().splitlines() if not l.startswith("#")]
    assert rows[0] == meas[0] and len(rows) == len(meas)
    # Same geometry in the same order; values within the 1 % noise of the measurement.
    ratios = []
    for a, b in zip(csv.reader(rows[1:]), csv.reader(meas[1:])):
        assert [float(x) for x in a[:3]] == [float(x) for x in b[:3]]
        ratios += [math.log(float(x) / float(y)) for x, y in zip(a[3:], b[3:])]
    rms = math.sqrt(sum(x * x for x in ratios) / len(ratios))
    # 3e-4: the report adds a floor ε = 1e-6 × max to both sides of the log, a 1e-4 effect here
    # (measured 1.3e-4; was 1e-3).
    assert rms == pytest.approx(paint["fit"]["log_rms"], rel=3e-4)
    # The 1 % noise's own RMS, ±5 % (its sampling spread over 2 199 values is 1.5 %; measured
    # 0.00993; was 0.008–0.012).
    assert 0.0095 < rms < 0.0105


def test_json_on_stdout_and_determinism(sample, tmp_path):
    a = run("fit", str(sample), "--json")
    assert a.returncode == 0, a.stderr
    run("fit", str(sample), "-o", str(tmp_path / "p1.json"))
    run("fit", str(sample), "-o", str(tmp_path / "p2.json"))
    assert (tmp_path / "p1.json").read_bytes() == (tmp_path / "p2.json").read_bytes()
    assert json.loads(a.stdout) == json.loads((tmp_path / "p1.json").read_text())


def test_fixed_eta_is_respected(sample):
    paint = flakelab.fit(sample, eta=1.45)
    assert paint["effective"]["eta"] == 1.45


BAD_CSV = {
    "empty": ("", "empty file"),
    "header_only": (HEADER, "no data rows"),
    "unknown_header": ("alpha,beta,gamma\n1,2,3\n", "unknown header"),
    "missing_column": ("sigma_deg,theta_deg,r,g,b\n30,0,1,2,3\n", "missing column 'phi_deg'"),
    "not_a_number": (HEADER + "30,0,0,1,abc,3\n", ":2: column g: not a number"),
    "nan": (HEADER + "30,0,0,1,nan,3\n", ":2: column g: value is nan"),
    "inf": (HEADER + "30,0,0,inf,1,3\n", ":2: column r: value is inf"),
    "negative": (HEADER + "30,0,0,1,-1,3\n", ":2: column g: negative BRDF value"),
    "below_horizon": (HEADER + "30,0,0,1,1,1\n30,180,0,1,1,1\n", ":3: the view direction is at or below the horizon"),
    "sigma_over_90": (HEADER + "95,0,0,1,1,1\n", ":2: sigma_deg = 95 is outside [0, 90]"),
    "conflicting_duplicates": (HEADER + "30,0,0,1,1,1\n30,0,45,5,1,1\n", ":3: repeats the geometry of line 2"),
}


@pytest.mark.parametrize("case", sorted(BAD_CSV))
def test_bad_csv_is_rejected_with_file_line_reason(case, tmp_path):
    text, want = BAD_CSV[case]
    path = tmp_path / f"{case}.csv"
    path.write_text(text)
    out = tmp_path / "paint.json"
    r = run("fit", str(path), "-o", str(out))
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert str(path) in r.stderr and want in r.stderr, r.stderr
    assert not out.exists()
    assert not any(p.name.endswith(".partial") for p in tmp_path.iterdir())


def test_binary_garbage_and_truncated_merl(tmp_path):
    junk = tmp_path / "junk.csv"
    junk.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe")
    r = run("fit", str(junk), "-o", str(tmp_path / "p.json"))
    assert r.returncode == 2 and "not a text file" in r.stderr and str(junk) in r.stderr
    ref = flakelab.paint_from_effective(**REF)
    merl = tmp_path / "paint.binary"
    flakelab.write_merl(ref, merl)
    data = merl.read_bytes()
    assert len(data) == 12 + 3 * 90 * 90 * 180 * 8
    cut = tmp_path / "cut.binary"
    cut.write_bytes(data[: len(data) // 2])
    r = run("fit", str(cut), "-o", str(tmp_path / "p.json"))
    assert r.returncode == 2 and "truncated" in r.stderr and f"at byte {len(data) // 2}" in r.stderr, r.stderr
    assert not (tmp_path / "p.json").exists()


def test_merl_table_fits_back(tmp_path):
    ref = flakelab.paint_from_effective(**REF)
    merl = tmp_path / "paint.binary"
    flakelab.write_merl(ref, merl)
    kind, n, _, _ = flakelab.inspect_measurement(merl)
    assert kind == "half-difference" and n > 10_000
    e = flakelab.fit(merl)["effective"]
    # 1e-11: a noise-free float64 table of the model itself, fitted back to the solver's
    # convergence (measured 3.5e-13 worst; was 1e-3).
    for c in range(3):
        assert e["a_eff"][c] == pytest.approx(REF["a_eff"][c], rel=1e-11)
        assert e["r_eff"][c] == pytest.approx(REF["r_eff"][c], rel=1e-11)
    assert e["eta"] == pytest.approx(1.5, rel=1e-11) and e["w"] == pytest.approx(0.05, rel=1e-11)
    assert e["delta"] == pytest.approx(math.radians(6.0) ** 2, rel=1e-11)


def test_output_in_missing_folder(sample, tmp_path):
    out = tmp_path / "no" / "such" / "paint.json"
    r = run("fit", str(sample), "-o", str(out))
    assert r.returncode == 2 and "does not exist" in r.stderr and "Traceback" not in r.stderr
    r = run("eval", str(sample), "--at", str(sample), "-o", str(out))
    assert r.returncode == 2


def test_unidentifiable_gloss_is_reported(tmp_path):
    # Only samples far from the mirror direction: the gloss peak is not measured.
    ref = flakelab.paint_from_effective(**REF)
    full = tmp_path / "full.csv"
    flakelab.write_paper_grid(ref, full, noise=0.0)
    lines = full.read_text().splitlines()
    keep = [l for l in lines if l.startswith("#") or l.startswith("sigma") or float(l.split(",")[1]) >= 20]
    far = tmp_path / "far.csv"
    far.write_text("\n".join(keep) + "\n")
    r = run("fit", str(far), "-o", str(tmp_path / "p.json"))
    assert r.returncode == 2 and "cannot identify the gloss" in r.stderr and "mirror direction" in r.stderr, r.stderr


def test_paint_file_of_another_version(sample, tmp_path):
    good = tmp_path / "p.json"
    assert run("fit", str(sample), "-o", str(good)).returncode == 0
    paint = json.loads(good.read_text())
    assert paint["format"] == "flakelab.paint/2"
    paint["format"] = "flakelab.paint/3"
    other = tmp_path / "v3.json"
    other.write_text(json.dumps(paint))
    r = run("eval", str(other), "--at", str(sample), "-o", str(tmp_path / "m.csv"))
    assert r.returncode == 2 and "flakelab.paint/3" in r.stderr and not (tmp_path / "m.csv").exists()
    paint["format"] = "flakelab.paint/1"
    paint["effective"]["eta"] = float("nan")
    bad = tmp_path / "nan.json"
    bad.write_text(json.dumps(paint).replace("NaN", "1e999"))
    with pytest.raises(flakelab.InputError):
        flakelab.read_paint(bad)


def test_drop_invalid_reports_count(tmp_path):
    p = tmp_path / "grid.csv"
    p.write_text(HEADER + "".join(f"{s},{t},0,0.1,0.1,0.1\n" for s in (30, 90) for t in (0, 180)))
    kind, n, dropped, _ = flakelab.inspect_measurement(p, drop_invalid=True)
    assert (n, dropped) == (1, 3)


def test_demo_runs(tmp_path):
    r = run("demo", "--out", str(tmp_path / "out"))
    assert r.returncode == 0, r.stderr
    assert "recovered vs reference" in r.stdout
    # The demo's built-in reference is REF; its fit of 1 % noise meets the README's tolerances.
    paint = flakelab.read_paint(tmp_path / "out" / "sample_paint.json")
    assert paint["name"] == "sample-red-metallic" and paint["fit"]["samples"] == 733
    assert_fit_tolerances(paint["effective"])
    # The model file holds the fitted paint at the measured geometries (every 50th checked).
    model = [l.split(",") for l in (tmp_path / "out" / "sample_model.csv").read_text().splitlines() if l[:1].isdigit()]
    meas = [l.split(",") for l in (tmp_path / "out" / "sample_measurement.csv").read_text().splitlines() if l[:1].isdigit()]
    assert len(model) == len(meas) == 733 and [m[:3] for m in model] == [m[:3] for m in meas]
    wi, wo = zip(*(directions(*(float(x) for x in m[:3])) for m in model[::50]))
    want = flakelab.brdf(paint, list(wi), list(wo))
    for m, f in zip(model[::50], want):
        assert [float(x) for x in m[3:]] == pytest.approx(f, rel=1e-12), m  # 1e-12: the CSV's round-trip digits (measured 8.9e-15)


def test_measure_readings_and_delta_e(sample, tmp_path):
    out = tmp_path / "paint.json"
    assert run("fit", str(sample), "-o", str(out)).returncode == 0
    r = run("measure", str(out))
    assert r.returncode == 0, r.stderr
    assert "flop index" in r.stdout and "GU" in r.stdout and "110°" in r.stdout
    j = run("measure", str(out), "--json", "--against", str(out))
    readings = json.loads(j.stdout)
    assert [a["aspecular_deg"] for a in readings["multi_angle"]] == [-15, 15, 25, 45, 75, 110]
    assert all(d["delta_e00"] == 0.0 for d in readings["delta_e00"])
    # A metallic flops: lighter near the specular direction than far from it.
    ls = {a["aspecular_deg"]: a["lab"]["l"] for a in readings["multi_angle"]}
    assert ls[15] > ls[45] > ls[110]
    # X-Rite's flop index of those L*: 2.69 (L*15 − L*110)^1.11 / L*45^0.86 (measured 7.12).
    want = 2.69 * (ls[15] - ls[110]) ** 1.11 / ls[45] ** 0.86
    assert readings["flop_index"] == pytest.approx(want, rel=1e-12) and readings["flop_index"] > 3  # 1e-12: float64 (measured: equal)
    # The fit of a 1 % noise measurement is within a small fraction of a JND of the reference:
    # 0.05 (measured 0.023; was 0.2).
    ref = flakelab.paint_from_effective(**REF)
    assert max(d for _, d in flakelab.delta_e(json.loads(out.read_text()), ref)) < 0.05


def test_measure_bad_paint(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "flakelab.paint/9"}')
    r = run("measure", str(bad))
    assert r.returncode == 2 and "flakelab.paint/9" in r.stderr and "Traceback" not in r.stderr
    bad.write_text("{ not json")
    r = run("measure", str(bad))
    assert r.returncode == 2 and "not valid JSON" in r.stderr and str(bad) in r.stderr


def test_fit_samples_in_memory_equals_the_file_fit(sample):
    rows = [l.split(",") for l in sample.read_text().splitlines() if l and l[0].isdigit()]
    wi, wo, vals = [], [], []
    for s, t, p, *v in rows:
        i, o = directions(float(s), float(t), float(p))
        wi.append(i)
        wo.append(o)
        vals.append(tuple(float(x) for x in v))
    mem = flakelab.fit_samples(wi, wo, vals)
    ref = flakelab.fit(sample)
    # 1e-12: the directions computed here by Python's trigonometry, the core's from the angles,
    # may differ in the last bit (measured: equal).
    for k in ("eta", "w", "delta"):
        assert mem["effective"][k] == pytest.approx(ref["effective"][k], rel=1e-12)
    with pytest.raises(flakelab.ParameterError, match="rows"):
        flakelab.fit_samples(wi, wo[:-1], vals)
    bad = list(vals)
    bad[3] = (1.0, -1.0, 1.0)
    with pytest.raises(flakelab.InputError, match="in-memory samples:4: negative"):
        flakelab.fit_samples(wi, wo, bad)


def test_fit_writes_polar_plots(sample, tmp_path):
    out = tmp_path / "paint.json"
    r = run("fit", str(sample), "-o", str(out))
    assert r.returncode == 0, r.stderr
    plot = tmp_path / "paint.polar.png"
    data = plot.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[-8:-4] == b"IEND"
    assert "paint.polar.png" in r.stdout
    # 3 columns × 2 rows of 256 × 150 panels (σ = 0 … 60 of the paper's grid).
    assert int.from_bytes(data[16:20], "big") == 1080 and int.from_bytes(data[20:24], "big") == 460  # 3 × 2 panels of 360 × 230


def _tree(root):
    return {os.path.relpath(os.path.join(d, n), root) for d, dirs, files in os.walk(root) for n in dirs + files}


def test_hostile_names_decide_no_path(sample, tmp_path):
    """The command line writes only where -o says: a measurement file's stem, a paint's name
    (`..`, `/etc/x`, `C:\\x`, `con`, 300 characters, a newline, an emoji) and a paint file's
    content name no path (the polar plot is named from -o)."""
    meas = tmp_path / "in"
    meas.mkdir()
    work = tmp_path / "work" / "out"
    work.mkdir(parents=True)
    hostile = ["..", "/etc/x", "C:\\x", "con", "x" * 300, "a\nb", "🎨"]
    stems = ["con", "a\nb", "🎨", "C:\\x", ". ."]
    files = []
    for s in stems:
        p = meas / f"{s}.csv"
        p.write_bytes(sample.read_bytes())
        files.append(p)
    before = _tree(tmp_path)
    written = set()
    for k, (name, src) in enumerate(zip(hostile, files * 2)):
        out = work / f"p{k}.json"
        r = run("fit", str(src), "--name", name, "-o", str(out))
        assert r.returncode == 0, r.stderr
        assert json.loads(out.read_text())["name"] == name
        written |= {f"p{k}.json", f"p{k}.polar.png"}
        r = run("design", str(out), "--set", "shade_hue=30", "-o", str(work / f"d{k}.json"))
        assert r.returncode == 0, r.stderr
        written.add(f"d{k}.json")
    rel = os.path.join("work", "out")
    assert _tree(tmp_path) - before == {os.path.join(rel, w) for w in written}
    assert not os.path.exists("/etc/x.json") and not os.path.exists("/etc/x.polar.png")


def test_messages_quote_short_excerpts_and_merl_headers_are_named(tmp_path):
    """A 10-million-digit field is quoted as 40 characters and an ellipsis; a binary file with a
    MERL header of other dimensions is named by them, not as 'invalid UTF-8'."""
    huge = tmp_path / "huge.csv"
    huge.write_text(HEADER + "9" * 10_000_000 + ",0,0,1,1,1\n")
    r = run("fit", str(huge), "-o", str(tmp_path / "p.json"))
    assert r.returncode == 2 and len(r.stderr) < 300, r.stderr[:300]
    assert "value is " + "9" * 40 + "…, not a finite number" in r.stderr
    wrong = tmp_path / "wrong.binary"
    wrong.write_bytes(b"".join(d.to_bytes(4, "little") for d in (90, 90, 400)) + bytes(1000))
    r = run("fit", str(wrong), "-o", str(tmp_path / "p.json"))
    assert r.returncode == 2 and "UTF-8" not in r.stderr, r.stderr
    assert "MERL header says 90 × 90 × 400 bins" in r.stderr and "a MERL table has 90 × 90 × 180" in r.stderr, r.stderr
    assert not (tmp_path / "p.json").exists()


@pytest.mark.parametrize("eta", ["0.9", "3.5", "nan"])
def test_eta_outside_its_range_is_one_line_and_writes_nothing(sample, tmp_path, eta):
    out = tmp_path / "p.json"
    r = run("fit", str(sample), "--eta", eta, "-o", str(out))
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "eta" in r.stderr and "Traceback" not in r.stderr
    assert not out.exists() and not (tmp_path / "p.polar.png").exists()


def test_a_version_1_paint_is_read_and_upgraded(tmp_path):
    with open(os.path.join(os.path.dirname(__file__), "..", "..", "core", "tests", "data", "silver-metallic.paint1.json"), encoding="utf-8") as f:
        old = json.load(f)
    assert old["format"] == "flakelab.paint/1"
    path = tmp_path / "old.json"
    path.write_text(json.dumps(old))
    paint = flakelab.read_paint(path)
    assert paint["format"] == "flakelab.paint/2"
    assert paint["effective"]["delta"] == old["effective"]["delta"]
    assert paint["attributes"]["glitter_sharpness"] == 1.0
    old["effective"]["haze"] = 0.1
    path.write_text(json.dumps(old))
    with pytest.raises(flakelab.InputError, match="haze"):
        flakelab.read_paint(path)
