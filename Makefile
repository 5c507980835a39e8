# Flakelab developer commands. Both set up everything they need on a fresh machine: a virtual
# environment in .venv, maturin, pytest and Blender as a Python module (bpy 4.5 from PyPI) in it,
# the release build of the native wheel.
#   make demo   — the main job on the built-in data (writes out/)
#   make test   — every test: lint, Rust, the fuzz harness's bounded run, the Python package, and the add-on
#                 in every Blender the manifest promises (bpy 4.2 LTS, 4.5 LTS with the real 4.3 binary,
#                 5.0, and the newest, 5.3 on Python 3.13)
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
# The oldest Blender the manifest supports (4.2 LTS, Python 3.11) and the newest release (5.3,
# whose bpy needs Python 3.13: PY313, found in pyenv or on the PATH).
VENV42 := .venv-bpy42
VPY42 := $(VENV42)/bin/python
VENV53 := .venv-bpy53
VPY53 := $(VENV53)/bin/python
PY313 ?= $(firstword $(wildcard $(HOME)/.pyenv/versions/3.13*/bin/python3) $(shell command -v python3.13 2>/dev/null))

.PHONY: demo test lint bench venv wheel clean fuzz fuzz-ci mutants

$(VPY):
	$(PY) -m venv $(VENV)
	$(VPY) -m pip install --quiet --upgrade pip
	$(VPY) -m pip install --quiet "maturin>=1.7,<2" pytest numpy ruff "bpy==4.5.*" openjd-cli "numpy<2" colour-science colour-cxf

$(VPY50):
	$(PY) -m venv $(VENV50)
	$(VPY50) -m pip install --quiet --upgrade pip
	$(VPY50) -m pip install --quiet pytest "bpy==5.0.*"

$(VPY42):
	$(PY) -m venv $(VENV42)
	$(VPY42) -m pip install --quiet --upgrade pip
	$(VPY42) -m pip install --quiet pytest "bpy==4.2.*"

$(VPY53):
	@test -n "$(PY313)" || { echo "make test: the newest Blender's bpy (5.3) needs Python 3.13; set PY313=/path/to/python3.13"; exit 2; }
	$(PY313) -m venv $(VENV53)
	$(VPY53) -m pip install --quiet --upgrade pip
	$(VPY53) -m pip install --quiet pytest numpy "bpy==5.3.*"

venv: $(VPY)

wheel: $(VPY)
	@rm -f dist/flakelab-*.whl
	@# maturin's progress lines only when the build fails; its last line ("Built wheel … to …") always
	@out=$$($(VENV)/bin/maturin build --release --quiet --out dist 2>&1) || { echo "$$out"; exit 1; }; echo "$$out" | tail -n 1
	@$(VPY) -m pip install --quiet --force-reinstall --no-deps dist/flakelab-*.whl
	@touch $(WHEEL_STAMP)

demo: wheel
	@echo "make demo: fit the sample measurement, readings, plots (python -m flakelab demo), then in Blender the views, the exact preview and the exports (addon/main_job.py), all into out/"
	@$(VPY) -m flakelab demo --out out
	@$(VPY) addon/main_job.py out

lint: $(VPY)
	cargo fmt --all -- --check
	cargo clippy --workspace --all-targets --quiet -- -D warnings
	$(VPY) -m pip install --quiet ruff
	$(VENV)/bin/ruff check --quiet addon blender_tests rust/bindings/python rust/bindings/tests rust/bindings/bench rust/core/presets

test: lint wheel $(VPY50) $(VPY42) $(VPY53)
	$(VPY) -m pip install --quiet openjd-cli  # the OpenJD template's tests (blender_tests/test_pipelines.py)
	$(VPY) -m pip install --quiet "numpy<2" colour-science colour-cxf  # bpy 4.5 needs NumPy 1; the colorimetry and CxF3 tests (rust/bindings/tests/test_colorimetry.py)
	cargo test --workspace --exclude flakelab-bindings
	$(MAKE) --no-print-directory fuzz-ci
	$(VPY) -m pytest -q
	$(VPY) -m pytest -q blender_tests
	# The other Blenders (the real 4.3 binary ran in the pass above, once is enough):
	for v in $(VPY50) $(VPY42) $(VPY53); do \
	  $$v -m pip install --quiet --force-reinstall --no-deps dist/flakelab-*.whl && \
	  FLAKELAB_SKIP_REAL_BLENDER=1 $$v -m pytest -q blender_tests || exit 1; \
	done

bench: wheel
	$(VPY) -m pip install --quiet "numpy<2" scipy
	cargo bench --bench fit
	cargo bench --bench design
	cargo bench --bench preview
	cargo bench --bench trace
	cargo bench --bench readings
	cargo bench --bench export
	cargo run --release --example export_fit
	$(VPY) rust/bindings/bench/fit_vs_scipy.py
	$(VPY) rust/bindings/bench/merl_memory.py
	$(VPY) blender_tests/bench_ui.py
	$(VPY) blender_tests/bench_render.py 32
	$(VPY) blender_tests/bench_render.py 32 blue-metallic
	$(VPY) blender_tests/bench_material_views.py
	$(VPY) blender_tests/bench_preview.py
	$(VPY) blender_tests/bench_sparkle.py
	$(VPY) blender_tests/bench_preview_vs_cycles.py
	$(VPY) blender_tests/bench_export.py

FUZZ_SEED ?= 1
# Exits 1 with one line per failure; the inputs are in rust/fuzz/findings/.
fuzz-ci:
	cargo run --profile fuzz -p flakelab-fuzz -- --target all --seconds 30 --seed $(FUZZ_SEED)

fuzz:
	cargo run --profile fuzz -p flakelab-fuzz -- --target all --seconds 600 --seed $(FUZZ_SEED) --corpus target/fuzz-corpus

clean:
	rm -rf $(VENV) $(VENV50) dist out target

# Mutation testing of the core (cargo-mutants; not in CI's time: a mutant costs a rebuild and a
# test run, ~1 min on two cores). MUTANTS_FILES narrows the run, MUTANTS_SHARD samples it (k/n:
# every n-th mutant, spread over the files);
# results in out/mutants/mutants.out (caught.txt, missed.txt). README "Tests": the scores.
MUTANTS_FILES ?= rust/core/src/model.rs rust/core/src/fresnel.rs rust/core/src/composition.rs rust/core/src/instrument.rs rust/core/src/design rust/core/src/fit/closed_form.rs rust/core/src/material
MUTANTS_SHARD ?= 0/1
mutants:
	cargo install --locked --quiet cargo-mutants
	cargo mutants -p flakelab-core $(foreach f,$(MUTANTS_FILES),-f $(f)) --shard $(MUTANTS_SHARD) --sharding round-robin --timeout 600 -o out/mutants
