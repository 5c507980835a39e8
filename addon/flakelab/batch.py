"""`blender --background --command flakelab ...`: batch jobs over many inputs.

    fit MEAS... -o DIR [--eta X]                 one paint JSON (and polar plot PNG) per measurement
    render PAINT.json... -o DIR [--views all|front,side] [--size 640x480] [--samples N] [--sparkle]
                                                 the predefined views of the default scene, one
                                                 PNG per view and a contact sheet per paint
    preview PAINT.json... -o DIR [--views all|front,side] [--size 640x480] [--sparkle] [--gbuffers DIR]
                                                 the same views shaded by the exact model from
                                                 G-buffers (one Cycles pass per view, reused for
                                                 every paint and every later run)
    export PAINT.json... [--library LIB.blend] [--materialx DIR] [--materialx-look DIR] [--usd DIR] [--exr DIR] [--skip-invalid]
                                                 asset library (marked, previewed, catalogued),
                                                 MaterialX (OpenPBR) and USD materials, the
                                                 material's table as EXR (provenance in its header),
                                                 the full look as MaterialX (the table by N·V)

`preset:NAME` works wherever a paint file does. One bad input among many is reported (file and
reason) and skipped; the others finish. Output names come from the paint's name (fit: the
measurement file's stem) made safe by `flakelab.names` (README, "Output names"): never a path
outside the folder given; two inputs of one batch with the same name get `NAME`, `NAME-2`, ...
and the job says which input got which. Exit status: 0 all done, 1 some inputs failed, 2 usage.
Each job is a plain command line, so a farm manager (e.g. Flamenco) can run one per paint.
"""

import argparse
import json
import math
import os
import re
import sys
import time

import bpy
import numpy as np

from . import export_error, material, mtlx_look, native, paint as paint_ops, preview, scene as default_scene
from .exports import (  # noqa: F401 (_site_python: the tests')
    _site_python, asset_preview, bundled, material_for, standard_parameters, write_materialx, write_usd,
)

CATALOG_ID = "0d4a6c1e-5b7f-4a58-9a43-6f1e2b9c7d10"
CATALOG_PATH = "Flakelab/Paints"
#: The same paints as plain Principled BSDF materials (the fitted OpenPBR parameters).
PLAIN_CATALOG_ID = "5c2f8e4a-9d1b-4e73-b6a0-2f7d3c8e1a94"
PLAIN_CATALOG_PATH = "Flakelab/Paints/Principled"


