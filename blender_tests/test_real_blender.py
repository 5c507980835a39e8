"""The extension in a real Blender binary: Debian 13's Blender 4.3 in a
chroot (Python 3.13, numpy 2, so this also proves the one-wheel claim). The built zip installs
with `blender --command extension install-file`, enables, works, and its panel draws; a
screenshot of Blender's window under Xvfb with the panel open is written to
out/screenshots/blender-4.3-material-panel.png.

Needs root (chroot) and the Debian package mirror the first time (blender_tests/real/
setup_chroot.sh builds the chroot in /var/tmp/flakelab-trixie, or $FLAKELAB_CHROOT, ≈ 2 min).
FLAKELAB_SKIP_REAL_BLENDER=1 skips these tests, saying so."""

import glob
import json
import os
import shutil
import subprocess
import sys
import time

import bpy
import flakelab
import pytest

from conftest import ROOT

CHROOT = os.environ.get("FLAKELAB_CHROOT", "/var/tmp/flakelab-trixie")
HERE = os.path.join(ROOT, "blender_tests", "real")
SHOT = os.path.join(ROOT, "out", "screenshots", "blender-4.3-material-panel.png")

pytestmark = pytest.mark.skipif(os.environ.get("FLAKELAB_SKIP_REAL_BLENDER") == "1", reason="FLAKELAB_SKIP_REAL_BLENDER=1")


