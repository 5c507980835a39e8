"""Benchmark: the exact preview against Cycles on the default scene's four views under an
environment (default `studio`, the panel's), per preset: ΔE00 median / p95 over the inner paint
pixels, over the silhouette pixels (the mask's 0.5: paint and backdrop share the pixel), and the
backdrop's luminance against Cycles' (the preview's backdrop: each surface's base colour and a
Principled BSDF's specular layer, README "Exact preview"). Cycles renders the same view and lights with direct light only, sparkle off, no
denoiser, and a box filter one pixel wide, so that a silhouette pixel is the area average the
preview's coverage stands for. The inner pixels' difference split as in
`test_preview.py`: lighting (Cycles against the G-buffer shaded with the Cycles material's own
BSDF, the core's reference of it, at each light's centre), material (that against the model at
the same centres), kernel (the model at the centres against the preview's kernel, which widens
each lobe by its light's spread and takes the environment's reflection for the gloss and the
flakes, README "Exact preview"); and points (Cycles against the model at the centres: every light
and region of the environment a point). Images: out/bench/preview_vs_cycles_<environment>_<view>_<paint>.png
(Cycles | preview | ΔE00, black 0, red 5, yellow 10).
Run: .venv/bin/python blender_tests/bench_preview_vs_cycles.py [SIZE [SAMPLES [ENVIRONMENT [PRESETS]]]]
     (defaults 160x120, 256, studio, silver-metallic,white-pearl,dark-grey-metallic,solid-yellow;
     make bench runs it)"""

import os
import sys
import tempfile
import time

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="flakelab_bench_"))
import bpy
import addon_utils
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OUT = os.path.join(ROOT, "out", "bench")
PRESETS = "silver-metallic,white-pearl,dark-grey-metallic,solid-yellow"


def _image(data, w, h, channels=4, dtype=np.float32):
    return np.frombuffer(data, dtype=dtype).reshape(h, w, channels)


def _stats(v):
    return (float(np.median(v)), float(np.percentile(v, 95))) if len(v) else (float("nan"), float("nan"))


def _sheet(path, cycles, fast, de_full, native):
    """Cycles | preview | ΔE00 (black 0, red 5, yellow 10) as a PNG, display-encoded by the core's
    Standard view transform."""
    def disp(x):
        return np.frombuffer(native.standard_view_transform(np.ascontiguousarray(x, dtype=np.float32).ravel()), dtype=np.uint8).reshape(x.shape) / 255.0

    t = np.clip(de_full / 10.0, 0, 1)[..., None]
    heat = np.concatenate([np.clip(2 * t, 0, 1), np.clip(2 * t - 1, 0, 1), np.zeros_like(t)], axis=-1)
    sheet = np.concatenate([disp(cycles), disp(fast), heat], axis=1)
    h, w, _ = sheet.shape
    img = bpy.data.images.new("sheet", w, h, alpha=False)
    img.colorspace_settings.name = "sRGB"
    img.pixels.foreach_set(np.concatenate([sheet, np.ones((h, w, 1))], axis=-1)[::-1].astype(np.float32).ravel())
    img.filepath_raw = path
    img.file_format = "PNG"
    img.save()
    bpy.data.images.remove(img)


