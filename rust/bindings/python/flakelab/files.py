"""Atomic writes for the files that Python libraries write themselves (Blender's images and
.blend libraries, MaterialX, USD, text): the same scheme as the core's `atomic.rs`, which writes
every file the core makes. The library writes a hidden temporary sibling; a rename puts it in
place; on any failure the temporary file is removed and the previous file stays as it was."""

import contextlib
import itertools
import os

_counter = itertools.count()


def _stem(name):
    return name.encode("utf-8", "surrogatepass")[:64].decode("utf-8", "ignore")


def _running(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, OSError):
        return True  # someone else's process, or no way to tell: leave its file alone
    return True


def remove_stale(path):
    """Removes the temporary files of `path` left by writers that no longer run (a killed
    writer cannot remove its own); a live process's, this one's included, stay."""
    folder, name = os.path.split(os.path.abspath(path))
    prefix = f".{_stem(name)}."
    try:
        entries = os.listdir(folder)
    except OSError:
        return
    for entry in entries:
        if not entry.startswith(prefix):
            continue
        pid, sep, tail = entry[len(prefix):].partition("-")
        if not sep or ".partial" not in tail or not pid.isdigit() or int(pid) == os.getpid() or _running(int(pid)):
            continue
        with contextlib.suppress(OSError):
            os.remove(os.path.join(folder, entry))


def temporary_path(path):
    """A hidden temporary sibling of `path`, unique to this process and call, with the same
    extension (libraries such as USD pick the format by it). At most 64 bytes of the target's
    name are kept, so the temporary name fits wherever the target's does."""
    folder, name = os.path.split(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise FileNotFoundError(f"{path}: folder {folder} does not exist")
    stem = _stem(name)
    ext = os.path.splitext(name)[1]
    ext = ext if len(ext) <= 17 else ""
    return os.path.join(folder, f".{stem}.{os.getpid()}-{next(_counter)}.partial{ext}")


@contextlib.contextmanager
def atomic_path(path):
    """``with atomic_path(out) as tmp: write(tmp)`` — `out` appears whole or not at all.
    Temporary files of `out` left by killed writers are removed first."""
    tmp = temporary_path(path)
    remove_stale(path)
    try:
        yield tmp
        if not os.path.exists(tmp):
            raise OSError(f"{path}: the writer produced no file")
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.remove(tmp)
        raise


def write_text(path, text):
    """Writes `text` (UTF-8) to `path` atomically."""
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
