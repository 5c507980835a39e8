"""The exact fast preview ([Ershov2004] Sect. 8): one Cycles pass per predefined view writes what
the local illumination model needs (position, shading normal, paint mask, per light its
irradiance with shadows) into a G-buffer file next to the .blend; the core then re-shades the
view with the model itself on every slider move (rust/core/src/preview.rs).

bpy stays here: building the pass (and putting every setting back), the scene's digest that
invalidates a cache, and the "Flakelab Preview" image. Every number is the core's."""

import hashlib
import os
import tempfile
import time

import bpy
import numpy as np

from . import native
from .preview_pass import BACKDROP_SAMPLES, PASS_SAMPLES, render, scene_key

IMAGE = "Flakelab Preview"
#: Loaded views are kept up to this many bytes together (and at most 4).
MEMORY_LIMIT = 1_500_000_000


class PreviewState:
    """Everything the preview remembers between calls, in one place (one per Blender session)."""

    def __init__(self):
        #: Loaded views: cache path → native Preview, least recently shown first.
        self.loaded = {}
        #: Set by the depsgraph handler when geometry, a camera, a light or the world changed.
        self.dirty = True
        #: Cache path → the scene key its pass was made for.
        self.keys = {}
        #: Why the last pass was rebuilt (missing, damaged, stale: the core's message).
        self.rebuild_reason = ""
        #: A one-line status for the panel, and the timings of the last refresh (seconds).
        self.status = ""
        self.shade_seconds = 0.0
        self.total_seconds = 0.0
        #: The preview being shown: the material and the view it follows.
        self.material = None
        self.view = None
        self.camera = None
        self.percent = 50

    def follow(self, material=None, view=None, camera=None, percent=None):
        self.material, self.view, self.camera = material, view, camera
        if percent is not None:
            self.percent = percent


state = PreviewState()


def cache_dir():
    """Next to the .blend (`<name>_flakelab_preview/`), or in Blender's temp folder when unsaved."""
    path = bpy.data.filepath
    if path:
        return os.path.join(os.path.dirname(path), os.path.splitext(os.path.basename(path))[0] + "_flakelab_preview")
    return os.path.join(bpy.app.tempdir or tempfile.gettempdir(), "flakelab_preview")


def cache_path(view):
    """The view's G-buffer file. Its name is the view's (a camera's name, flakelab.names); a name
    that had to be changed gets a hash of the view, so two such views keep two files."""
    safe = native.names.safe_name(view, fallback="view")
    if safe != view:
        safe += "-" + hashlib.sha256(view.encode("utf-8", "surrogatepass")).hexdigest()[:8]
    return native.names.inside(cache_dir(), f"{safe}.exr")


def render_pass(scene, camera, mat, view, size, path=None, samples=PASS_SAMPLES, backdrop_samples=BACKDROP_SAMPLES, progress=None, tracer=None):
    """Makes the view's pass (`preview_pass.render`: traced by the core, or Cycles' where the
    core cannot light the rig) in the cache, or at `path`. Returns the file's path and the
    core's summary of it."""
    path = path or cache_path(view)
    key, summary = render(scene, camera, mat, view, size, path, samples, backdrop_samples, progress, tracer)
    state.keys[(path, tuple(size))] = key
    state.loaded.pop(path, None)
    return path, summary

def load(scene, camera, mat, view, size, rebuild=True, progress=None):
    """The view's loaded preview, from memory, from its file, or rebuilt: a missing, damaged or
    stale file is rebuilt (with the reason in `state.status`), never shown."""
    path = cache_path(view)
    if state.dirty:
        state.keys.clear()
        state.dirty = False
    # The digest is remembered per view and size: a new size is a new pass.
    key = state.keys.get((path, tuple(size))) or scene_key(scene, camera, mat, size)
    state.keys[(path, tuple(size))] = key
    pv = state.loaded.get(path)
    if pv is not None and pv.scene_key == key:
        state.loaded[path] = state.loaded.pop(path)  # the most recently shown last
        return pv
    reason = None
    if os.path.exists(path):
        try:
            pv = native.core.Preview(path, key)
        except native.core.FlakelabError as err:
            reason = str(err)
    else:
        reason = f"{path}: no G-buffer yet"
    if reason is not None:
        if not rebuild:
            raise native.core.FlakelabError(reason)
        state.rebuild_reason = reason
        state.status = f"rebuilding the pass: {reason}"
        print(f"Flakelab preview: {state.status}")
        render_pass(scene, camera, mat, view, size, path, progress=progress)
        pv = native.core.Preview(path, key)
    state.loaded.pop(path, None)
    state.loaded[path] = pv
    # Views stay loaded (switching back is one frame), the least recently shown ones dropped
    # beyond 4 views or MEMORY_LIMIT bytes.
    while len(state.loaded) > 1 and (len(state.loaded) > 4 or sum(v.memory_bytes for v in state.loaded.values()) > MEMORY_LIMIT):
        state.loaded.pop(next(iter(state.loaded)))
    return pv


