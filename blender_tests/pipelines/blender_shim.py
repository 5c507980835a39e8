"""Stands in for `blender --background --command flakelab ARGS...` on a farm worker, with the
bpy module of the running Python: the add-on is enabled from the source tree (as in conftest.py)
and its registered command runs; the exit status is the command's.

Usage: python blender_shim.py --background --command flakelab ARGS...
"""

import os
import sys
import tempfile

argv = sys.argv[1:]
if argv[:3] != ["--background", "--command", "flakelab"]:
    sys.exit(f"blender_shim: expected --background --command flakelab ..., got {argv[:3]}")
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="flakelab_shim_"))

import bpy  # noqa: E402  (after BLENDER_USER_RESOURCES)
import addon_utils  # noqa: E402  (importable once bpy is)

bpy.context.preferences.extensions.repos.new(name="flakelab_src", module="flakelab_src", custom_directory=os.path.join(ROOT, "addon"), source="USER")
addon_utils.enable("bl_ext.flakelab_src.flakelab", default_set=True, handle_error=None)
from bl_ext.flakelab_src.flakelab import batch  # noqa: E402

sys.exit(batch.main(argv[3:]))
