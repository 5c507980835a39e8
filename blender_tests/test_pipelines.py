"""The farm pipelines as shipped (pipelines/): the Flamenco 3 job type compiled by a JavaScript
engine (node) against a stand-in of Flamenco's `author` API (pipelines/flamenco_standin.js), the
Open Job Description template validated by `openjd-model` and run by `openjd-cli`. Every task
they produce runs, in order, as a worker would run it, with this bpy as Blender
(pipelines/blender_shim.py); two good paints and a bad one. The outputs are the batch command's —
the exports byte for byte, the renders up to Cycles' sampling noise — and the bad paint fails
its own task only."""

import hashlib
import json
import os
import shutil
import subprocess
import sys

import bpy
import flakelab
import numpy as np
import pytest

from conftest import ROOT

HERE = os.path.join(ROOT, "blender_tests", "pipelines")
SIZE, SAMPLES, VIEWS = "48x36", "2", "front,three_quarter"
NODE = shutil.which("node")
#: openjd-cli (with openjd-model), a test-only tool installed into .venv by the Makefile; the
#: Blender passes of other versions use that one too.
OPENJD = os.path.join(ROOT, ".venv", "bin", "openjd")


@pytest.fixture(scope="module")
def farm(tmp_path_factory):
    """Paint files (two good, one bad), their list, and a `blender` executable for the tasks."""
    d = tmp_path_factory.mktemp("farm")
    paints = d / "paints"
    paints.mkdir()
    for name in ("gold-metallic", "white-pearl"):
        flakelab.write_paint(flakelab.preset(name), paints / f"{name}.json")
    (paints / "bad.json").write_text('{"format": "flakelab.paint/2", "name": "bad"')  # cut short
    names = ["gold-metallic.json", "bad.json", "white-pearl.json"]
    (paints / "list.txt").write_text("# the paints of this job\n" + "\n".join(names) + "\n")
    blender = d / "blender"
    blender.write_text(f'#!/bin/sh\nexec "{sys.executable}" "{os.path.join(HERE, "blender_shim.py")}" "$@"\n')
    blender.chmod(0o755)
    return d, paints, names, str(blender)


def files(root):
    """{relative path: SHA-256} of every file below root; renders (PNG) by their pixels, tables
    (EXR) by header and pixels, the asset library .blend by its materials (Blender writes a
    timestamp into it)."""
    out = {}
    for d, _, names in os.walk(root):
        for n in names:
            p = os.path.join(d, n)
            rel = os.path.relpath(p, root)
            if n.endswith(".png"):
                out[rel] = Pixels(p)
            elif n.endswith("_table.exr"):
                # By content: the EXR writer may store its blocks in another order each time.
                header, pixels = flakelab.read_material_exr(p)
                out[rel] = (header, list(pixels))
            elif n.endswith(".blend"):
                with bpy.data.libraries.load(p, assets_only=True) as (src, _dst):
                    out[rel] = sorted(src.materials)
            else:
                with open(p, "rb") as f:
                    out[rel] = hashlib.sha256(f.read()).hexdigest()
    return out


class Pixels:
    """A rendered image, equal to another of the same size whose pixels differ by Cycles'
    sampling noise only: two renders of one scene in two processes are not bit-identical (2
    samples here), so equal means a mean absolute difference ≤ 0.03 and means within 0.01 (kept:
    on a 2-core machine the 12 compared renders came out bit-identical, measured 0, so the noise
    the bound is for was not measured)."""

    def __init__(self, path):
        img = bpy.data.images.load(path, check_existing=False)
        self.size, self.px = tuple(img.size), np.array(img.pixels[:], dtype=np.float32)
        bpy.data.images.remove(img)

    def __eq__(self, other):
        if not isinstance(other, Pixels) or self.size != other.size:
            return False
        return float(np.abs(self.px - other.px).mean()) <= 0.03 and abs(float(self.px.mean() - other.px.mean())) <= 0.01

    def __repr__(self):
        return f"<{self.size[0]}×{self.size[1]} image, mean {self.px.mean():.4f}>"


