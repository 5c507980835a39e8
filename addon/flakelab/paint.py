"""Setting a paint on a material: the one path every operator and slider goes through.

A user action (a fit, a preset, a slider move) is one call of the core, which returns a
`flakelab.PaintState`: the paint file's text, the design report, the readings, the material's
table and the sparkle parameters together. This module stores the text on the material (the
.blend's state), mirrors the attributes into the sliders and hands the table to the node tree.
Nothing here decides a number."""

import colorsys
import json
import re
import time

from . import material, native, preview

#: Seconds of the last slider move, core and material together (the panel shows it).
last_move_seconds = 0.0

#: The panel's two colours: property → its hue, saturation and lightness attributes (the glitter's
#: lightness is its intensity). HSL of linear RGB, as the core's attributes are.
COLOURS = {
    "shade_colour": ("shade_hue", "shade_saturation", "shade_lightness"),
    "glitter_colour": ("glitter_hue", "glitter_saturation", "glitter_intensity"),
}

#: True while the add-on writes slider values itself, so that their update callbacks do nothing.
_syncing = False

#: Material name → the PaintState last set on it. The .blend keeps the paint's text; after a
#: reload (or a hand edit of the text) `state_of` asks the core again, once.
_states = {}
#: Paint text → why the core refused it (so an invalid stored paint is not re-parsed per redraw).
_refused = {}


def syncing():
    return _syncing


def state_of(mat):
    """The material's PaintState: the one set last, else the stored paint's (one call of the
    core per distinct text). Raises the core's FlakelabError for a stored paint it refuses."""
    text = mat.flakelab.paint_json
    st = _states.get(mat.name)
    if st is not None and st.text == text:
        return st
    if text in _refused:
        raise native.core.FlakelabError(_refused[text])
    try:
        st = native.core.PaintState.of_text(text, f"the paint stored on material '{mat.name}'")
    except native.core.FlakelabError as err:
        _refused.clear()  # one remembered refusal is enough for the panel
        _refused[text] = str(err)
        raise
    _states[mat.name] = st
    return st


def sync_sliders(state, attributes, readings=None):
    """Writes the paint's attribute values into the sliders, its colours into the two swatches
    and its readings into the flop strip, without triggering a design move."""
    global _syncing
    _syncing = True
    try:
        for name, value in attributes.items():
            if hasattr(state, name):
                setattr(state, name, value)
        for prop, (h, s, lum) in COLOURS.items():
            if h in attributes and hasattr(state, prop):
                setattr(state, prop, colorsys.hls_to_rgb(attributes[h] / 360.0, attributes[lum], attributes[s]))
        for k, reading in enumerate((readings or {}).get("multi_angle", [])):
            if hasattr(state, f"flop_{k}"):
                setattr(state, f"flop_{k}", [max(v, 0.0) for v in reading["reflectance"]])
    finally:
        _syncing = False


def set_paint(mat, st, source=None):
    """Makes `mat` the paint of PaintState `st` (from `PaintState.of_fit/of_preset/of_text` or a
    move): stores it, moves the sliders, updates the node tree and the preview."""
    state = mat.flakelab
    state.paint_json = st.text
    report = st.report or {}
    state.design_json = json.dumps({"ranges": report.get("ranges", {}), "moves": report.get("moves", []), "projected": report.get("projected", [])})
    state.readings_json = json.dumps(st.readings)
    if source is not None:
        state.source = source
    state.last_error = ""
    _name_after_paint(mat, st.paint.get("name", ""))
    _states[mat.name] = st
    sync_sliders(state, st.attributes, st.readings)
    material.apply(mat, st)
    preview.on_paint_changed(mat)


#: Blender's own names for a new material ("Material", "Material.001", …): a material so named
#: takes the paint's name; one the user named keeps it.
_DEFAULT_NAME = re.compile(r"Material(\.\d{3})?")


def _name_after_paint(mat, paint_name):
    if _DEFAULT_NAME.fullmatch(mat.name) and paint_name:
        old = mat.name
        mat.name = f"Flakelab {paint_name}"[:63]
        if old in _states:
            _states[mat.name] = _states.pop(old)


def set_paint_text(mat, text, source=None):
    """`set_paint` for paint file text (one call of the core)."""
    set_paint(mat, native.core.PaintState.of_text(text, source or "<paint>"), source=source)


def move(mat, name, value):
    """A slider moved: the design move in the core (one call), then the material. A refused
    move leaves the paint as it was and says why in the panel."""
    move_many(mat, [(name, value)])


def move_many(mat, moves):
    """Moves (name, value) pairs at once (a colour picked: its hue, saturation and lightness),
    one call of the core."""
    global last_move_seconds
    t0 = time.perf_counter()
    try:
        st = state_of(mat).moved(moves)
    except native.core.FlakelabError as err:
        mat.flakelab.last_error = str(err)
        try:
            sync_sliders(mat.flakelab, state_of(mat).attributes)
        except native.core.FlakelabError:
            pass
        return
    set_paint(mat, st)
    last_move_seconds = time.perf_counter() - t0


def set_sparkle(mat, on):
    """The Sparkle checkbox: switches the glints of the node tree (no call of the core)."""
    material.set_sparkle_on(mat, on)
    preview.on_paint_changed(mat)