def in_chroot(*cmd, timeout=300, env=None):
    e = ["env", "HOME=/root", "LANG=C.UTF-8", *(f"{k}={v}" for k, v in (env or {}).items())]
    return subprocess.run(["chroot", CHROOT, *e, *cmd], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    if os.geteuid() != 0:
        pytest.skip("the real-Blender tests need root (chroot)")
    r = subprocess.run(["sh", os.path.join(HERE, "setup_chroot.sh"), CHROOT], capture_output=True, text=True, timeout=1200)
    assert r.returncode == 0, f"could not set up the Debian 13 chroot: {r.stdout}{r.stderr}"
    out = tmp_path_factory.mktemp("zip")
    r = subprocess.run([sys.executable, os.path.join(ROOT, "addon", "build.py"), "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    zip_path = glob.glob(str(out / "flakelab-*.zip"))[0]
    shutil.copy(zip_path, os.path.join(CHROOT, "tmp", "flakelab.zip"))
    for f in ("check_install.py", "screenshot.py", "screenshot_preview.py", "screenshot_views.py", "eevee_ortho.py", "eevee_sweep.py"):
        shutil.copy(os.path.join(HERE, f), os.path.join(CHROOT, "tmp", f))
    shutil.rmtree(os.path.join(CHROOT, "root", ".config", "blender"), ignore_errors=True)
    # Not --factory-startup: the enabled extension is saved in the preferences, so that
    # `--command flakelab` exists in the next runs.
    r = in_chroot("blender", "--background", "--command", "extension", "install-file",
                  "--repo", "user_default", "--enable", "/tmp/flakelab.zip")
    assert r.returncode == 0, f"extension install-file failed:\n{r.stdout}\n{r.stderr}"
    return r


def test_zip_installs_enables_and_works_in_blender_4_3(installed):
    r = in_chroot("blender", "--background", "--factory-startup", "--python-exit-code", "1", "--python", "/tmp/check_install.py")
    line = next((l for l in r.stdout.splitlines() if l.startswith("FLAKELAB_OK ")), None)
    assert r.returncode == 0 and line, f"{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    seen = json.loads(line[len("FLAKELAB_OK "):])
    print(f"\nreal Blender: {seen}")
    assert seen["blender"].startswith("4.3") and seen["python"].startswith("3.13") and seen["numpy"].startswith("2.")
    assert "ShaderNodeGroup" in seen["nodes"]
    # The panel drew, in 4.3, the texts it draws here (4.5, the add-on from the source tree) for
    # the same steps, and they hold the paint's figures as the core computes them.
    labels = seen["labels"]
    assert labels == host_panel_labels(), labels
    paint = flakelab.preset("gold-metallic")
    moved, report = flakelab.design(paint, ["glitter_spread=9"])
    spread = report["ranges"]["glitter_spread"]
    assert labels[0] == "Paint: gold-metallic  (from preset:gold-metallic)", labels
    assert f"Clear binder: refractive index {paint['effective']['eta']:.2f}" in labels, labels
    assert f"Flop index {flakelab.measure(moved)['flop_index']:.1f} (0 solid colour … 15+ strong metallic flop)" in labels, labels
    assert f"feasible {spread['lo']:.4g} – {spread['hi']:.4g}°" in labels, labels


def host_panel_labels():
    """What check_install.py does (gold preset, glitter spread 9°, the panel drawn), in this
    process's Blender: the texts the panel draws."""
    import types

    from bl_ext.flakelab_src.flakelab import panels, preview
    from test_addon import RecordingLayout

    bpy.ops.wm.read_homefile(use_empty=True)
    mesh = bpy.data.meshes.new("panel")
    obj = bpy.data.objects.new("panel", mesh)
    bpy.context.scene.collection.objects.link(obj)
    mat = bpy.data.materials.new("Paint")
    mesh.materials.append(mat)
    with bpy.context.temp_override(object=obj, active_object=obj, material=mat):
        assert bpy.ops.flakelab.load_preset(preset="gold-metallic") == {"FINISHED"}
    mat.flakelab.glitter_spread = 9.0
    layout = RecordingLayout()
    ctx = types.SimpleNamespace(material=mat, scene=bpy.context.scene, region=None, preferences=None)
    # A fresh Blender has no preview yet: the preview tests before this one leave their status.
    shown, preview.state = preview.state, preview.PreviewState()
    try:
        panels.FLAKELAB_PT_paint.draw(types.SimpleNamespace(layout=layout), ctx)
    finally:
        preview.state = shown
    return layout.texts


def in_window(script, display, timeout, tag=None, screen="1600x900", blender_args=(), script_args=(), name=None):
    """Runs `script` (copied into the chroot's /tmp) in the real Blender with a window on an Xvfb
    display of `screen` pixels, the screenshot's path and `script_args` after `--`; returns (the
    screenshot's path in the chroot, Blender's output, the JSON of its line `tag {…}` or None)."""
    name = name or os.path.splitext(script)[0].replace("screenshot", "shot")
    shot_in = os.path.join(CHROOT, "tmp", f"{name}.png")
    crash_log = os.path.join(CHROOT, "tmp", "blender.crash.txt")
    for attempt in (1, 2):
        xvfb = subprocess.Popen(["chroot", CHROOT, "Xvfb", display, "-screen", "0", f"{screen}x24", "-nolisten", "tcp"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            time.sleep(2)
            for old in (shot_in, crash_log):
                if os.path.exists(old):
                    os.remove(old)
            r = in_chroot("blender", "--factory-startup", *blender_args, "--python", f"/tmp/{script}", "--", f"/tmp/{name}.png", *script_args,
                          env={"DISPLAY": display}, timeout=timeout)
        finally:
            xvfb.terminate()
            xvfb.wait(timeout=10)
        line = next((l for l in r.stdout.splitlines() if tag and l.startswith(tag + " ")), None)
        if os.path.exists(shot_in) and (line or not tag):
            break
        # Blender 4.3 under Xvfb (software GL) once crashed in its own code mid-script, in one
        # make test of several (no frame of the extension's native library in the backtrace; the
        # same test passed alone four times after). Such a crash gets one more try, said aloud; a
        # crash with a frame of the native library, or a second crash, fails.
        crash = open(crash_log).read() if os.path.exists(crash_log) else ""
        if attempt == 2 or not crash or "_native" in crash:
            break
        print(f"{script}: Blender crashed in its own code (backtrace without the extension's library); trying once more:\n{crash[:600]}")
    assert os.path.exists(shot_in) and (line or not tag), f"no screenshot or report:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return shot_in, r, json.loads(line[len(tag) + 1:]) if line else None


def test_screenshot_of_the_panel_under_xvfb(installed):
    # 1200 px high: the whole panel, the Readings' L* plot included, at Blender's UI scale 0.62.
    shot_in, _r, _ = in_window("screenshot.py", ":77", 240, screen="1600x1200")
    os.makedirs(os.path.dirname(SHOT), exist_ok=True)
    shutil.copy(shot_in, SHOT)
    img = bpy.data.images.load(SHOT, check_existing=False)
    w, h = img.size
    px = list(img.pixels[:])
    bpy.data.images.remove(img)
    lum = [px[i] + px[i + 1] + px[i + 2] for i in range(0, len(px), 4 * 97)]
    mean = sum(lum) / len(lum)
    std = (sum((v - mean) ** 2 for v in lum) / len(lum)) ** 0.5
    print(f"\nscreenshot {SHOT}: {w}×{h}, mean {mean:.3f}, std {std:.3f}")
    # A sanity bound (the window is not blank); its value is not measured here (needs the chroot).
    assert (w, h) == (1600, 1200) and std > 0.05, "the screenshot is blank or uniform"


def test_a_colour_picked_in_blender_s_picker_under_xvfb(installed):
    """Simulated clicks (Blender's --enable-event-simulate) open the colour picker on the shade
    swatch and pick a colour in its wheel: one design move of the shade's hue, saturation and
    lightness, the glitter kept, the swatch the new HSL; photographed with the picker open."""
    import colorsys

    shot_in, _r, seen = in_window("screenshot.py", ":81", 240, tag="FLAKELAB_PICK", screen="1600x1200",
                                  blender_args=("--enable-event-simulate",), script_args=("pick",), name="shot_pick")
    shutil.copy(shot_in, SHOT.replace("material-panel", "colour-pick"))
    before, after = seen["before"], seen["after"]
    print(f"\ncolour pick: {before} → {after}")
    # The click in the wheel, right of its centre, turns the hue and saturates the shade
    # (measured 206.3° → 252.3°, saturation 0.133 → 0.771): a move, not a click that missed.
    assert abs(after["hue"] - before["hue"]) > 10.0 and after["saturation"] > before["saturation"] + 0.2, (before, after)
    # The glitter stays (decoupled to the core's 1e-6, measured equal here).
    assert after["glitter_intensity"] == pytest.approx(before["glitter_intensity"], abs=1e-9)
    # The swatch is the attributes' HSL as linear RGB (float32 storage: 1e-5).
    h, lum, sat = colorsys.rgb_to_hls(*after["colour"])
    assert (360.0 * h, sat, lum) == pytest.approx((after["hue"], after["saturation"], after["lightness"]), abs=1e-4)


def test_exact_preview_in_blender_4_3_under_xvfb(installed):
    """The panel's Exact Preview in the real binary: the pass built in Blender's own process, the
    image shown in an Image Editor, a slider move re-shading it; the screenshot is written to
    out/screenshots/blender-4.3-exact-preview.png."""
    shot_in, r, seen = in_window("screenshot_preview.py", ":78", 400, "FLAKELAB_PREVIEW")
    print(f"\nreal Blender preview: {seen}")
    assert seen.get("operator") == ["FINISHED"] and seen["image"] == [384, 288] and seen["shown"], f"{seen}\n{r.stderr[-3000:]}"
    assert seen["slider_changed_preview"], seen
    shutil.copy(shot_in, SHOT.replace("material-panel", "exact-preview"))


def test_predefined_views_from_the_studio_in_blender_4_3_under_xvfb(installed):
    """Render Predefined Views in the real binary's window, on the startup file: the views come
    from the Flakelab Studio, the user's scene keeps its objects and settings, the contact sheet
    shows in an Image Editor of the same window; the screenshot is written to
    out/screenshots/blender-4.3-studio-views.png."""
    shutil.rmtree(os.path.join(CHROOT, "tmp", "flakelab_views_shot"), ignore_errors=True)
    shot_in, _r, seen = in_window("screenshot_views.py", ":79", 400, "FLAKELAB_VIEWS")
    print(f"\nreal Blender views: {seen}")
    assert seen["operator"] == ["FINISHED"], seen
    assert seen["files"] == ["close_up.png", "contact_sheet.png", "front.png", "side.png", "three_quarter.png"], seen
    assert seen["objects_after"] == seen["objects_before"] == ["Camera", "Cube", "Light"], seen
    assert (seen["engine_after"], seen["resolution_after"]) == (seen["engine_before"], seen["resolution_before"]), seen
    assert seen["scenes"] == ["Flakelab Studio", "Scene"] and seen["window_scene"] == "Scene", seen
    assert seen["windows"] == 1 and seen["image_editor"] == ["contact_sheet.png"], seen
    shutil.copy(shot_in, SHOT.replace("material-panel", "studio-views"))


def test_eevee_renders_the_paint_under_an_orthographic_camera(installed):
    """EEVEE's Geometry → Incoming is wrong under an orthographic camera (the paint rendered black:
    the table was read at its grazing column). The material's EEVEE output reads the view from the
    camera, so an orthographic view renders what a perspective one from the same direction does;
    the sphere's render is written to out/screenshots/blender-4.3-eevee-ortho.png."""
    shot_in, r, seen = in_window("eevee_ortho.py", ":80", 400, "EEVEE_ORTHO")
    print(f"\nreal Blender EEVEE, orthographic vs perspective: {seen}")
    ortho, persp, model = seen["ortho"], seen["persp"], seen["model"]
    for c in range(3):
        # Not black: EEVEE is a preview of the model (README "The paint material": ΔE00 median
        # 2–5), and the model's value here is 0.02–0.03; 0.3× the model is far above the 0 of
        # the failure.
        assert ortho[c] > 0.3 * model[c], f"EEVEE orthographic channel {c}: {ortho[c]} against the model's {model[c]}"
        # The centre pixel looks along the same direction in both cameras; what differs is only
        # how EEVEE derives the view (measured: identical in float32; 1e-4 leaves float32 rounding).
        assert abs(ortho[c] - persp[c]) <= 1e-4 * persp[c], f"EEVEE channel {c}: orthographic {ortho[c]} vs perspective {persp[c]}"
    shutil.copy(shot_in, SHOT.replace("material-panel", "eevee-ortho"))


def test_batch_command_in_blender_4_3(installed, tmp_path):
    """`blender --background --command flakelab fit ...` for real: a bad file among good ones."""
    tmp = os.path.join(CHROOT, "tmp", "flakelab_batch")
    shutil.rmtree(tmp, ignore_errors=True)
    os.makedirs(tmp)
    flakelab.write_paper_grid(flakelab.paint_from_effective("ref", (0.3, 0.08, 0.05), (0.2, 0.12, 0.05), 6.0, 1.5, 0.05), os.path.join(tmp, "good.csv"))
    with open(os.path.join(tmp, "bad.csv"), "w") as f:
        f.write("sigma_deg,theta_deg,phi_deg,r,g,b\n0,0,0,abc,1,1\n")
    r = in_chroot("blender", "--background", "--command", "flakelab", "fit", "/tmp/flakelab_batch/good.csv",
                  "/tmp/flakelab_batch/bad.csv", "-o", "/tmp/flakelab_batch/paints")
    print(f"\n{r.stdout[-600:]}{r.stderr[-600:]}")
    assert r.returncode == 1, f"one of two inputs failed, so exit 1:\n{r.stdout}\n{r.stderr}"
    assert "bad.csv:2" in r.stderr and "1 done, 1 failed" in r.stdout
    with open(os.path.join(tmp, "paints", "good.json"), encoding="utf-8") as f:
        paint = json.load(f)
    assert paint["format"] == "flakelab.paint/2" and paint["fit"]["samples"] == 733


def test_flamenco_job_type_tasks_in_blender_4_3(installed, tmp_path):
    """The Flamenco job type's tasks (compiled by node against the stand-in of Flamenco's API,
    as in test_pipelines.py) run on the real binary, a worker's `{blender}`: two good paints and
    a bad one; the bad one fails its own task only."""
    node = shutil.which("node")
    assert node, "node (a JavaScript engine) is needed to compile the Flamenco job type"
    tmp = os.path.join(CHROOT, "tmp", "flakelab_farm")
    shutil.rmtree(tmp, ignore_errors=True)
    os.makedirs(os.path.join(tmp, "paints"))
    for name in ("gold-metallic", "white-pearl"):
        flakelab.write_paint(flakelab.preset(name), os.path.join(tmp, "paints", f"{name}.json"))
    with open(os.path.join(tmp, "paints", "bad.json"), "w") as f:
        f.write('{"format": "flakelab.paint/2"')
    settings = {"paints_dir": "/tmp/flakelab_farm/paints", "paints": "gold-metallic.json\nbad.json\nwhite-pearl.json",
                "output_dir": "/tmp/flakelab_farm/out", "views": "front", "size": "48x36", "samples": 2}
    sf = tmp_path / "settings.json"
    sf.write_text(json.dumps(settings))
    r = subprocess.run([node, os.path.join(ROOT, "blender_tests", "pipelines", "flamenco_standin.js"),
                        os.path.join(ROOT, "pipelines", "flamenco", "flakelab.js"), str(sf)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    status = {}
    for task in json.loads(r.stdout)["tasks"]:
        for cmd in task["commands"]:
            args = cmd["parameters"]["args"]
            if args[3] == "export":  # Debian's 4.3 build: whether it bundles MaterialX and USD for Python decides
                probe = in_chroot("blender", "--background", "--factory-startup", "--python-expr",
                                  "import sys\ntry:\n import MaterialX, pxr\nexcept ImportError:\n sys.exit(3)", "--python-exit-code", "3")
                if probe.returncode == 3:
                    args = [a for k, a in enumerate(args) if a not in ("--materialx", "--usd") and args[k - 1] not in ("--materialx", "--usd")]
            rr = in_chroot("blender", *args, timeout=900)
            status[task["name"]] = rr.returncode
    print(f"\nFlamenco tasks on Blender 4.3: {status}")
    assert status == {"render gold-metallic": 0, "render bad": 1, "render white-pearl": 0, "export library": 0}, status
    for name in ("gold-metallic", "white-pearl"):
        assert sorted(os.listdir(os.path.join(tmp, "out", "views", name))) == ["contact_sheet.png", "front.png"]
    assert sorted(os.listdir(os.path.join(tmp, "out", "tables"))) == ["gold-metallic_table.exr", "white-pearl_table.exr"]
    # The library 4.3 wrote holds the two good paints as assets, each the paint file's paint.
    lib = os.path.join(tmp, "out", "library", "flakelab_paints.blend")
    bpy.ops.wm.read_homefile(use_empty=True)
    with bpy.data.libraries.load(lib, assets_only=True) as (src, dst):
        assert sorted(src.materials) == ["Flakelab Principled gold-metallic", "Flakelab Principled white-pearl",
                                         "Flakelab gold-metallic", "Flakelab white-pearl"], src.materials
        dst.materials = [m for m in src.materials if not m.startswith("Flakelab Principled ")]
    for m in dst.materials:
        name = m.name[len("Flakelab "):]
        assert m.asset_data is not None and json.loads(m.flakelab.paint_json) == flakelab.preset(name), name
