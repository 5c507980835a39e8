"""The core's colorimetry and CxF3 files against colour-science and colour-cxf (independent
implementations): ASTM E308 CIELAB of random smooth spectra for every observer × illuminant, and
CxF3 files read and written by both sides."""

import random
import warnings

import flakelab
from flakelab import _native

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # colour warns at import that SciPy/Matplotlib are absent
    import colour
    import colour_cxf
    import numpy as np

WAVELENGTHS = list(range(400, 701, 10))
OBSERVERS = {"2": "CIE 1931 2 Degree Standard Observer", "10": "CIE 1964 10 Degree Standard Observer"}
ILLUMINANTS = ["D65", "D50", "A"]


def smooth_spectrum(rng):
    """A reflectance factor in about [0.02, 1.3]: a few Gaussian bumps on a floor."""
    bumps = [(rng.uniform(380, 720), rng.uniform(20, 90), rng.uniform(0.0, 0.8)) for _ in range(rng.randint(1, 3))]
    floor = rng.uniform(0.02, 0.3)
    return [floor + sum(h * np.exp(-(((w - c) / s) ** 2)) for c, s, h in bumps) for w in WAVELENGTHS]


def colour_lab(values, observer, illuminant):
    cmfs = colour.MSDS_CMFS[OBSERVERS[observer]]
    ill = colour.SDS_ILLUMINANTS[illuminant]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "Aligning ... shape": colour's own notices
        sd = colour.SpectralDistribution(dict(zip(WAVELENGTHS, values)))
        white = colour.SpectralDistribution(dict(zip(WAVELENGTHS, [1.0] * len(WAVELENGTHS))))
        xyz = colour.sd_to_XYZ(sd, cmfs, ill, method="ASTM E308")
        xyz_w = colour.sd_to_XYZ(white, cmfs, ill, method="ASTM E308")
        lab = colour.XYZ_to_Lab(xyz / 100, colour.XYZ_to_xy(xyz_w / 100))
    return xyz, lab


def test_lab_of_spectra_matches_colour_science_for_every_observer_and_illuminant():
    rng = random.Random(20261216)
    spectra = [smooth_spectrum(rng) for _ in range(40)]
    worst = 0.0
    for observer in OBSERVERS:
        for illuminant in ILLUMINANTS:
            for s in spectra:
                xyz_c, lab_c = colour_lab(s, observer, illuminant)
                xyz = _native.spectrum_xyz(s, observer, illuminant)
                lab = _native.spectrum_lab(s, observer, illuminant)
                # 1e-9: the README's "XYZ to 1e-9 relative" (measured 1.0e-15).
                assert np.allclose(xyz, xyz_c, rtol=1e-9, atol=1e-9), (observer, illuminant, xyz, xyz_c)
                de = float(colour.delta_E(np.array(lab), lab_c, method="CIE 2000"))
                worst = max(worst, de)
                # 1e-12: the README's "to ΔE00 < 1e-12" (measured 1.5e-13; was 0.01).
                assert de < 1e-12, (observer, illuminant, lab, lab_c, de)
    print(f"max ΔE00 vs colour-science over {len(spectra)} spectra × 6 observer/illuminant pairs: {worst:.2e}")


def test_rgb_of_a_spectrum_goes_through_d65_2deg_xyz():
    assert _native.spectrum_rgb([1.0] * 31) == (1.0, 1.0, 1.0)
    # The Rec.709 matrix from its primaries and white point (colour; the white's scale cancels
    # in the division by the white's RGB), not sRGB's 4-decimal one (1.4e-4 from the core's).
    xyz_w, _ = colour_lab([1.0] * 31, "2", "D65")
    bt709 = colour.models.RGB_COLOURSPACE_BT709
    m = np.linalg.inv(colour.normalised_primary_matrix(bt709.primaries, bt709.whitepoint))
    rng = random.Random(3)
    for _ in range(10):
        s = smooth_spectrum(rng)
        rgb = np.array(_native.spectrum_rgb(s))
        xyz, _ = colour_lab(s, "2", "D65")
        want = (m @ xyz) / (m @ xyz_w)
        # 5e-6: the core's RGB → XYZ matrix has 7 digits (measured 4.7e-7 over these 10; was
        # 2e-4 against sRGB's rounded matrix).
        assert np.allclose(rgb, want, rtol=5e-6, atol=0), (rgb, want)


def _panel(rng):
    geometries = ["45as-15", "45as15", "45as25", "45as45", "45as75", "45as110", "15as-45", "45as25az90", "45as60az-125.3"]
    return {"name": "panel 7 <red & gold>", "readings": [{"geometry": g, "spectrum": smooth_spectrum(rng)} for g in geometries], "gloss": {}}


def _cxf_spectra(doc):
    """(notation, illumination, aspecular, azimuth) → values, read by colour-cxf."""
    specs = {}
    for cs in doc.resources.color_specification_collection.color_specification:
        (angle,) = cs.measurement_spec.geometry_choice.choice.brdfangle
        specs[cs.id] = (angle.notation, angle.illumination_angle, angle.aspecular, angle.azimuth or 0.0)
    (obj,) = doc.resources.object_collection.object_value
    out = {}
    for v in obj.color_values.choice:
        out[specs[v.color_specification]] = list(v.value)
    return obj.name, out


def test_cxf3_files_read_the_same_by_colour_cxf_and_by_flakelab(tmp_path):
    panel = _panel(random.Random(11))
    ours = tmp_path / "ours.cxf"
    _native.write_readings(str(ours), panel)
    # Ours, read by colour-cxf: the same names, angles and values.
    name, spectra = _cxf_spectra(colour_cxf.read_cxf(ours.read_bytes()))
    assert name == panel["name"]
    for r in panel["readings"]:
        g = flakelab_geometry(r["geometry"])
        assert spectra[(r["geometry"], *g)] == r["spectrum"], r["geometry"]
    # Written by colour-cxf (its serialiser, from the document it read), read by Flakelab: equal.
    theirs = tmp_path / "theirs.cxf"
    theirs.write_bytes(colour_cxf.write_cxf(colour_cxf.read_cxf(ours.read_bytes())))
    assert theirs.read_bytes() != ours.read_bytes()
    assert _native.read_readings(str(theirs)) == panel


def flakelab_geometry(name):
    """(illumination, aspecular, azimuth) of a name, parsed here independently of the core."""
    ill, rest = name.split("as")
    asp, _, az = rest.partition("az")
    return float(ill), float(asp), float(az or 0.0)


def test_csv_round_trip_and_errors_name_the_file(tmp_path):
    panel = _panel(random.Random(5))
    panel["gloss"] = {"gloss60": 91.5}
    p = tmp_path / "panel.csv"
    _native.write_readings(str(p), panel)
    back = _native.read_readings(str(p))
    assert back["readings"] == panel["readings"] and back["gloss"] == panel["gloss"]
    bad = tmp_path / "bad.cxf"
    bad.write_text(ours_with_wrong_length(tmp_path))
    try:
        _native.read_readings(str(bad))
    except flakelab.InputError as e:
        assert str(bad) in str(e) and "ReflectanceSpectrum" in str(e) and "expected 10 nm steps" in str(e), e
    else:
        raise AssertionError("a 30-value spectrum was read")


def ours_with_wrong_length(tmp_path):
    p = tmp_path / "one.cxf"
    _native.write_readings(str(p), {"name": "x", "readings": [{"geometry": "45as15", "spectrum": [0.5] * 31}]})
    return p.read_text().replace(" 0.5</cc:ReflectanceSpectrum>", "</cc:ReflectanceSpectrum>")
