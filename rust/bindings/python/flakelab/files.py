"""Atomic writes for the files that Python libraries write themselves (Blender's images and
.blend libraries, MaterialX, USD, text): the same scheme as the core's `atomic.rs`, which writes
every file the core makes. The library writes a hidden temporary sibling; a rename puts it in
place; on any failure the temporary file is removed and the previous file stays as it was."""

import contextlib
import itertools
import os

_counter = itertools.count()


def temporary_path(path):
    """A hidden temporary sibling of `path`, unique to this process and call, with the same
    extension (libraries such as USD pick the format by it). At most 64 bytes of the target's
    name are kept, so the temporary name fits wherever the target's does."""
    folder, name = os.path.split(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise FileNotFoundError(f"{path}: folder {folder} does not exist")
    stem = name.encode("utf-8", "surrogatepass")[:64].decode("utf-8", "ignore")
    ext = os.path.splitext(name)[1]
    ext = ext if len(ext) <= 17 else ""
    return os.path.join(folder, f".{stem}.{os.getpid()}-{next(_counter)}.partial{ext}")


@contextlib.contextmanager
def atomic_path(path):
    """``with atomic_path(out) as tmp: write(tmp)`` — `out` appears whole or not at all."""
    tmp = temporary_path(path)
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
