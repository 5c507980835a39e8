"""Benchmark: the sparkle of Cycles and of the exact preview, counted, on the default scene's views
under the studio HDRI (README "The paint material": sparkle). A glint is a paint pixel (inside
the paint, as the exact preview's G-buffer marks it) brighter than k × the median of its 5 × 5
neighbourhood (luminance of the sRGB-decoded PNG,
k = 1.3, 1.6, 2.0); the batch renders each view with --sparkle in Cycles at three sample counts
(so that a count that falls with samples shows itself as Cycles' sampling noise, not sparkle)
and by the exact preview with and without sparkle (the image's own structure: a highlight's edge
counts too), and prints the counts and the preview's over the converged Cycles'.

Run: .venv/bin/python blender_tests/bench_sparkle.py [PAINT] [SIZE] [VIEWS] [ENVIRONMENT]
     (defaults: the fitted sample paint of `make demo`, else preset:blue-metallic; 160x120;
     three_quarter,close_up; studio — `sky` is the dim sky with the key, fill and rim lights;
     make bench runs it)
"""

import glob
import os
import sys
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "addon"))
import run_batch  # noqa: E402  (sets up the bpy module and the add-on from this tree)

SAMPLES = (32, 256, 1024)
KS = (1.3, 1.6, 2.0)


def luminance(path):
    import bpy

    img = bpy.data.images.load(path, check_existing=False)
    w, h = img.size
    a = np.asarray(img.pixels[:], dtype=np.float64).reshape(h, w, 4)[..., :3]
    bpy.data.images.remove(img)
    # An 8-bit image's pixels are its sRGB-encoded values: decoded to linear, then luminance.
    lin = np.where(a <= 0.04045, a / 12.92, ((a + 0.055) / 1.055) ** 2.4)
    return lin @ np.array([0.2126, 0.7152, 0.0722])


def paint_pixels(gbuffer):
    """The G-buffer's inner paint pixels (mask 1), bottom row first as Blender's pixels are."""
    import json

    import flakelab

    meta, channels = flakelab._native.gbuffer_read(gbuffer)
    meta = json.loads(meta)
    mask = np.frombuffer(channels["mask"], dtype=np.float32).reshape(meta["height"], meta["width"])
    return mask[::-1] == 1.0  # the file's rows run top first


def glints(y, paint, k, r=2):
    h, w = y.shape
    p = np.pad(y, r, mode="edge")
    median = np.median(np.stack([p[i:i + h, j:j + w] for i in range(2 * r + 1) for j in range(2 * r + 1)]), 0)
    hit = paint & (y > k * median) & (median > 0.01)
    return int(hit.sum()), float((y[hit] / median[hit]).mean()) if hit.any() else 0.0


def main(argv):
    sample = os.path.join(ROOT, "out", "sample_paint.json")
    paint = argv[0] if argv else (sample if os.path.isfile(sample) else "preset:blue-metallic")
    size = argv[1] if len(argv) > 1 else "160x120"
    views = argv[2] if len(argv) > 2 else "three_quarter,close_up"
    environment = argv[3] if len(argv) > 3 else "studio"
    batch = run_batch.load()
    tmp = tempfile.mkdtemp(prefix="flakelab_bench_sparkle_")
    common = [paint, "--views", views, "--size", size, "--environment", environment, "--sparkle"]
    for s in SAMPLES:
        assert batch.main(["render", *common, "--samples", str(s), "-o", os.path.join(tmp, f"cycles{s}")]) == 0
    gbuffers = ["--gbuffers", os.path.join(tmp, "gbuffers")]
    assert batch.main(["preview", *common, *gbuffers, "-o", os.path.join(tmp, "preview")]) == 0
    # The same preview without sparkle: what the count finds in the image's own structure (a
    # highlight's edge is brighter than its neighbourhood too), the baseline of the sparkle's glints.
    assert batch.main(["preview", *common[:-1], *gbuffers, "-o", os.path.join(tmp, "plain")]) == 0
    name = os.path.basename(glob.glob(os.path.join(tmp, "preview", "*"))[0])
    print(f"\nglints (paint pixels > k × their 5 × 5 median), {paint} at {size} under {environment}, k = {', '.join(map(str, KS))}")
    print(f"{'view':<14} " + " ".join(f"{'Cycles ' + str(s):>18}" for s in SAMPLES) + f" {'preview':>18} {'preview, no sparkle':>20} {'preview / Cycles ' + str(SAMPLES[-1]):>24}")
    bright = {}
    for view in views.split(","):
        inner = paint_pixels(os.path.join(tmp, "gbuffers", f"{view}.exr"))
        runs = [f"cycles{s}" for s in SAMPLES] + ["preview", "plain"]
        found = [[glints(luminance(os.path.join(tmp, d, name, f"{view}.png")), inner, k) for k in KS] for d in runs]
        counts = [[n for n, _ in row] for row in found]
        bright[view] = [row[1][1] for row in found]
        ratio = " / ".join(f"{p / c:.2f}" if c else "-" for p, c in zip(counts[-2], counts[-3]))
        print(f"{view:<14} " + " ".join(f"{' / '.join(map(str, c)):>18}" for c in counts[:-1]) + f" {' / '.join(map(str, counts[-1])):>20} {ratio:>24}")
    print(f"\nbrightness: a glint's mean luminance over its neighbourhood's median, k = {KS[1]}")
    for view, b in bright.items():
        print(f"{view:<14} " + " ".join(f"{v:>18.2f}" for v in b))


if __name__ == "__main__":
    main(sys.argv[1:])
