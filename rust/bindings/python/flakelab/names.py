"""Output names from text read out of files (a paint's name, a measurement file's stem, a camera
name stored in a .blend): the one place every front end makes them. Pure Python, no bpy.

A name is made safe, not rejected:

- Unicode is normalised (NFKC: fullwidth "／" and "．" become "/" and ".", then go below).
- ASCII letters, digits and ``- _ . +`` are kept; beyond ASCII, letters, marks, digits and
  symbols are kept (é, ß, 字, €, emoji); invisible format characters (zero-width joiners,
  bidirectional overrides) are dropped; everything else — path separators ``/`` and ``\\``,
  ``:`` (so no drive prefix ``C:``), control characters, NUL, newlines, spaces and other
  punctuation — becomes ``_``, runs of ``_`` as one.
- Leading and trailing ``_`` and ``.`` are stripped (so ``.`` and ``..`` are no names; no hidden
  files, nothing Windows would strip), and a leading ``-`` (no name that reads as an option).
- Windows' reserved device names (CON, PRN, AUX, NUL, COM0–9, LPT0–9, any case, with or without
  an extension) get a ``_``: ``con`` → ``con_``, ``nul.x`` → ``nul_.x``.
- At most LIMIT bytes of UTF-8: a longer name is cut on a character boundary and ends in ``-``
  and 8 hex digits of the SHA-256 of the original text, so two long names stay distinct.
- What is left empty is the fallback (e.g. ``paint``).

``Names`` makes the names of one batch unique (case-insensitively, as on Windows and macOS): the
second ``gold`` is ``gold-2``. ``inside(folder, name)`` joins and checks (by real path) that the
result lies inside the folder, as a second line of defence.
"""

import hashlib
import os
import unicodedata

LIMIT = 100
_ASCII_KEEP = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_.+")
_RESERVED = frozenset(["CON", "PRN", "AUX", "NUL"] + [f"{d}{k}" for d in ("COM", "LPT") for k in range(10)])


def _digest(text):
    return hashlib.sha256(text.encode("utf-8", "surrogatepass")).hexdigest()[:8]


def _char(c):
    """The character kept, '' (dropped) or '_' (replaced)."""
    if c.isascii():
        return c if c in _ASCII_KEEP else "_"
    cat = unicodedata.category(c)
    if cat == "Cf":
        return ""
    if cat[0] in "LMN" or cat in ("So", "Sc", "Sk"):
        return c
    return "_"


def _cut(name, limit):
    """The longest prefix of `name` whose UTF-8 is at most `limit` bytes."""
    out, n = [], 0
    for c in name:
        b = len(c.encode("utf-8"))
        if n + b > limit:
            break
        out.append(c)
        n += b
    return "".join(out)


def _trim(name):
    return name.strip("_.").lstrip("-").strip("_.")


def safe_name(text, fallback="paint", limit=LIMIT):
    """A file or folder name made from `text` by the rules above (no extension added)."""
    text = str(text)
    try:
        norm = unicodedata.normalize("NFKC", text)
    except UnicodeError:  # lone surrogates
        norm = text
    out = []
    for c in norm:
        k = _char(c)
        if k == "_" and out and out[-1] == "_":
            continue
        out.append(k)
    name = _trim("".join(out))
    if len(name.encode("utf-8")) > limit:
        name = _trim(_cut(name, limit - 9)) + "-" + _digest(text)
    if not name:
        name = fallback
    base, dot, rest = name.partition(".")
    if base.upper() in _RESERVED:
        name = base + "_" + dot + rest
        if len(name.encode("utf-8")) > limit:  # only a name at the limit: cut the tail again
            name = _cut(name, limit)
    return name


def excerpt(text, limit=40):
    """A short escaped quotation of `text` for a message: repr() of at most `limit` characters,
    with an ellipsis and the full length when cut."""
    text = str(text)
    if len(text) <= limit:
        return repr(text)
    return f"{text[:limit]!r}… ({len(text)} characters)"


class Names:
    """The output names of one batch: `take(text)` gives safe_name(text), made unique against
    the names taken before by `-2`, `-3`, ... (compared case-insensitively). `notes` lists a
    line for each name that is not the text itself, so a job can say which input got which."""

    def __init__(self, fallback="paint", limit=LIMIT):
        self.fallback, self.limit = fallback, limit
        self._taken = set()

    def take(self, text, what=None):
        """The name for `text`; returns (name, note), note None when the name is the text."""
        base = safe_name(text, self.fallback, self.limit)
        name, k = base, 1
        while name.casefold() in self._taken:
            k += 1
            tail = f"-{k}"
            name = _cut(base, self.limit - len(tail)).rstrip("_.") + tail
        self._taken.add(name.casefold())
        note = None
        if name != base:
            note = f"{what or 'name'} {excerpt(text)} → {name!r} ({base!r} is taken by an earlier input of this batch)"
        elif name != text:
            note = f"{what or 'name'} {excerpt(text)} → {name!r}"
        return name, note


def inside(folder, *parts):
    """os.path.join(folder, *parts), after checking that its real path (links resolved) lies
    inside the real path of `folder`; raises ValueError otherwise."""
    path = os.path.join(folder, *parts)
    root = os.path.realpath(folder)
    real = os.path.realpath(path)
    if real == root or os.path.commonpath([root, real]) != root:
        raise ValueError(f"refusing to write {path!r}: it lies outside the output folder {folder!r}")
    return path