@pytest.fixture(scope="module")
def reference(farm):
    """What the batch command itself writes for the good paints: the renders and the exports."""
    d, paints, names, blender = farm
    out = d / "reference"
    good = [str(paints / n) for n in names if n != "bad.json"]
    r = subprocess.run([blender, "--background", "--command", "flakelab", "render", *good, "-o", str(out / "views"),
                        "--views", VIEWS, "--size", SIZE, "--samples", SAMPLES], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    exports = _export_args(out)
    r = subprocess.run([blender, "--background", "--command", "flakelab", "export", *good, *exports], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return files(out)


def _export_args(out):
    from bl_ext.flakelab_src.flakelab import batch

    args = ["--library", str(out / "library" / "flakelab_paints.blend"), "--exr", str(out / "tables")]
    if batch.bundled("MaterialX") and batch.bundled("pxr"):
        args += ["--materialx", str(out / "materialx"), "--usd", str(out / "usd")]
    return args


def test_the_flamenco_job_type_runs_as_shipped(farm, reference, tmp_path):
    assert NODE, "node (a JavaScript engine) is needed to compile the Flamenco job type"
    d, paints, names, blender = farm
    out = tmp_path / "out"
    settings = {"paints_dir": str(paints), "paints": "\n".join(names), "output_dir": str(out),
                "views": VIEWS, "size": SIZE, "samples": int(SAMPLES)}
    sf = tmp_path / "settings.json"
    sf.write_text(json.dumps(settings))
    r = subprocess.run([NODE, os.path.join(HERE, "flamenco_standin.js"), os.path.join(ROOT, "pipelines", "flamenco", "flakelab.js"), str(sf)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    job = json.loads(r.stdout)
    assert [t["name"] for t in job["tasks"]] == ["render gold-metallic", "render bad", "render white-pearl", "export library"]
    status = {}
    for task in job["tasks"]:  # in order; a task runs once its dependencies completed
        assert all(status.get(dep) == 0 for dep in task["dependencies"]), task
        for cmd in task["commands"]:
            assert cmd["type"] == "exec" and cmd["parameters"]["exe"] == "{blender}"
            args = cmd["parameters"]["args"]
            if args[3] == "export" and not any(a.endswith("materialx") for a in _export_args(out)):
                args = _without(args, "--materialx", "--usd")  # this Blender bundles neither
            rr = subprocess.run([blender, *args], capture_output=True, text=True, timeout=900)
            status[task["name"]] = rr.returncode
            if task["name"] == "export library":
                assert "bad.json: left out (--skip-invalid)" in rr.stderr, rr.stderr[-2000:]
    assert status == {"render gold-metallic": 0, "render bad": 1, "render white-pearl": 0, "export library": 0}, status
    assert files(out) == reference


def _without(args, *flags):
    out, skip = [], False
    for a in args:
        if skip:
            skip = False
        elif a in flags:
            skip = True
        else:
            out.append(a)
    return out


def test_the_openjd_template_validates_and_runs(farm, reference, tmp_path):
    assert os.path.exists(OPENJD), "openjd-cli is installed into .venv by `make test`"
    template = os.path.join(ROOT, "pipelines", "openjd", "template.yaml")
    r = subprocess.run([OPENJD, "check", template], capture_output=True, text=True, timeout=60)  # openjd-model's validation
    assert r.returncode == 0 and "passes validation" in r.stdout, r.stdout + r.stderr
    d, paints, names, blender = farm
    out = tmp_path / "out"
    params = ["-p", f"BlenderCommand={blender}", "-p", f"PaintList={paints / 'list.txt'}", "-p", f"PaintCount={len(names)}",
              "-p", f"OutputDir={out}", "-p", f"Views={VIEWS}", "-p", f"Size={SIZE}", "-p", f"Samples={SAMPLES}"]
    status = {}
    for k in range(1, len(names) + 1):  # each render task in a session of its own, as on a farm
        r = subprocess.run([OPENJD, "run", template, "--step", "Render", *params, "--task-param", f"Index={k}"],
                           capture_output=True, text=True, timeout=900)
        status[names[k - 1]] = r.returncode
    assert status == {"gold-metallic.json": 0, "bad.json": 1, "white-pearl.json": 0}, status
    run_template = template
    if not any(a.endswith("materialx") for a in _export_args(out)):
        # This Blender bundles neither MaterialX nor USD: the same template without those two.
        with open(template, encoding="utf-8") as f:
            text = f.read().replace(' --materialx "$out/materialx" --usd "$out/usd"', "")
        run_template = str(tmp_path / "template-no-mtlx.yaml")
        with open(run_template, "w", encoding="utf-8") as f:
            f.write(text)
    r = subprocess.run([OPENJD, "run", run_template, "--step", "Export", *params], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0 and "left out (--skip-invalid)" in r.stdout + r.stderr, (r.stdout + r.stderr)[-3000:]
    assert files(out) == reference
