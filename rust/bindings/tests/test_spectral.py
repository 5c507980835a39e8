"""Spectral paints and readings through the command line: `measure --at`, `measure --geometries
--cxf/--csv` and `fit READINGS`. The expectations are independent of the spectral code: each
band of the BRDF spectrum is the RGB model with grey colours (`flakelab.brdf`), and its CIELAB is
colour-science's ASTM E308 (colour.sd_to_XYZ)."""

import json
import math
import subprocess
import sys
import warnings

import flakelab
from flakelab import _native

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # colour warns at import that SciPy/Matplotlib are absent
    import colour
    import numpy as np

WAVELENGTHS = list(range(400, 701, 10))
SUBSTRATE = [0.04 + 0.35 * math.exp(-(((w - 620) / 60) ** 2)) for w in WAVELENGTHS]  # a red base
FLAKES = [0.12 + 0.06 * math.sin((w - 400) / 300 * math.pi) for w in WAVELENGTHS]  # warm grey flakes
SPREAD, ETA, W = 7.0, 1.5, 0.025


def cli(*args):
    return subprocess.run([sys.executable, "-m", "flakelab", *args], capture_output=True, text=True, timeout=300)


def one_line(r, *what):
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert r.returncode == 2 and len(lines) == 1, (r.returncode, r.stderr)
    for w in what:
        assert w in lines[0], lines[0]
    assert "Traceback" not in r.stderr
    return lines[0]


def spectral_paint(tmp_path):
    path = tmp_path / "red.json"
    path.write_text(_native.spectral_paint("red", SUBSTRATE, [(SPREAD, FLAKES)], ETA, W))
    return path


