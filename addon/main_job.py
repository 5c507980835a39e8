"""The rest of the main job (`make demo`), in Blender (the bpy module): the fitted sample paint
from `python -m flakelab demo` rendered in the default scene's predefined views at 640×480 with a
contact sheet, under Blender's bundled studio HDRI (the panel's default look), the same views by the exact preview (G-buffer passes, then the core shades each
paint), and exported as an asset library, MaterialX and USD — through the extension's own
batch command (`blender --command flakelab`), loaded from the source tree.

    .venv/bin/python addon/main_job.py OUT_DIR
"""

import os
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
# This script lives next to the add-on's folder `flakelab`, which must not shadow the installed
# `flakelab` package (the native core) on sys.path.
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.getcwd()) != HERE]
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="flakelab_main_job_"))
import bpy  # noqa: E402,F401  (the bpy module; run_batch loads the add-on)


#: What a designer sees first in Blender: the Flakelab Studio under the bundled studio HDRI.
STUDIO = ("--environment", "studio")


def main(out):
    sys.path.insert(0, HERE)  # for run_batch (after the wheel's flakelab was found first)
    import run_batch

    batch = run_batch.load()
    t_all = time.perf_counter()

    paint = os.path.join(out, "sample_paint.json")
    steps = []
    t0 = time.perf_counter()
    rc = batch.main(["render", paint, "--views", "all", "--size", "640x480", "--samples", "32", *STUDIO, "-o", os.path.join(out, "views")])
    steps.append(("render 4 views at 640×480", os.path.join(out, "views"), time.perf_counter() - t0, rc))
    t0 = time.perf_counter()
    # The exact preview: one G-buffer pass per view (kept in out/preview/gbuffers for
    # `python -m flakelab preview`), then the sample paint and two presets shaded by the model.
    rc3 = batch.main(["preview", paint, "preset:silver-metallic", "preset:white-pearl", "--views", "all", "--size", "640x480",
                      *STUDIO, "-o", os.path.join(out, "preview")])
    steps.append(("exact preview: passes + 3 paints", os.path.join(out, "preview"), time.perf_counter() - t0, rc3))
    t0 = time.perf_counter()
    rc2 = batch.main(["export", paint, "preset:silver-metallic", "preset:white-pearl", "--library", os.path.join(out, "library", "flakelab_paints.blend"),
                      "--materialx", os.path.join(out, "materialx"), "--materialx-look", os.path.join(out, "materialx_look"),
                      "--usd", os.path.join(out, "usd"), "--exr", os.path.join(out, "tables")])
    steps.append(("export library, MaterialX (+ look), USD, EXR", out, time.perf_counter() - t0, rc2))
    for name, path, s, code in steps:
        print(f"  {name:<34} {s:7.1f} s  {path}{'' if code == 0 else f'  (exit {code})'}")
    print(f"  {'Blender part of the main job':<34} {time.perf_counter() - t_all:7.1f} s")
    return max(rc, rc2, rc3)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "out"))
