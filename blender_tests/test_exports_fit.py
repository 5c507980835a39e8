"""The core's reference of Cycles' Principled BSDF v2 (`material::principled_eval`, README
"Exports") against Cycles' own renders of it, in the flat-patch scene the material's fidelity is
measured in: the parameters the exports fit (OpenPBR and UsdPreviewSurface of presets), and
parameter sets that switch on what the exports leave off (a base specular with its tint, plain
GGX), at the in-plane and out-of-plane fidelity geometries. Blender 4.2–4.4 and 4.5+ layer the
coat differently; the reference follows the running version. To 1e-3 relative in 4.2, 4.5 and
5.0 (measured 4.9e-4 at worst); Blender 5.3 attenuates what lies under a rough coat at grazing
views by up to 2.4 % less (measured against 4.5's own renders: 0.4 % at coat roughness 0.1, 2.4 %
at 0.6, the coat's own lobe unchanged), a change the reference does not follow: 3e-2 there."""


import bpy
import flakelab
import pytest
from conftest import render_reflectance
from flakelab import _native


def _sets():
    out = {}
    for name in ("gold-metallic", "white-pearl", "blue-metallic"):
        fits = flakelab.standard_parameters(_native.preset(name))
        out[f"{name} OpenPBR"] = (fits["openpbr"]["parameters"], True)
        out[f"{name} USD"] = (fits["usd_preview_surface"]["parameters"], True)
    base = dict(out["gold-metallic OpenPBR"][0])
    out["base specular, tinted"] = (dict(base, base_metalness=0.4, specular_weight=1.0, specular_ior=1.45, specular_color=[0.8, 0.9, 1.0]), True)
    out["plain GGX metal, coloured coat"] = (dict(base, base_metalness=0.8, coat_color=[0.9, 0.7, 0.5], coat_roughness=0.2), False)
    return out


SETS = _sets()


@pytest.mark.parametrize("name", sorted(SETS))
def test_the_core_principled_bsdf_is_cycles_own(patch_scene, name):
    from bl_ext.flakelab_src.flakelab import export_error

    scene, obj, mat, cam, sun, path = patch_scene
    params, multiscatter = SETS[name]
    pm = export_error.principled("Reference", params)
    next(n for n in pm.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled").distribution = "MULTI_GGX" if multiscatter else "GGX"
    geo = list(_native.fidelity_geometries()) + list(_native.fidelity_geometries_out_of_plane())
    obj.data.materials[0] = pm
    try:
        cycles = [render_reflectance(scene, cam, sun, path, wi, wo) for wi, wo in geo]
    finally:
        obj.data.materials[0] = mat
        bpy.data.materials.remove(pm)
    ref = flakelab.principled_eval(params, [g[0] for g in geo], [g[1] for g in geo], blender=bpy.app.version[:2], multiscatter=multiscatter)
    peak = max(max(v) for v in ref)
    worst = max(abs(c - r) / max(abs(r), 1e-3 * peak) for got, want in zip(cycles, ref) for c, r in zip(got, want))
    print(f"\n{name}: the core's Principled BSDF against Cycles {bpy.app.version_string}: {worst:.2e} relative at worst over {len(geo)} geometries")
    assert worst <= (3e-2 if tuple(bpy.app.version[:2]) > (5, 0) else 1e-3), (name, worst)