def colour_lab(values):
    cmfs = colour.MSDS_CMFS["CIE 1964 10 Degree Standard Observer"]
    ill = colour.SDS_ILLUMINANTS["D65"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sd = colour.SpectralDistribution(dict(zip(WAVELENGTHS, values)))
        white = colour.SpectralDistribution(dict(zip(WAVELENGTHS, [1.0] * len(WAVELENGTHS))))
        xyz = colour.sd_to_XYZ(sd, cmfs, ill, method="ASTM E308")
        xyz_w = colour.sd_to_XYZ(white, cmfs, ill, method="ASTM E308")
        return colour.XYZ_to_Lab(xyz / 100, colour.XYZ_to_xy(xyz_w / 100))


def test_measure_at_equals_colour_science_of_the_same_brdf_spectra(tmp_path):
    paint = spectral_paint(tmp_path)
    cxf = tmp_path / "red.cxf"
    r = cli("measure", str(paint), "--geometries", "ma-t12", "--cxf", str(cxf))
    assert r.returncode == 0, r.stderr
    r = cli("measure", str(paint), "--at", str(cxf), "--json")
    assert r.returncode == 0, r.stderr
    c = json.loads(r.stdout)
    names = [d["geometry"] for d in c["per_geometry"]]
    assert len(names) == 12 and c["max_delta_e00"] < 1e-9  # against its own readings: float64 round trip (measured 0)
    # The BRDF spectra, band by band, from grey RGB paints of the same shape.
    dirs = _native.geometry_directions(names)
    wi, wo = [d[0] for d in dirs], [d[1] for d in dirs]
    bands = []
    for a, f in zip(SUBSTRATE, FLAKES):
        grey = flakelab.paint_from_effective("grey", (a, a, a), (f, f, f), SPREAD, ETA, W)
        bands.append([v[0] for v in flakelab.brdf(grey, wi, wo)])
    worst = 0.0
    for g, d in enumerate(c["per_geometry"]):
        want = colour_lab([math.pi * bands[k][g] for k in range(31)])
        got = np.array([d["paint"]["l"], d["paint"]["a"], d["paint"]["b"]])
        de = float(colour.delta_E(got, want, method="CIE 2000"))
        worst = max(worst, de)
        # 1e-12: as the colorimetry's "ΔE00 < 1e-12" against colour (measured 1.1e-13; was 0.01).
        assert de < 1e-12, (d["geometry"], got, want, de)
    print(f"measure --at vs colour-science over ma-t12: max ΔE00 {worst:.2e}")
    # The human table names every geometry and the summary line.
    t = cli("measure", str(paint), "--at", str(cxf))
    assert t.returncode == 0 and "45as25az-90" in t.stdout and "ΔE00 mean 0.00, max 0.00" in t.stdout


def test_malformed_readings_and_refused_outputs_exit_2_with_one_line_and_write_nothing(tmp_path):
    paint = spectral_paint(tmp_path)
    bad = tmp_path / "bad.csv"
    bad.write_text("geometry,r,g,b\n45as15,0.1,x,0.2\n")
    one_line(cli("measure", str(paint), "--at", str(bad)), str(bad), ":2", "not a number")
    out = tmp_path / "fitted.json"
    one_line(cli("fit", str(bad), "-o", str(out)), str(bad), "not a number")
    broken = tmp_path / "broken.cxf"
    broken.write_text("<cc:CxF xmlns:cc='http://colorexchangeformat.com/CxF3-core'><cc:Resources>")
    one_line(cli("measure", str(paint), "--at", str(broken)), str(broken))
    one_line(cli("fit", str(broken), "-o", str(out)), str(broken))
    rgb = tmp_path / "rgb.json"
    rgb.write_text(json.dumps(flakelab.paint_from_effective("rgb", (0.3, 0.1, 0.05), (0.1, 0.1, 0.1), 8.0, 1.5, 0.03)))
    cxf = tmp_path / "rgb.cxf"
    one_line(cli("measure", str(rgb), "--geometries", "ma-t12", "--cxf", str(cxf)), "CxF3 needs spectra")
    one_line(cli("measure", str(paint), "--geometries", "ma-t99", "--csv", str(tmp_path / "x.csv")), "unknown set 'ma-t99'")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv", "broken.cxf", "red.json", "rgb.json"]
    # An RGB paint writes RGB readings to a CSV.
    csv = tmp_path / "rgb.csv"
    r = cli("measure", str(rgb), "--geometries", "ma-t6", "--csv", str(csv))
    assert r.returncode == 0, r.stderr
    assert csv.read_text().count("45as") == 6 and "r,g,b" in csv.read_text().replace(" ", "")


def test_fit_from_readings_recovers_the_paint_and_reports_what_it_held(tmp_path):
    paint = spectral_paint(tmp_path)
    readings = tmp_path / "red.csv"
    assert cli("measure", str(paint), "--geometries", "ma-t12", "--csv", str(readings)).returncode == 0
    assert _native.is_readings_file(str(readings)) and not _native.is_readings_file(str(paint))
    out = tmp_path / "fitted.json"
    r = cli("fit", str(readings), "-o", str(out))
    assert r.returncode == 0, r.stderr
    assert "[gloss readings]" in r.stdout and "eta = 1.5  [default]" in r.stdout, r.stdout
    fitted = json.loads(out.read_text())
    rep = fitted["readings_fit"]
    by = {d["parameter"]: d for d in rep["parameters"]}
    assert by["eta"]["by"] == "default" and by["w"]["by"] == "gloss readings" and by["glitter_spread_deg"]["by"] == "readings"
    # Noise-free readings of a paint the fit can hold: its shape and spectra come back, to the
    # solver's convergence (measured: spread 2.0e-9°, w 3.9e-11, substrate 3.3e-11, ΔE00 6.1e-9;
    # were 0.01°, 1e-3, 1e-4, 0.01).
    assert abs(by["glitter_spread_deg"]["value"] - SPREAD) < 1e-7 and abs(fitted["effective"]["w"] - W) < 1e-9
    assert max(abs(a - b) for a, b in zip(fitted["spectra"]["substrate"], SUBSTRATE)) < 1e-9
    assert rep["max_delta_e00"] < 1e-7 and rep["limits"] == []
    # The fitted paint against the readings, through measure --at (measured 6.1e-9; was 0.01).
    m = json.loads(cli("measure", str(out), "--at", str(readings), "--json").stdout)
    assert m["max_delta_e00"] < 1e-7
    # The BRDF fit of a measurement still runs (test_cli covers it); a paint file is not readings.
    assert not _native.is_readings_file(str(tmp_path / "missing.csv"))
