"""Flakelab: two-layer metallic/pearlescent paint model, inverse fit and paint files.

The numbers are decided in the Rust core (``flakelab._native``); this package only moves
them between files, the command line and Python. Paints travel as the JSON text of the paint
file format (``flakelab.paint/2``, see README.md).
"""

import array
import json

from . import _native, files, names  # noqa: F401  (files: atomic writes; names: output names from file-derived text)
from .state import PaintState  # noqa: F401  (re-exported API: one crossing per user action)
from ._native import (  # noqa: F401  (re-exported API)
    PAINT_FORMAT,
    FileError,
    FitError,
    FlakelabError,
    InputError,
    InternalError,
    ParameterError,
    Preview,
    __version__,
    average_fresnel,
    check_output_path,
    env_lights,
    fit_judgement,
    fresnel,
    gbuffer_from_blender,
    gbuffer_trace,
    standard_view_transform,
)


def fit(path, **options):
    """Fit a measurement file; returns the paint as a dict (the paint file's content). Options:
    eta (fixes η), loss, drop_invalid, name, merl_stride, flakes, flake_kind, eta_range."""
    return json.loads(fit_to_files(path, **options))


def fit_to_files(meas_path, paint_path=None, plot_path=None, *, drop_invalid=False, **options):
    """Fits a measurement and writes the paint file and its polar plot (measured against fitted,
    per incidence) where their paths are given; returns the paint file's text. The one
    fit → paint → plot path of both command lines. A fixed `eta` outside (1, 3] is refused before
    anything is read or written."""
    eta = options.get("eta")
    if eta is not None and not (1.0 < eta <= 3.0):
        raise ParameterError(f"--eta {eta}: a binder index lies in (1, 3] (clear coats 1.40–1.60)")
    for out in (paint_path, plot_path):
        if out is not None:
            check_output_path(str(out))
    text = _native.fit_file(str(meas_path), drop_invalid=drop_invalid, **options)
    if paint_path is not None:
        _native.write_paint(text, str(paint_path))
    if plot_path is not None:
        _native.write_polar_plot(text, str(meas_path), str(plot_path), drop_invalid=drop_invalid)
    return text


def _doubles(rows):
    """A float64 buffer of n×3 numbers: NumPy arrays and array('d') pass as they are."""
    try:
        memoryview(rows).cast("B")
        return rows
    except TypeError:
        return array.array("d", (float(x) for row in rows for x in row))


def fit_samples(wi, wo, values, *, eta=None, loss="log", name="paint", flakes="populations", flake_kind="auto", eta_range=None):
    """Fit samples in memory: n×3 unit directions (z = normal) and n×3 BRDF values (1/sr),
    as nested lists or float64 buffers (e.g. C-contiguous NumPy arrays); returns a paint dict.
    `flakes`: "populations" (default) or "single" (one lobe); `flake_kind`: "auto",
    "translucent" or "opaque"; `eta_range`: η's search range (default the binder limits 1.40–1.60)."""
    return _native.fit_samples(
        _doubles(wi), _doubles(wo), _doubles(values), eta=eta, loss=loss, name=name,
        flakes=flakes, flake_kind=flake_kind, eta_range=eta_range,
    )


def read_paint(path):
    """Read and validate a paint file; returns a dict."""
    return json.loads(_native.read_paint(str(path)))


def write_paint(paint, path):
    """Validate a paint dict and write it atomically."""
    _native.write_paint(json.dumps(paint), str(path))


def brdf(paint, wi, wo):
    """BRDF (1/sr, RGB triples) at pairs of unit directions (z = paint normal)."""
    return _native.brdf(json.dumps(paint), [tuple(v) for v in wi], [tuple(v) for v in wo])


def paint_from_effective(name, a_eff, r_eff, spread_deg, eta, w):
    """A paint dict from effective parameters (spread_deg is √δ in degrees)."""
    return json.loads(_native.paint_from_effective(name, list(a_eff), list(r_eff), spread_deg, eta, w))


def eval_at(paint, meas_path, out_path, *, drop_invalid=False):
    """Write the model's values at every valid sample of a measurement (CSV); returns the row count."""
    return _native.eval_file(json.dumps(paint), str(meas_path), str(out_path), drop_invalid=drop_invalid)


def write_paper_grid(paint, out_path, *, noise=0.01, seed=1):
    """Write the paint sampled on the paper's 980-direction grid as a measurement CSV."""
    return _native.write_paper_grid(json.dumps(paint), str(out_path), noise=noise, seed=seed)


