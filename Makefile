# Flakelab developer commands. Both set up everything they need on a fresh machine: a virtual
# environment in .venv, maturin, pytest and Blender as a Python module (bpy 4.5 from PyPI) in it,
# the release build of the native wheel.
#   make demo   — the main job on the built-in data (writes out/)
#   make test   — every test (Rust, the Python package, the add-on in Blender 4.5 and 5.0 via bpy)
#   make lint   — rustfmt and clippy (warnings denied) on the Rust, ruff on the Python (run by make test)
#   make bench  — the benchmarks (criterion, and the fit against scipy)
#   make fuzz-ci — the fuzz harness (rust/fuzz, README "Fuzzing"): each of 7 targets for 30 s (about 4 min with the build)
#   make fuzz   — the same for 10 min a target (70 min); FUZZ_SEED=N picks another input sequence

PY ?= python3
VENV := .venv
VPY := $(VENV)/bin/python
WHEEL_STAMP := $(VENV)/.flakelab-wheel
# Blender 5.0 as a Python module, for the add-on tests (4.5 lives in .venv).
VENV50 := .venv-bpy50
VPY50 := $(VENV50)/bin/python

.PHONY: demo test lint bench venv wheel clean fuzz fuzz-ci

$(VPY):
	$(PY) -m venv $(VENV)
	$(VPY) -m pip install --quiet --upgrade pip
	$(VPY) -m pip install --quiet "maturin>=1.7,<2" pytest numpy ruff "bpy==4.5.*"

$(VPY50):
	$(PY) -m venv $(VENV50)
	$(VPY50) -m pip install --quiet --upgrade pip
	$(VPY50) -m pip install --quiet pytest "bpy==5.0.*"

venv: $(VPY)

wheel: $(VPY)
	rm -f dist/flakelab-*.whl
	$(VENV)/bin/maturin build --release --quiet --out dist
	$(VPY) -m pip install --quiet --force-reinstall --no-deps dist/flakelab-*.whl
	touch $(WHEEL_STAMP)

demo: wheel
	$(VPY) -m flakelab demo --out out
	$(VPY) addon/main_job.py out

lint: $(VPY)
	cargo fmt --all -- --check
	cargo clippy --workspace --all-targets --quiet -- -D warnings
	$(VPY) -m pip install --quiet ruff
	$(VENV)/bin/ruff check --quiet addon blender_tests rust/bindings/python rust/bindings/tests rust/bindings/bench rust/core/presets

test: lint wheel $(VPY50)
	cargo test --workspace --exclude flakelab-bindings
	$(VPY) -m pytest -q
	$(VPY) -m pytest -q blender_tests
	$(VPY50) -m pip install --quiet --force-reinstall --no-deps dist/flakelab-*.whl
	FLAKELAB_SKIP_REAL_BLENDER=1 $(VPY50) -m pytest -q blender_tests  # the real 4.3 binary ran in the pass above

bench: wheel
	$(VPY) -m pip install --quiet numpy scipy
	cargo bench --bench fit
	cargo bench --bench design
	cargo bench --bench preview
	$(VPY) rust/bindings/bench/fit_vs_scipy.py
	$(VPY) rust/bindings/bench/merl_memory.py
	$(VPY) blender_tests/bench_ui.py
	$(VPY) blender_tests/bench_render.py 32
	$(VPY) blender_tests/bench_preview.py

FUZZ_SEED ?= 1
# Exits 1 with one line per failure; the inputs are in rust/fuzz/findings/.
fuzz-ci:
	cargo run --profile fuzz -p flakelab-fuzz -- --target all --seconds 30 --seed $(FUZZ_SEED)

fuzz:
	cargo run --profile fuzz -p flakelab-fuzz -- --target all --seconds 600 --seed $(FUZZ_SEED) --corpus target/fuzz-corpus

clean:
	rm -rf $(VENV) $(VENV50) dist out target