def show(mat, pv, bottom_up=True, sparkle=None):
    """Shades `pv` with the material's paint into the "Flakelab Preview" image (float, linear:
    the Image Editor applies the scene's view transform to it, as to a render)."""
    t0 = time.perf_counter()
    paint = mat.flakelab
    sp = paint.sparkle if sparkle is None else sparkle
    data = pv.shade_linear(paint.paint_json, sparkle=sp, bottom_up=bottom_up)
    t1 = time.perf_counter()
    img = bpy.data.images.get(IMAGE)
    if img is not None and img.is_float and tuple(img.size) != (pv.width, pv.height):
        # Resized in place, not replaced: an Image Editor showing it keeps showing it.
        img.scale(pv.width, pv.height)
    if img is None or tuple(img.size) != (pv.width, pv.height) or not img.is_float:
        if img is not None:
            bpy.data.images.remove(img)
        img = bpy.data.images.new(IMAGE, pv.width, pv.height, alpha=True, float_buffer=True, is_data=False)
        img.colorspace_settings.name = "Linear Rec.709"
        img.use_view_as_render = True
    img.pixels.foreach_set(np.frombuffer(data, dtype=np.float32))
    img.update()
    # Packed (float EXR, lossless; 2–10 ms at the default size): a packed image is not
    # "modified", so Revert and Quit do not ask to save it; a saved .blend keeps the last preview.
    img.pack()
    if not bpy.app.background:
        img.preview_ensure()
        img.preview.reload()  # the panel's thumbnail
    t2 = time.perf_counter()
    state.shade_seconds, state.total_seconds = t1 - t0, t2 - t0
    return img


def view_name(camera):
    return camera.name[len("Flakelab Camera "):] if camera.name.startswith("Flakelab Camera ") else camera.name


def cameras(scene):
    return sorted((o for o in scene.objects if o.type == "CAMERA"), key=lambda o: o.name)


def size_for(scene, percent):
    r = scene.render
    f = percent / 100.0
    return max(8, round(r.resolution_x * f)), max(8, round(r.resolution_y * f))


def refresh(context, mat, camera, percent, rebuild=False, progress=None):
    """Shows the material's paint in the view of `camera`; returns the image. Builds the pass
    first where needed (seconds); afterwards a refresh is a frame of the core's."""
    scene = context.scene
    view = view_name(camera)
    size = size_for(scene, percent)
    if rebuild:
        state.loaded.pop(cache_path(view), None)
        try:
            os.remove(cache_path(view))
        except OSError:
            pass
    pv = load(scene, camera, mat, view, size, progress=progress)
    img = show(mat, pv)
    state.follow(material=mat.name, view=view, camera=camera.name, percent=percent)
    state.status = f"{view}: {pv.width}×{pv.height}, {pv.paint_pixels} paint pixels, {pv.memory_bytes / 1e6:.0f} MB in memory; shaded in {1e3 * state.shade_seconds:.1f} ms"
    return img


def on_paint_changed(mat):
    """Called by paint.set_paint: re-shades the preview when it follows this material."""
    if state.material != mat.name or not state.camera:
        return
    scene = bpy.context.scene
    cam = scene.objects.get(state.camera)
    if cam is None:
        state.follow()
        return
    try:
        refresh(bpy.context, mat, cam, state.percent)
    except (native.core.FlakelabError, ValueError, RuntimeError) as err:
        state.status = f"preview not updated: {err}"


def open_in_image_editor(context, img):
    """Shows `img` in every open Image Editor; where there is none, in a new one split off the
    largest area of the current window (never a new window). False where nothing could show it."""
    shown = False
    wm = context.window_manager
    for win in wm.windows:
        for area in win.screen.areas:
            if area.type == "IMAGE_EDITOR":
                area.spaces.active.image = img
                area.tag_redraw()
                shown = True
    win = context.window
    if shown or bpy.app.background or win is None or not win.screen.areas:
        return shown
    target = max(win.screen.areas, key=lambda a: a.width * a.height)
    before = {a.as_pointer() for a in win.screen.areas}
    try:
        with context.temp_override(window=win, screen=win.screen, area=target):
            bpy.ops.screen.area_split(direction="VERTICAL", factor=0.5)
    except RuntimeError:
        return False
    new = [a for a in win.screen.areas if a.as_pointer() not in before]
    if not new:
        return False
    new[0].type = "IMAGE_EDITOR"
    new[0].spaces.active.image = img
    return True


def _on_depsgraph(scene, depsgraph):
    """Marks the cached keys dirty when geometry, a transform, a camera, a light or the world
    changed (a material's node tree, which every slider move updates, does not count)."""
    for u in depsgraph.updates:
        idb = u.id
        if isinstance(idb, (bpy.types.Light, bpy.types.Camera, bpy.types.World, bpy.types.Mesh)):
            state.dirty = True
            return
        if isinstance(idb, bpy.types.Object) and (u.is_updated_geometry or u.is_updated_transform):
            state.dirty = True
            return


def register():
    bpy.app.handlers.depsgraph_update_post.append(_on_depsgraph)


def unregister():
    if _on_depsgraph in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.remove(_on_depsgraph)
    state.loaded.clear()

