"""The instrument readings' CIELAB against colour-science (an independent implementation of
IEC 61966-2-1 and CIE 15): each multi-angle reading's reflectance factor, linear Rec.709 RGB,
through colour-science's sRGB primaries to XYZ and CIELAB with the white of RGB (1, 1, 1), as the
core's module notes state (README "Instrument readings")."""

import numpy as np
import pytest

import flakelab

colour = pytest.importorskip("colour")


def colour_science_lab(rgb):
    space = colour.models.RGB_COLOURSPACE_sRGB
    to_xyz = space.matrix_RGB_to_XYZ
    white = to_xyz @ np.ones(3)
    return colour.XYZ_to_Lab(to_xyz @ np.asarray(rgb), colour.XYZ_to_xy(white))


@pytest.mark.parametrize("name", flakelab.preset_names())
def test_readings_cielab_matches_colour_science(name):
    readings = flakelab.measure(flakelab.preset(name))["multi_angle"]
    assert [r["aspecular_deg"] for r in readings] == [-15.0, 15.0, 25.0, 45.0, 75.0, 110.0], "ASTM E2194's aspecular angles"
    for r in readings:
        ours = np.array([r["lab"]["l"], r["lab"]["a"], r["lab"]["b"]])
        theirs = colour_science_lab(r["reflectance"])
        de = float(colour.delta_E(ours, theirs, method="CIE 2000"))
        # 0.01 ΔE00: the core uses IEC 61966-2-1's four-decimal matrix, colour-science derives it
        # from the primaries and D65's chromaticity (measured ≤ 0.0043 over the presets, a hundredth of a just-noticeable difference).
        assert de <= 0.01, f"{name} at aspecular {r['aspecular_deg']}°: CIELAB {ours} vs colour-science {theirs} (ΔE00 {de:.4f})"
