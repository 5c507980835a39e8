"""A paint with everything a front end shows of it, from one call into the core.

``PaintState`` is what a user action produces: a fit, a preset, a paint file, or a design move
(a slider). Each of them is one call of the native module, which returns the paint file's text,
the design report (the appearance attributes and every attribute's feasible range now), the
instrument readings, the material's per-view table and the sparkle parameters together
(README, "Architecture"). Nothing here computes a number; the paint dict is the paint file's
JSON read by Python's own parser.
"""

import json

from . import _native


class PaintState:
    """A paint and what the core says of it (read-only; a move makes a new state)."""

    __slots__ = ("text", "report", "design_error", "readings", "table", "sparkle", "sparkle_error", "_paint")

    def __init__(self, computed):
        self.text = computed["paint"]
        #: The design report (attributes, ranges, moves, projected), or None without a composition.
        self.report = computed["report"]
        self.design_error = computed["design_error"]
        self.readings = computed["readings"]
        #: The material's table: {"width", "height", "pixels"} (RGBA float32, bottom row first).
        self.table = computed["table"]
        #: The node tree's sparkle parameters, or None (then `sparkle_error` says why).
        self.sparkle = computed["sparkle"]
        self.sparkle_error = computed["sparkle_error"]
        self._paint = None

    @classmethod
    def of_text(cls, text, source="<paint>"):
        """The state of paint file text (validated by the core; `source` names it in errors)."""
        return cls(_native.paint_state(text, [], source))

    @classmethod
    def of_preset(cls, name):
        """The state of a built-in preset."""
        return cls(_native.preset_state(name))

    @classmethod
    def of_fit(cls, path, **options):
        """Fits a measurement file (`fit_file`'s keywords) and returns the fitted paint's state."""
        return cls(_native.fit_state(str(path), **options))

    def moved(self, moves):
        """The state after design moves, (attribute, value) pairs in order; raises
        ParameterError (with the limit or the domain) and leaves this state as it was."""
        return PaintState(_native.paint_state(self.text, [(str(n), float(v)) for n, v in moves]))

    @property
    def paint(self):
        """The paint as a dict (the paint file's content)."""
        if self._paint is None:
            self._paint = json.loads(self.text)
        return self._paint

    @property
    def attributes(self):
        """The appearance attributes {name: value}: the design's, else the paint file's."""
        if self.report is not None:
            return self.report["attributes"]
        return self.paint.get("attributes") or {}

    @property
    def ranges(self):
        """Every attribute's feasible range now ({} without a composition)."""
        return self.report["ranges"] if self.report is not None else {}
