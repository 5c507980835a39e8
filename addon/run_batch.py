"""The extension's batch command through the bpy module (no Blender binary needed):

    .venv/bin/python addon/run_batch.py fit MEAS.csv -o paints/
    .venv/bin/python addon/run_batch.py render paints/*.json --views front,side -o renders/

exactly as `blender --background --command flakelab ...` (same arguments, same exit status); the
add-on is loaded from this source tree.
"""

import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
# The add-on's folder `flakelab` lives here and must not shadow the installed `flakelab` package.
sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.getcwd()) != HERE]
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="flakelab_batch_"))
import bpy  # noqa: E402  (bpy first: it makes addon_utils importable)
import addon_utils  # noqa: E402


def load():
    prefs = bpy.context.preferences.extensions
    if "flakelab_src" not in {r.module for r in prefs.repos}:
        prefs.repos.new(name="flakelab_src", module="flakelab_src", custom_directory=HERE, source="USER")
    addon_utils.enable("bl_ext.flakelab_src.flakelab", default_set=True)
    from bl_ext.flakelab_src.flakelab import batch

    return batch


if __name__ == "__main__":
    sys.exit(load().main(sys.argv[1:]))
