"""The add-on's surface: the permissions it asks for, what its code can reach, and what a
session writes. A paint or a .blend is data: nothing in them is executed, nothing goes to the
network, and every file a session writes lies in the .blend's folder or Blender's temp folder."""

import ast
import os
import subprocess
import sys
import tomllib

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ADDON = os.path.join(ROOT, "addon", "flakelab")

#: Modules an add-on needs for the network, for running programs, or for loading code.
FORBIDDEN_MODULES = {"socket", "ssl", "http", "urllib", "requests", "ftplib", "smtplib", "xmlrpc", "subprocess", "ctypes", "pickle", "marshal", "runpy", "importlib"}
#: Built-ins that execute text as code, and os functions that run programs.
FORBIDDEN_BUILTINS = {"eval", "exec", "compile", "__import__"}
FORBIDDEN_OS = {"system", "popen", "spawnv", "spawnl", "execv", "execl", "startfile"}


def test_the_manifest_asks_for_files_only():
    with open(os.path.join(ADDON, "blender_manifest.toml"), "rb") as f:
        manifest = tomllib.load(f)
    assert set(manifest.get("permissions", {})) == {"files"}, manifest.get("permissions")


def test_the_code_reaches_no_network_and_executes_nothing():
    found = []
    for name in sorted(os.listdir(ADDON)):
        if not name.endswith(".py"):
            continue
        path = os.path.join(ADDON, name)
        with open(path, encoding="utf-8") as f:
            tree = ast.parse(f.read(), path)
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                mods = [node.module or ""] if node.level == 0 else []
            else:
                mods = []
            found += [f"{name}:{node.lineno} imports {m}" for m in mods if m.split(".")[0] in FORBIDDEN_MODULES]
            if isinstance(node, ast.Call):
                fn = node.func
                if isinstance(fn, ast.Name) and fn.id in FORBIDDEN_BUILTINS:
                    found.append(f"{name}:{node.lineno} calls {fn.id}")
                if isinstance(fn, ast.Attribute) and fn.attr in FORBIDDEN_OS and isinstance(fn.value, ast.Name) and fn.value.id == "os":
                    found.append(f"{name}:{node.lineno} calls os.{fn.attr}")
    assert not found, found


SESSION = r"""
import os, sys, json
os.environ["BLENDER_USER_RESOURCES"] = sys.argv[1]
import bpy, addon_utils
prefs = bpy.context.preferences.extensions
prefs.repos.new(name="flakelab_src", module="flakelab_src", custom_directory=sys.argv[2], source="USER")
addon_utils.enable("bl_ext.flakelab_src.flakelab", default_set=True, handle_error=None)
from bl_ext.flakelab_src.flakelab import paint, preview, scene
bpy.ops.wm.read_homefile(use_empty=True)
mat = bpy.data.materials.new("Paint")
with bpy.context.temp_override(material=mat):
    assert bpy.ops.flakelab.load_preset(preset="blue-metallic") == {"FINISHED"}
mat.flakelab.glitter_spread = 7.0
mat.flakelab.sparkle = True
built = scene.build(bpy.context.scene, mat)
scene.configure_render(bpy.context.scene, 32, 24, 1)
blend = os.path.join(sys.argv[3], "design.blend")
bpy.ops.wm.save_as_mainfile(filepath=blend)
cam = built["cameras"]["three_quarter"]
preview.refresh(bpy.context, mat, cam, 100)
mat.flakelab.shade_hue = 200.0
bpy.ops.wm.save_mainfile()
bpy.ops.wm.open_mainfile(filepath=blend)
print("TEMPDIR", bpy.app.tempdir)
"""


def _files(root):
    out = set()
    for d, _, names in os.walk(root):
        out.update(os.path.join(d, n) for n in names)
    return out


def test_a_session_writes_only_next_to_the_blend_and_in_the_temp_folder(tmp_path):
    """A Blender session with every folder of its own (home, working folder, temp, user
    resources): it loads a preset, moves sliders, builds the default scene, saves, renders an
    exact-preview pass and saves again. Every file it leaves is in the .blend's folder, Blender's
    temp folder or Blender's own user resources — none in the home or the working folder."""
    dirs = {k: tmp_path / k for k in ("home", "cwd", "tmp", "user", "project")}
    for d in dirs.values():
        d.mkdir()
    env = dict(os.environ, HOME=str(dirs["home"]), TMPDIR=str(dirs["tmp"]), TMP=str(dirs["tmp"]), TEMP=str(dirs["tmp"]))
    script = tmp_path / "session.py"
    script.write_text(SESSION)
    before_repo = _files(os.path.join(ROOT, "addon"))
    r = subprocess.run([sys.executable, str(script), str(dirs["user"]), os.path.join(ROOT, "addon"), str(dirs["project"])],
                       cwd=dirs["cwd"], env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    written = _files(tmp_path) - {str(script)}
    # Blender's own, not the add-on's: Blender 5.3 writes a freedesktop thumbnail of each
    # .blend it saves into ~/.cache/thumbnails.
    allowed = (str(dirs["project"]), str(dirs["tmp"]), str(dirs["user"]), str(dirs["home"] / ".cache" / "thumbnails"))
    outside = sorted(p for p in written if not p.startswith(allowed))
    assert not outside, outside
    project = sorted(os.path.relpath(p, dirs["project"]) for p in written if p.startswith(str(dirs["project"])))
    assert "design.blend" in project and any(p.startswith("design_flakelab_preview") for p in project), project
    # The add-on's own folder is not written to (no caches beside the code, Python's aside).
    assert {p for p in _files(os.path.join(ROOT, "addon")) - before_repo if "__pycache__" not in p} == set()