def main(argv):
    size = tuple(int(x) for x in (argv[0] if argv else "160x120").split("x"))
    samples = int(argv[1]) if len(argv) > 1 else 256
    environment = argv[2] if len(argv) > 2 else "studio"
    presets = (argv[3] if len(argv) > 3 else PRESETS).split(",")
    prefs = bpy.context.preferences.extensions
    prefs.repos.new(name="flakelab_src", module="flakelab_src", custom_directory=os.path.join(ROOT, "addon"), source="USER")
    addon_utils.enable("bl_ext.flakelab_src.flakelab", default_set=True)
    from flakelab import _native
    from bl_ext.flakelab_src.flakelab import paint as paint_ops, preview, scene as default_scene

    tmp = tempfile.mkdtemp(prefix="flakelab_bench_pvc_")
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    mat = bpy.data.materials.new("Paint")
    built = default_scene.build(scene, mat)
    default_scene.set_environment(scene, environment, strength=None)
    print(f"Blender {bpy.app.version_string}; {size[0]}×{size[1]}, Cycles {samples} samples (direct light, box filter 1 px, "
          f"no denoiser), environment {environment}; ΔE00 median / p95")
    print(f"{'view':<14} {'paint':<20} {'inner':>13} {'silhouette':>13} {'pixels':>11} {'backdrop Y preview/Cycles':>26}")
    summary = {}
    for view, cam in built["cameras"].items():
        t0 = time.perf_counter()
        path, _ = preview.render_pass(scene, cam, mat, view, size, path=os.path.join(tmp, f"{view}.exr"))
        pass_s = time.perf_counter() - t0
        pv = _native.Preview(path)
        mask = _image(pv.mask(), *size, channels=1)[:, :, 0]
        inner, edge, back = mask == 1.0, mask == 0.5, mask == 0.0
        for name in presets:
            text = _native.preset(name)
            paint_ops.set_paint_text(mat, text)
            fast = _image(pv.shade_linear(text), *size)[:, :, :3].astype(np.float64)
            material = _image(_native.shade_reference(path, text, "material"), *size, 3, np.float64)
            model = _image(_native.shade_reference(path, text, "model"), *size, 3, np.float64)
            saved = default_scene.configure_render(scene, size[0], size[1], samples)
            try:
                scene.cycles.use_denoising = False
                scene.camera = cam
                scene.cycles.max_bounces = 0
                scene.cycles.pixel_filter_type = "BOX"
                scene.cycles.filter_width = 1.0
                scene.render.image_settings.file_format = "OPEN_EXR"
                scene.render.image_settings.color_depth = "32"
                scene.render.filepath = os.path.join(tmp, "cycles.exr")
                with default_scene._renderer_log_hidden():
                    bpy.ops.render.render(write_still=True)
            finally:
                saved.restore()
            img = bpy.data.images.load(os.path.join(tmp, "cycles.exr"), check_existing=False)
            cycles = np.array(img.pixels[:], dtype=np.float64).reshape(size[1], size[0], 4)[::-1, :, :3]
            bpy.data.images.remove(img)

            def de(sel, x=cycles, y=fast):
                if not sel.any():
                    return np.zeros(0)
                a, b = x[sel] / np.pi, y[sel] / np.pi
                return np.array(_native.delta_e_brdf(a.tolist(), b.tolist()))

            lum = np.array([0.2126, 0.7152, 0.0722])
            ratio = float(np.median((fast[back] @ lum) / np.maximum(cycles[back] @ lum, 1e-6))) if back.any() else float("nan")
            (di, dd) = de(inner), de(edge)
            (im, ip), (em, ep) = _stats(di), _stats(dd)
            de_full = np.zeros(size[::-1])
            de_full[inner], de_full[edge] = di, dd
            os.makedirs(OUT, exist_ok=True)
            _sheet(os.path.join(OUT, f"preview_vs_cycles_{environment}_{view}_{name}.png"), cycles, fast, de_full, _native)
            (lm, lp), (mm, mp) = _stats(de(inner, cycles, material)), _stats(de(inner, material, model))
            (wm, wp), (um, up) = _stats(de(inner, model, fast)), _stats(de(inner, cycles, model))
            summary.setdefault(name, []).append((view, im, ip, em, ep))
            print(f"{view:<14} {name:<20} {im:5.2f} / {ip:5.2f} {em:5.2f} / {ep:5.2f} {int(inner.sum()):5d} /{int(edge.sum()):4d} "
                  f"{ratio:26.3f}   lighting {lm:5.2f} / {lp:5.2f}  material {mm:5.2f} / {mp:5.2f}  kernel {wm:5.2f} / {wp:5.2f}  points {um:5.2f} / {up:5.2f}", flush=True)
        print(f"{'':<14} (the pass {pass_s:.1f} s)", flush=True)
    worse = [(n, v) for n, rows in summary.items() for (v, im, ip, em, ep) in rows if em > im or ep > ip]
    print(f"silhouette pixels further from Cycles than inner ones (median or p95): {len(worse)} of "
          f"{sum(len(r) for r in summary.values())} view × paint cells" + (f": {worse}" if worse else ""))


if __name__ == "__main__":
    args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    main(args)
