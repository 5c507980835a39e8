"""Run in a fresh process: install the built extension zip into a private Blender user folder,
enable it, and report what Blender did. Prints one JSON line. Usage: python install_zip.py ZIP"""

import json
import os
import sys
import tempfile

os.environ["BLENDER_USER_RESOURCES"] = tempfile.mkdtemp(prefix="flakelab_install_")
import bpy
import addon_utils

zip_path = sys.argv[1]
result = bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
enabled = "bl_ext.user_default.flakelab" in {a.module for a in bpy.context.preferences.addons}
site = bpy.utils.user_resource("EXTENSIONS", path=".local")
wheel_files = [f for _, _, fs in os.walk(site) for f in fs if f.startswith("_native")] if os.path.isdir(site) else []
out = {
    "result": sorted(result),
    "enabled": enabled,
    "operator": hasattr(bpy.types, "FLAKELAB_OT_fit_measurement"),
    "native_installed_by_blender": bool(wheel_files),
}
if enabled:
    addon_utils.disable("bl_ext.user_default.flakelab", default_set=True)
print(json.dumps(out))
sys.stdout.flush()
os._exit(0)  # bpy can hang at exit with registered classes (BLENDER_NOTES.md)
