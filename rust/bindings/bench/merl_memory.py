"""End-to-end MERL benchmark: a MERL-size table (1.46 M cells, 35 MB) fitted from the command line.
Prints the wall time and the peak memory of the process beyond the interpreter and the package
(targets: ≤ 0.5 s, memory ≤ 3× the input's size).
Run: .venv/bin/python rust/bindings/bench/merl_memory.py
"""

import os
import subprocess
import sys
import tempfile
import time

import flakelab


def peak_rss_of(args):
    """(seconds, peak resident set in bytes) of a child process."""
    t0 = time.perf_counter()
    code = (
        "import resource, subprocess, sys; subprocess.run(sys.argv[1:], check=True, stdout=subprocess.DEVNULL); "
        "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)"
    )
    out = subprocess.run([sys.executable, "-c", code, *args], check=True, capture_output=True, text=True)
    return time.perf_counter() - t0, int(out.stdout.strip()) * 1024  # ru_maxrss is in KiB on Linux


def main():
    d = tempfile.mkdtemp(prefix="flakelab_merl_")
    merl = os.path.join(d, "synthetic.binary")
    flakelab.write_merl(flakelab.paint_from_effective("ref", (0.3, 0.08, 0.05), (0.2, 0.12, 0.05), 6.0, 1.5, 0.05), merl)
    size = os.path.getsize(merl)
    _, base = peak_rss_of([sys.executable, "-c", "import flakelab"])
    seconds, peak = peak_rss_of([sys.executable, "-m", "flakelab", "fit", merl, "-o", os.path.join(d, "p.json")])
    extra = peak - base
    t0 = time.perf_counter()
    flakelab.fit(merl)
    in_process = time.perf_counter() - t0
    print(f"MERL table: {size / 1e6:.1f} MB, 1 458 000 cells")
    print(f"fit in process: {in_process:.3f} s (target 0.5 s)")
    print(f"command line: {seconds:.3f} s including interpreter start-up")
    print(f"peak memory beyond the interpreter: {extra / 1e6:.1f} MB = {extra / size:.2f}x the input (target 3x)")
    print(f"(peak {peak / 1e6:.1f} MB, interpreter with flakelab imported {base / 1e6:.1f} MB)")
    return 0 if extra <= 3 * size and in_process <= 0.5 else 1


if __name__ == "__main__":
    sys.exit(main())