def write_merl(paint, out_path):
    """Write the paint as a MERL isotropic binary table (90×90×180)."""
    _native.write_merl(json.dumps(paint), str(out_path))


def inspect_measurement(path, *, drop_invalid=False):
    """(geometry, samples, dropped_invalid, sha256) of a measurement file, validating it."""
    return _native.inspect_measurement(str(path), drop_invalid=drop_invalid)


def closed_form(path, eta):
    """The paper's closed-form fit (gloss-free data, η given): (a_eff, r_eff, delta)."""
    return _native.closed_form_file(str(path), eta)


def measure(paint):
    """Instrument readings of a paint dict: multi-angle CIELAB, flop index, ISO 2813 gloss units."""
    return json.loads(_native.measure(json.dumps(paint)))


def delta_e(paint_a, paint_b):
    """CIEDE2000 between two paint dicts at each aspecular angle: [(angle_deg, delta_e00)]."""
    return _native.delta_e(json.dumps(paint_a), json.dumps(paint_b))


def paint_text(paint):
    """The paint file text of a paint dict, validated by the core (as Flakelab writes it)."""
    return _native.parse_paint(json.dumps(paint))


def paint_from_text(text, source="<paint>"):
    """A paint dict from paint file text, validated by the core."""
    return json.loads(_native.parse_paint(text, source))


def design(paint, sets):
    """Apply design moves to a paint dict, in order: each "name=value" (or "shade_hsl=h,s,l",
    "glitter_hsl=h,s,l"). Returns (new paint dict, report dict: the moves with the limit that
    bound each, the attributes and every attribute's feasible range)."""
    text, report = _native.design(json.dumps(paint), list(sets))
    return json.loads(text), json.loads(report)


def limits():
    """The manufacturing limits: a list of {parameter, lo, hi, unit, reason}."""
    return json.loads(_native.limits())


def attribute_names():
    """[(name, unit)] of the appearance attributes, in order."""
    return list(_native.attribute_names())


def attribute_table():
    """The appearance attributes in order, as a panel shows them: dicts of name, label, unit,
    symbol, slider_min, slider_max and description (what it does to the look)."""
    return list(_native.attribute_table())


def table_axes():
    """The material table's axes: width, height, rows (names, bottom first), u_scale and
    u_offset (u = u_scale·cos ϑ + u_offset reads texel centres), column_cos, row_v."""
    return dict(_native.table_axes())


def read_material_exr(path):
    """(header {flakelab:* key: value}, pixels) of a material table EXR."""
    header, pixels = _native.read_material_exr(str(path))
    return dict(header), pixels


def write_material_exr(paint_text, path):
    """Writes the paint's material table (paint file text) as an EXR with its provenance."""
    _native.write_material_exr(paint_text, str(path))


def standard_parameters(paint_text):
    """The standard-material exports' parameters of a paint given as paint file text, fitted to
    the model: {"openpbr": {"parameters": …, "fit_median": …, "fit_p95": …},
    "usd_preview_surface": {…}}, both in OpenPBR's names (README "Exports")."""
    return json.loads(_native.standard_parameters(paint_text))


def openpbr_parameters(paint_text):
    """The fitted OpenPBR surface parameters (dict) of a paint given as paint file text."""
    return standard_parameters(paint_text)["openpbr"]["parameters"]


def principled_eval(parameters, wi, wo, blender=(4, 5), multiscatter=True):
    """The core's reference of Cycles' Principled BSDF with OpenPBR `parameters` (dict) at pairs
    of unit directions (lists of 3-sequences): BRDF RGB each, 1/sr."""
    return _native.principled_eval(json.dumps(parameters), [list(map(float, v)) for v in wi], [list(map(float, v)) for v in wo],
                                   tuple(blender), multiscatter)


def write_paint_text(text, path):
    """Validate paint file text and write it atomically."""
    _native.write_paint(text, str(path))


def write_polar_plot(paint_text, meas_path, out_path, *, drop_invalid=False):
    """Polar plots (PNG, one panel per incidence) of a measurement against a paint's text;
    returns the number of panels."""
    return _native.write_polar_plot(paint_text, str(meas_path), str(out_path), drop_invalid=drop_invalid)


def load_paint_text(spec):
    """The paint file text of `spec`: a paint file's path, or ``preset:NAME``."""
    spec = str(spec)
    if spec.startswith("preset:"):
        return _native.preset(spec[len("preset:"):])
    return _native.read_paint(spec)


def preset_names():
    """The names of the built-in presets."""
    return list(_native.preset_names())


def preset(name):
    """A built-in preset's paint dict."""
    return json.loads(_native.preset(name))
