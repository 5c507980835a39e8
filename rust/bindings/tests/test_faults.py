"""Faults while writing: a read-only folder, a full disk, a path that is a folder, two processes
writing one output, a writer killed mid-write, an input replaced while it is read. Each time the
previous good file stays intact, the error (exit 2, one line) names the file, no temporary file
is left, and a rerun finishes the job. Run through the command line (`python -m flakelab`)."""

import hashlib
import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import time

import pytest

import flakelab

REF = dict(name="ref", a_eff=(0.30, 0.08, 0.05), r_eff=(0.20, 0.12, 0.05), spread_deg=6.0, eta=1.5, w=0.05)
SETPRIV = shutil.which("setpriv")


def cli(*args, preexec_fn=None, prefix=()):
    return subprocess.run([*prefix, sys.executable, "-m", "flakelab", *args], capture_output=True, text=True, timeout=300, preexec_fn=preexec_fn)


@pytest.fixture(scope="module")
def meas(tmp_path_factory):
    path = tmp_path_factory.mktemp("meas") / "meas.csv"
    flakelab.write_paper_grid(flakelab.paint_from_effective(**REF), path, noise=0.01, seed=7)
    return str(path)


@pytest.fixture
def good(tmp_path, meas):
    """An output folder holding a good paint file (and its plot) from a first fit."""
    out = tmp_path / "out"
    out.mkdir()
    r = cli("fit", meas, "-o", str(out / "paint.json"))
    assert r.returncode == 0, r.stderr
    return out, (out / "paint.json").read_bytes()


def listing(folder):
    return sorted(os.listdir(folder))


def one_line_naming(r, what):
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert r.returncode == 2 and len(lines) == 1, (r.returncode, r.stderr)
    assert what in lines[0], lines[0]
    return lines[0]


def test_a_read_only_folder(good, meas):
    """As root, read-only means nothing: the fit runs with every capability dropped (setpriv)."""
    assert SETPRIV, "setpriv (util-linux) is needed to drop root's capabilities for this test"
    out, before = good
    os.chmod(out, 0o555)
    try:
        r = cli("fit", meas, "-o", str(out / "paint.json"), prefix=(SETPRIV, "--inh-caps=-all", "--bounding-set=-all", "--"))
    finally:
        os.chmod(out, 0o755)
    line = one_line_naming(r, str(out))
    assert "ermission denied" in line, line
    assert (out / "paint.json").read_bytes() == before and listing(out) == ["paint.json", "paint.polar.png"]


def _disk_full():
    # A file may grow to 2 kB only (a paint file is larger): writing beyond fails with EFBIG,
    # as a full disk fails with ENOSPC; SIGXFSZ ignored so the write returns the error.
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (2000, 2000))


def test_a_full_disk(good, meas):
    out, before = good
    r = cli("fit", meas, "-o", str(out / "paint.json"), preexec_fn=_disk_full)
    line = one_line_naming(r, str(out / "paint.json"))
    assert "too large" in line.lower() or "no space" in line.lower(), line
    assert (out / "paint.json").read_bytes() == before and listing(out) == ["paint.json", "paint.polar.png"]
    # With room again, a rerun finishes the job.
    assert cli("fit", meas, "-o", str(out / "paint.json")).returncode == 0


def test_a_path_that_is_a_folder(good, meas):
    out, _ = good
    (out / "taken.json").mkdir()
    r = cli("fit", meas, "-o", str(out / "taken.json"))
    one_line_naming(r, str(out / "taken.json"))
    assert listing(out) == ["paint.json", "paint.polar.png", "taken.json"] and listing(out / "taken.json") == []


def test_two_processes_writing_one_output(good, meas):
    out, _ = good
    target = str(out / "paint.json")
    procs = [subprocess.Popen([sys.executable, "-m", "flakelab", "fit", meas, "-o", target, "--name", n], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
             for n in ("first", "second", "third")]
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
    paint = flakelab.read_paint(target)  # whole and valid: one of the three, never a mix
    assert paint["name"] in ("first", "second", "third")
    assert listing(out) == ["paint.json", "paint.polar.png"]


def test_a_writer_killed_mid_write(good, meas, tmp_path):
    """SIGKILL at moments spread over a fit: the previous file stays whole every time; a killed
    writer's temporary file (if it left one) goes with the next write, which finishes the job."""
    out, before = good
    target = out / "paint.json"
    t0 = time.perf_counter()
    assert cli("fit", meas, "-o", str(target)).returncode == 0
    full = time.perf_counter() - t0
    before = target.read_bytes()
    for k in range(6):
        p = subprocess.Popen([sys.executable, "-m", "flakelab", "fit", meas, "-o", str(target), "--name", f"k{k}"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(full * (0.3 + 0.15 * k))
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=60)
        text = target.read_bytes()
        assert text == before or json.loads(text)["name"] == f"k{k}", "a killed writer left a partial file"
        before = text
    assert cli("fit", meas, "-o", str(target), "--name", "rerun").returncode == 0
    assert flakelab.read_paint(target)["name"] == "rerun"
    assert listing(out) == ["paint.json", "paint.polar.png"], listing(out)


def test_an_input_replaced_while_it_is_read(tmp_path):
    """The measurement is replaced (a rename over it, as an instrument's software saves) again
    and again while fits read it: each fit is the fit of one whole version, as its provenance's
    SHA-256 says — never of a mix."""
    versions = []
    for k, seed in enumerate((1, 2)):
        p = tmp_path / f"v{k}.csv"
        flakelab.write_paper_grid(flakelab.paint_from_effective(**REF), p, noise=0.02, seed=seed)
        versions.append(p.read_bytes())
    hashes = {hashlib.sha256(v).hexdigest() for v in versions}
    live = tmp_path / "live.csv"
    live.write_bytes(versions[0])
    stop = time.perf_counter() + 8.0
    fits = []
    k = 0
    while time.perf_counter() < stop and len(fits) < 8:
        out = tmp_path / f"fit{len(fits)}.json"
        p = subprocess.Popen([sys.executable, "-m", "flakelab", "fit", str(live), "-o", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        while p.poll() is None:
            k += 1
            tmp = tmp_path / f".swap{k}"
            tmp.write_bytes(versions[k % 2])
            os.replace(tmp, live)
        _, err = p.communicate(timeout=60)
        assert p.returncode == 0, err
        fits.append(out)
    assert len(fits) >= 2
    for f in fits:
        assert flakelab.read_paint(f)["provenance"]["sha256"] in hashes
