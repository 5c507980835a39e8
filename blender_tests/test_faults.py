"""Blender killed during a batch or a save: every file already there stays whole, and a rerun
finishes the job. Each Blender here is a separate process (bpy) that is sent SIGKILL."""

import os
import signal
import subprocess
import sys
import time

import bpy
import flakelab
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

BOOT = r"""
import os, sys
os.environ["BLENDER_USER_RESOURCES"] = sys.argv[1]
import bpy, addon_utils
bpy.context.preferences.extensions.repos.new(name="flakelab_src", module="flakelab_src", custom_directory=sys.argv[2], source="USER")
addon_utils.enable("bl_ext.flakelab_src.flakelab", default_set=True, handle_error=None)
from bl_ext.flakelab_src.flakelab import batch
"""

BATCH = BOOT + r"""
sys.exit(batch.main(sys.argv[3:]))
"""

SAVES = BOOT + r"""
mat = bpy.data.materials.new("Paint")
mat.use_fake_user = True  # kept in the .blend without an object
with bpy.context.temp_override(material=mat):
    bpy.ops.flakelab.load_preset(preset="silver-metallic")
path = sys.argv[3]
bpy.ops.wm.save_as_mainfile(filepath=path)
print("saved", flush=True)
k = 0
while True:  # saves until killed, each with another paint
    k += 1
    mat.flakelab.glitter_spread = 5.0 + (k % 10)
    bpy.ops.wm.save_mainfile()
"""


def _start(tmp_path, script, *args):
    s = tmp_path / "script.py"
    s.write_text(script)
    user = tmp_path / "user"
    user.mkdir(exist_ok=True)
    return subprocess.Popen([sys.executable, str(s), str(user), os.path.join(ROOT, "addon"), *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _png_ok(path):
    img = bpy.data.images.load(str(path), check_existing=False)
    try:
        return tuple(img.size) == (48, 36) and len(img.pixels) == 48 * 36 * 4
    finally:
        bpy.data.images.remove(img)


def test_blender_killed_during_a_batch_render(tmp_path):
    out = tmp_path / "renders"
    args = ["render", "preset:gold-metallic", "preset:white-pearl", "--size", "48x36", "--samples", "2", "-o", out]
    p = _start(tmp_path, BATCH, *args)
    # Kill it once the first view exists, in the middle of the job.
    deadline = time.perf_counter() + 300
    while not (out / "gold-metallic" / "front.png").exists():
        assert p.poll() is None, p.stdout.read()
        assert time.perf_counter() < deadline
        time.sleep(0.05)
    p.send_signal(signal.SIGKILL)
    p.communicate(timeout=60)
    done = [f for d in out.iterdir() for f in d.iterdir() if not f.name.startswith(".")]
    assert done and all(_png_ok(f) for f in done if f.name != "contact_sheet.png"), done
    assert len(done) < 10, "the job had finished before the kill"
    # A rerun finishes the job and leaves no temporary file of the killed one.
    p = _start(tmp_path, BATCH, *args)
    log, _ = p.communicate(timeout=600)
    assert p.returncode == 0, log[-3000:]
    for paint in ("gold-metallic", "white-pearl"):
        names = sorted(os.listdir(out / paint))
        assert names == ["close_up.png", "contact_sheet.png", "front.png", "side.png", "three_quarter.png"], names
        assert all(_png_ok(out / paint / n) for n in names if n != "contact_sheet.png")


def test_blender_killed_during_saves(tmp_path):
    """Blender saves a .blend through a temporary file (`design.blend@`) and renames of its own;
    the paint state rides in it. A kill at any moment leaves a .blend that opens with a whole
    paint — in Blender 4.2, a kill between its two renames leaves the previous save as
    `design.blend1` (its backup) and no `design.blend`: then that backup is the good file."""
    blend = tmp_path / "design.blend"
    for wait in (0.05, 0.2, 0.45):
        p = _start(tmp_path, SAVES, blend)
        while (line := p.stdout.readline()) and line.strip() != "saved":
            pass
        assert line.strip() == "saved"
        time.sleep(wait)
        p.send_signal(signal.SIGKILL)
        p.communicate(timeout=60)
        good = blend if blend.exists() else blend.with_suffix(".blend1")
        bpy.ops.wm.open_mainfile(filepath=str(good))
        text = bpy.data.materials["Paint"].flakelab.paint_json
        assert flakelab.paint_from_text(text)["name"], "the stored paint is not whole"
    bpy.ops.wm.read_homefile(use_empty=True)


def test_two_blender_batches_writing_the_same_outputs(tmp_path):
    """Two farm tasks that render the same paint into the same folder at once: both finish, and
    every image is whole (one of theirs), with no temporary file left."""
    out = tmp_path / "renders"
    args = ["render", "preset:red-metallic", "--views", "front,side", "--size", "48x36", "--samples", "2", "-o", out]
    runs = []
    for k in range(2):
        d = tmp_path / f"task{k}"
        d.mkdir()
        runs.append(_start(d, BATCH, *args))
    for p in runs:
        log, _ = p.communicate(timeout=600)
        assert p.returncode == 0, log[-3000:]
    names = sorted(os.listdir(out / "red-metallic"))
    assert names == ["contact_sheet.png", "front.png", "side.png"], names
    assert all(_png_ok(out / "red-metallic" / n) for n in ("front.png", "side.png"))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(pytest.main([__file__]))