class Usage(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise Usage(message)


def _name(names, what, text, item):
    """The batch's output name for `text` (flakelab.names), printed when it is not the text."""
    name, note = names.take(text, what)
    if note:
        print(f"flakelab {what}: {item}: {note}")
    return name


def _load_paint(spec):
    """A paint file's text, or a built-in preset's for `preset:NAME`."""
    return native.core.load_paint_text(spec)


def _each(inputs, what, job):
    """Runs job(input) for every input; a failure is reported and skipped. Returns (done, failed)."""
    done, failed = [], []
    for item in inputs:
        t0 = time.perf_counter()
        try:
            out = job(item)
        except (native.core.FlakelabError, OSError, ValueError, RuntimeError) as err:
            print(f"flakelab {what}: {item}: {err}", file=sys.stderr)
            failed.append(item)
            continue
        print(f"flakelab {what}: {item} → {out}  ({time.perf_counter() - t0:.2f} s)")
        done.append(out)
    return done, failed


# ---- fit ------------------------------------------------------------------------------------

def cmd_fit(args):
    os.makedirs(args.output, exist_ok=True)
    names = native.names.Names(fallback="measurement")

    def job(path):
        stem = _name(names, "fit", os.path.splitext(os.path.basename(path))[0], path)
        out = native.names.inside(args.output, stem + ".json")
        plot = native.names.inside(args.output, stem + ".polar.png")
        native.core.fit_to_files(path, out, plot, eta=args.eta)
        return out

    return _each(args.measurements, "fit", job)


# ---- render ---------------------------------------------------------------------------------

def _views(spec, cameras):
    if spec == "all":
        return list(cameras)
    names = [v.strip() for v in spec.split(",") if v.strip()]
    unknown = [v for v in names if v not in cameras]
    if unknown:
        raise Usage(f"unknown view(s) {', '.join(unknown)} (the views are: {', '.join(cameras)}, or all)")
    return names


def _size(spec):
    m = re.fullmatch(r"(\d+)x(\d+)", spec)
    if not m or not (8 <= int(m.group(1)) <= 8192 and 8 <= int(m.group(2)) <= 8192):
        raise Usage(f"--size {spec}: expected WIDTHxHEIGHT, 8 to 8192 pixels each")
    return int(m.group(1)), int(m.group(2))


def _display_pixels(img):
    """An image's RGBA as a byte image of it holds them: a float image (a 16-bit PNG, which
    Blender loads as linear floats) is sRGB-encoded first, so a sheet of 8- and 16-bit views
    shows them alike."""
    px = np.empty(len(img.pixels), dtype=np.float32)
    img.pixels.foreach_get(px)
    if img.is_float and img.colorspace_settings.name in ("sRGB", "sRGB EOTF"):
        rgba = px.reshape(-1, 4)
        # The core's Standard view transform (the sRGB encoding Blender's byte images hold).
        rgb = np.ascontiguousarray(rgba[:, :3]).ravel()
        codes = np.frombuffer(native.core.standard_view_transform(rgb), dtype=np.uint8)
        rgba[:, :3] = codes.reshape(-1, 3) / 255.0
    return px


def contact_sheet(paths, out, columns=2):
    """One image of the views side by side (row-major, first view top left)."""
    imgs = [bpy.data.images.load(p, check_existing=False) for p in paths]
    try:
        w, h = imgs[0].size
        rows = (len(imgs) + columns - 1) // columns
        sheet = bpy.data.images.new("flakelab contact sheet", w * columns, h * rows, alpha=False)
        grid = np.zeros((h * rows, w * columns, 4), dtype=np.float32)
        for k, img in enumerate(imgs):
            if tuple(img.size) != (w, h):
                raise ValueError(f"contact sheet: {paths[k]} is {img.size[0]}×{img.size[1]}, the first view {w}×{h}")
            col, row = k % columns, rows - 1 - k // columns  # Blender's pixels start bottom left
            grid[row * h:(row + 1) * h, col * w:(col + 1) * w] = _display_pixels(img).reshape(h, w, 4)
        sheet.pixels.foreach_set(grid.ravel())
        sheet.file_format = "PNG"
        with native.files.atomic_path(out) as tmp:
            sheet.filepath_raw = tmp
            sheet.save()
        bpy.data.images.remove(sheet)
    finally:
        for img in imgs:
            bpy.data.images.remove(img)
    return out


def render_still(scene, path):
    """Renders `scene` (not necessarily the window's) from its camera into `path`, atomically
    (a cancelled or failed render leaves the previous image as it was); the scene's output
    path is put back."""
    before = scene.render.filepath
    try:
        with native.files.atomic_path(path) as tmp:
            scene.render.filepath = tmp
            default_scene.render(scene)
    finally:
        scene.render.filepath = before


def render_views(paint_text, out_dir, views, size, samples, sparkle=False, progress=None, environment=None):
    """Renders the default scene's predefined `views` with the paint into out_dir; returns the
    image paths and seconds per view. `progress(k, n)` is called before each view; a truthy
    return cancels. `environment`: (name or file, strength, rotation °) for
    `scene.set_environment`, or None for the default sky."""
    scene = bpy.context.scene
    mat = bpy.data.materials.get("Flakelab Batch Paint") or bpy.data.materials.new("Flakelab Batch Paint")
    built = default_scene.build(scene, mat)
    if environment is not None:
        default_scene.set_environment(scene, *environment)
    mat.flakelab.sparkle = sparkle
    paint_ops.set_paint_text(mat, paint_text)  # the table fitted once, with the sparkle set
    default_scene.configure_render(scene, size[0], size[1], samples, sparkle=sparkle)
    os.makedirs(out_dir, exist_ok=True)
    paths, seconds = [], []
    for k, view in enumerate(views):
        if progress is not None and progress(k, len(views)):
            break
        scene.camera = built["cameras"][view]
        path = native.names.inside(out_dir, f"{view}.png")
        t0 = time.perf_counter()
        render_still(scene, path)
        seconds.append(time.perf_counter() - t0)
        paths.append(path)
    return paths, seconds


def _environment(args):
    """The --environment options as `scene.set_environment` takes them, checked before any work."""
    if args.environment != default_scene.SKY:
        try:
            default_scene.environment_path(args.environment)
        except ValueError as err:
            raise Usage(str(err)) from None
    strength = args.environment_strength
    if (strength is not None and not (math.isfinite(strength) and strength >= 0)) or not math.isfinite(args.environment_rotation):
        raise Usage(f"--environment-strength {strength} / --environment-rotation {args.environment_rotation}: "
                    "a strength ≥ 0 and a finite rotation in degrees are needed")
    lights = {"auto": None, "on": True, "off": False}[args.studio_lights]
    return (args.environment, strength, args.environment_rotation, lights)


def cmd_render(args):
    size = _size(args.size)
    bpy.ops.wm.read_homefile(use_empty=True)
    views = _views(args.views, default_scene.CAMERAS)
    environment = _environment(args)
    os.makedirs(args.output, exist_ok=True)
    names = native.names.Names()

    def job(spec):
        text = _load_paint(spec)
        name = _name(names, "render", json.loads(text)["name"], spec)
        out_dir = native.names.inside(args.output, name)
        paths, seconds = render_views(text, out_dir, views, size, args.samples, args.sparkle, environment=environment)
        sheet = contact_sheet(paths, native.names.inside(out_dir, "contact_sheet.png"))
        print(f"  {name}: " + ", ".join(f"{v} {s:.1f} s" for v, s in zip(views, seconds)) + f" at {size[0]}×{size[1]}, {args.samples} samples")
        return sheet

    return _each(args.paints, "render", job)


# ---- preview --------------------------------------------------------------------------------

def cmd_preview(args):
    """The exact preview of the default scene's views: one G-buffer pass per view (cached in
    --gbuffers, rebuilt when missing, damaged or made for another scene or size), then every
    paint shaded by the core, no Cycles render per paint."""
    size = _size(args.size)
    bpy.ops.wm.read_homefile(use_empty=True)
    views = _views(args.views, default_scene.CAMERAS)
    environment = _environment(args)
    scene = bpy.context.scene
    mat = bpy.data.materials.get("Flakelab Batch Paint") or bpy.data.materials.new("Flakelab Batch Paint")
    built = default_scene.build(scene, mat)
    default_scene.set_environment(scene, *environment)
    gdir = args.gbuffers or os.path.join(args.output, "gbuffers")
    os.makedirs(gdir, exist_ok=True)
    loaded, current = {}, []
    for view in views:
        path = native.names.inside(gdir, f"{view}.exr")
        cam = built["cameras"][view]
        key = preview.scene_key(scene, cam, mat, size)
        try:
            if not os.path.exists(path):
                raise native.core.FlakelabError(f"{path}: no G-buffer yet")
            loaded[view] = native.core.Preview(path, key)
            current.append(view)
        except native.core.FlakelabError as err:
            t0 = time.perf_counter()
            _, summary = preview.render_pass(scene, cam, mat, view, size, path)
            loaded[view] = native.core.Preview(path, key)
            by = "traced by the core" if summary["tracer"] == "core" else f"rendered by Cycles: {summary['why']}"
            print(f"flakelab preview: {view}: building the G-buffer ({err}): pass {time.perf_counter() - t0:.1f} s, {by}")
    if current:
        print(f"flakelab preview: G-buffers in {gdir} are current: {', '.join(current)}")

    names = native.names.Names()
    if not args.gbuffers:
        names.take("gbuffers")  # the default G-buffer folder is no paint's folder

    def job(spec):
        text = _load_paint(spec)
        name = _name(names, "preview", json.loads(text)["name"], spec)
        out_dir = native.names.inside(args.output, name)
        os.makedirs(out_dir, exist_ok=True)
        paths, times = [], []
        for view in views:
            pv = loaded[view]
            out = native.names.inside(out_dir, f"{view}.png")
            t0 = time.perf_counter()
            pv.write_png(text, out, sparkle=args.sparkle)
            times.append(f"{view} {1e3 * (time.perf_counter() - t0):.1f} ms")
            paths.append(out)
        print(f"  {name}: {', '.join(times)} at {size[0]}×{size[1]}")
        return contact_sheet(paths, native.names.inside(out_dir, "contact_sheet.png"))

    return _each(args.paints, "preview", job)


# ---- export ---------------------------------------------------------------------------------

def cmd_export(args):
    if not (args.library or args.materialx or args.materialx_look or args.usd or args.exr):
        raise Usage("export: give --library LIB.blend, --materialx DIR, --materialx-look DIR, --usd DIR and/or --exr DIR")
    # Refused before anything is written: an export whose library this Blender lacks.
    for flag, what, module in ((args.materialx, "--materialx", "MaterialX"), (args.materialx_look, "--materialx-look", "MaterialX"),
                               (args.usd, "--usd", "pxr")):
        if flag and not bundled(module):
            raise Usage(f"export {what}: this Blender ({bpy.app.version_string}) does not bundle the {module} Python module it needs "
                        f"(the bpy 4.2 module ships neither MaterialX nor USD); leave {what} out or use Blender 4.5 or later")
    bpy.ops.wm.read_homefile(use_empty=True)
    mats = []
    names = native.names.Names()

    def job(spec):
        text = _load_paint(spec)
        name = json.loads(text)["name"]
        stem = _name(names, "export", name, spec)
        outs = []
        if args.library:
            mat = material_for(text, f"Flakelab {name}")
            asset_preview(mat)
            mat.asset_mark()
            mat.asset_data.catalog_id = CATALOG_ID
            mat.asset_data.description = f"Flakelab paint '{name}' ({json.loads(text)['provenance']['input'][:200]})"
            for tag in ("flakelab", "paint"):
                mat.asset_data.tags.new(tag, skip_if_exists=True)
            mats.append(mat)
            outs.append(f"{args.library} (material {mat.name!r})")
        said = ""
        if args.library or args.materialx or args.usd:
            # The parameters fitted once per paint, with what survives of each standard (the
            # core's figure), written into its file and printed with it.
            fits = standard_parameters(text)
        if args.library:
            # The plain node tree, for users who want one: the fitted OpenPBR parameters as a
            # Principled BSDF, beside the Flakelab material in a catalog of its own.
            med, p95, _ = fits["openpbr"]["error"]
            # "Principled" before the paint's name, which Blender may cut at 63 bytes.
            plain = export_error.principled(f"Flakelab Principled {name}", fits["openpbr"]["parameters"])
            asset_preview(plain)
            plain.asset_mark()
            plain.asset_data.catalog_id = PLAIN_CATALOG_ID
            plain.asset_data.description = (f"Flakelab paint '{name}' as a plain Principled BSDF (the fitted OpenPBR parameters; "
                                            f"ΔE00 against the paint: median {med:.2f}, p95 {p95:.2f})")
            for tag in ("flakelab", "paint", "principled"):
                plain.asset_data.tags.new(tag, skip_if_exists=True)
            mats.append(plain)
            outs.append(f"{args.library} (material {plain.name!r})")
        if args.materialx:
            os.makedirs(args.materialx, exist_ok=True)
            error = fits["openpbr"]["error"]
            outs.append(write_materialx(text, native.names.inside(args.materialx, stem + ".mtlx"), error, fits["openpbr"]["parameters"]))
            said += f"; the MaterialX file's ΔE00 against the model: median {error[0]:.2f}, p95 {error[1]:.2f}, max {error[2]:.2f}"
        if args.materialx_look:
            os.makedirs(args.materialx_look, exist_ok=True)
            outs.extend(mtlx_look.write_look(text, native.names.inside(args.materialx_look, stem + ".look.mtlx")))
        if args.usd:
            os.makedirs(args.usd, exist_ok=True)
            error = fits["usd_preview_surface"]["error"]
            outs.append(write_usd(text, native.names.inside(args.usd, stem + ".usda"), error, fits["usd_preview_surface"]["parameters"]))
            said += f"; the USD file's ΔE00 against the model: median {error[0]:.2f}, p95 {error[1]:.2f}, max {error[2]:.2f}"
        if args.exr:
            os.makedirs(args.exr, exist_ok=True)
            path = native.names.inside(args.exr, stem + "_table.exr")
            native.core.write_material_exr(text, path)
            outs.append(path)
        return ", ".join(outs) + said

    paints = args.paints
    if args.skip_invalid:
        # A farm's final task: a paint that cannot be read failed its own task already; it is
        # named here and left out of the library, and the others are exported.
        paints = []
        for spec in args.paints:
            try:
                _load_paint(spec)
                paints.append(spec)
            except (native.core.FlakelabError, OSError) as err:
                print(f"flakelab export: {spec}: left out (--skip-invalid): {err}", file=sys.stderr)
    done, failed = _each(paints, "export", job)
    if args.library and mats:
        material.pack_tables()
        lib_dir = os.path.dirname(os.path.abspath(args.library))
        os.makedirs(lib_dir, exist_ok=True)
        with native.files.atomic_path(args.library) as tmp:
            bpy.data.libraries.write(tmp, set(mats), fake_user=True, compress=True)
        native.files.write_text(
            os.path.join(lib_dir, "blender_assets.cats.txt"),
            "# Blender asset catalog definition file (written by Flakelab)\nVERSION 1\n\n"
            f"{CATALOG_ID}:{CATALOG_PATH}:{CATALOG_PATH.replace('/', '-')}\n"
            f"{PLAIN_CATALOG_ID}:{PLAIN_CATALOG_PATH}:{PLAIN_CATALOG_PATH.replace('/', '-')}\n",
        )
        print(f"flakelab export: asset library {args.library} ({len(mats)} materials, catalogs {CATALOG_PATH} and {PLAIN_CATALOG_PATH})")
    return done, failed


def _environment_options(p):
    names = ", ".join((default_scene.SKY,) + default_scene.BUNDLED_ENVIRONMENTS)
    p.add_argument("--environment", default=default_scene.SKY, help=f"the light around the scene: {names} (Blender's bundled HDRIs), or an .exr/.hdr file")
    p.add_argument("--environment-strength", type=float, default=None,
                   help="the environment's strength (default: automatic, 2.5 W/m² on an upward-facing surface)")
    p.add_argument("--environment-rotation", type=float, default=0.0, help="the environment turned about the vertical, degrees")
    p.add_argument("--studio-lights", choices=("auto", "on", "off"), default="auto",
                   help="the default scene's key, fill and rim lights (auto: on under the sky, off under an environment)")


def build_parser():
    p = _Parser(prog="blender --background --command flakelab", description=__doc__.split("\n\n")[0])
    p.add_argument("--verbose", action="store_true", help="print the renderer's own log too (one line per stage and sample)")
    sub = p.add_subparsers(dest="command", required=True)
    f = sub.add_parser("fit", help="one paint JSON per measurement")
    f.add_argument("measurements", nargs="+")
    f.add_argument("-o", "--output", required=True)
    f.add_argument("--eta", type=float)
    f.set_defaults(run=cmd_fit)
    r = sub.add_parser("render", help="the predefined views of the default scene")
    r.add_argument("paints", nargs="+")
    r.add_argument("-o", "--output", required=True)
    r.add_argument("--views", default="all")
    r.add_argument("--size", default="640x480")
    r.add_argument("--samples", type=int, default=32)
    r.add_argument("--sparkle", action="store_true")
    _environment_options(r)
    r.set_defaults(run=cmd_render)
    v = sub.add_parser("preview", help="the predefined views by the exact model, from G-buffers")
    v.add_argument("paints", nargs="+")
    v.add_argument("-o", "--output", required=True)
    v.add_argument("--views", default="all")
    v.add_argument("--size", default="640x480")
    v.add_argument("--sparkle", action="store_true")
    v.add_argument("--gbuffers", help="folder of the G-buffer files (default: OUTPUT/gbuffers)")
    _environment_options(v)
    v.set_defaults(run=cmd_preview)
    e = sub.add_parser("export", help="asset library, MaterialX, USD")
    e.add_argument("paints", nargs="+")
    e.add_argument("--library")
    e.add_argument("--materialx")
    e.add_argument("--materialx-look", help="the full look as MaterialX: DIR/<paint>.look.mtlx reading DIR/<paint>_table.exr by N·V")
    e.add_argument("--usd")
    e.add_argument("--exr")
    e.add_argument("--skip-invalid", action="store_true", help="leave out (and name) paints that cannot be read, instead of failing")
    e.set_defaults(run=cmd_export)
    return p


def main(argv):
    """The registered command; returns the exit status."""
    if native.core is None:
        print(f"flakelab: {native.LOAD_ERROR}", file=sys.stderr)
        return 2
    try:
        args = build_parser().parse_args(list(argv))
        if args.verbose:
            os.environ[default_scene.VERBOSE_ENV] = "1"
        done, failed = args.run(args)
    except Usage as err:
        print(f"flakelab: usage: {err}", file=sys.stderr)
        return 2
    print(f"flakelab {args.command}: {len(done)} done, {len(failed)} failed")
    return 1 if failed else 0
