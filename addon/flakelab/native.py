"""The native core, or why it is not available. Nothing here touches bpy."""

try:
    import flakelab as core  # the wheel listed in blender_manifest.toml
    from flakelab import files, names  # atomic writes, output names (pure Python, same wheel)

    LOAD_ERROR = None
except Exception as err:  # any import failure must reach the panel, not break registration
    core = files = names = None
    LOAD_ERROR = f"the Flakelab core (native wheel) could not be loaded: {type(err).__name__}: {err}"
