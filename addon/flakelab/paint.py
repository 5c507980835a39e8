"""Setting a paint on a material: the one path every operator and slider goes through.
It stores the paint file's JSON, the design report and the readings (all from the core), mirrors
the attributes into the sliders and updates the node tree. Nothing here decides a number."""

import json
import time

from . import material, native, properties

#: Seconds of the last slider move, core and material together (the panel shows it).
last_move_seconds = 0.0


def set_paint(mat, paint_text, source=None, report=None):
    core = native.core
    state = mat.flakelab
    if report is None:
        _, report_text = core._native.design(paint_text, [])
        report = json.loads(report_text)
    state.paint_json = paint_text
    state.design_json = json.dumps({"ranges": report["ranges"], "moves": report.get("moves", []), "projected": report.get("projected", [])})
    state.readings_json = core._native.measure(paint_text)
    if source is not None:
        state.source = source
    state.last_error = ""
    properties.sync_sliders(state, report["attributes"])
    material.apply(mat, core, paint_text)
    from . import preview

    preview.on_paint_changed(mat)


def move(mat, name, value):
    """A slider moved: the design move in the core, then the material."""
    global last_move_seconds
    t0 = time.perf_counter()
    core = native.core
    try:
        text, report_text = core._native.design(mat.flakelab.paint_json, [f"{name}={value!r}"])
    except core.FlakelabError as err:
        mat.flakelab.last_error = str(err)
        properties.sync_sliders(mat.flakelab, json.loads(mat.flakelab.paint_json).get("attributes", {}))
        return
    set_paint(mat, text, report=json.loads(report_text))
    last_move_seconds = time.perf_counter() - t0
