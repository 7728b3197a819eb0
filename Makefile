# TS-LA: one command sets everything up (idempotent), one runs the suite, one the paper.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
SITE = $(shell $(PY) -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
PKGS := tsla_msgs_py tsla_plant tsla_controllers tsla_tools
SRC := $(shell find ros2_ws/src examples -name '*.py' -o -name 'package.xml' -o -name 'setup.cfg' -o -name '*.yaml' | sort)
DEPS_STAMP := $(VENV)/.deps-stamp
BUILD_STAMP := ros2_ws/install/.build-stamp
BROWSER_STAMP := $(VENV)/.browser-stamp
FFMPEG_STAMP := $(VENV)/.ffmpeg-stamp
# The compiled ANFIS training loop (tsla_controllers/anfis/compiled.py loads it; without it
# training runs the numpy loop). Built for this machine's CPU; libmvec is glibc's vector math.
ANFIS_DIR := ros2_ws/src/tsla_controllers/tsla_controllers/anfis
ANFIS_SO := $(ANFIS_DIR)/_cepoch.so
ANFIS_CFLAGS := -O3 -march=native -fPIC -shared -Wall -Wextra -fno-math-errno -fassociative-math \
  -fno-signed-zeros -fno-trapping-math
ANFIS_LIBS := -lmvec -lm
# Isolate DDS traffic to this machine for every target.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export RMW_IMPLEMENTATION ?= rmw_fastrtps_cpp

.PHONY: setup test demo teacher dagger dagger-ip02 lint bench clean model
setup: $(DEPS_STAMP) $(ANFIS_SO) $(BUILD_STAMP) $(VENV)/bin/tsla $(BROWSER_STAMP) $(FFMPEG_STAMP)

$(ANFIS_SO): $(ANFIS_DIR)/_cepoch.c $(ANFIS_DIR)/_cepoch_kernels.h $(ANFIS_DIR)/_ceval.c Makefile
	@if command -v $(CC) >/dev/null 2>&1; then \
	  $(CC) $(ANFIS_CFLAGS) -o $@ $< $(ANFIS_DIR)/_ceval.c $(ANFIS_LIBS); \
	else \
	  echo "make setup: no C compiler ($(CC)): ANFIS training will run its numpy loop, about 3x slower; install gcc and rerun make setup for the compiled loop"; \
	fi

# The live view's browser test drives a real headless Chromium: Debian's package (Playwright's
# own browser download does not work offline). Installed once, if it is missing.
$(BROWSER_STAMP):
	@command -v chromium >/dev/null 2>&1 || apt-get install -y -q chromium >/dev/null 2>&1 || \
	  (apt-get update -q >/dev/null 2>&1 && apt-get install -y -q chromium >/dev/null 2>&1) || \
	  { echo "make setup: could not install Debian's chromium (needed by the browser test): run 'apt-get install chromium' as root"; exit 1; }
	@touch $@

# `tsla animate -o FILE.mp4` and its test need ffmpeg: Debian's package, installed once if
# missing (a GIF needs only Pillow, so a machine without it still animates).
$(FFMPEG_STAMP):
	@command -v ffmpeg >/dev/null 2>&1 || apt-get install -y -q ffmpeg >/dev/null 2>&1 || \
	  (apt-get update -q >/dev/null 2>&1 && apt-get install -y -q ffmpeg >/dev/null 2>&1) || \
	  { echo "make setup: could not install Debian's ffmpeg (needed for .mp4 animations and their test): run 'apt-get install ffmpeg' as root"; exit 1; }
	@touch $@

$(DEPS_STAMP): requirements.txt requirements-dev.txt requirements.lock
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check -c requirements.lock -r requirements.txt -r requirements-dev.txt
	@touch $@

# The project's packages are importable from the venv without sourcing anything: a .pth
# file puts each package's source folder on sys.path; `tsla` is a console script (guarded by
# __name__: the sweep's forkserver workers import the main module, and must not run it).
# Each package also gets its distribution metadata in place (`setup.py egg_info` writes
# ros2_ws/src/<pkg>/<pkg>.egg-info, beside the folder the .pth file names): importlib.metadata
# then finds the entry points, among them the controllers of the group tsla.controllers
# (tsla_controllers.registry), as a `pip install -e` would, with no console script in the venv.
$(VENV)/bin/tsla: $(DEPS_STAMP) Makefile $(foreach p,$(PKGS),ros2_ws/src/$(p)/setup.py)
	@printf '%s\n' $(foreach p,$(PKGS),$(CURDIR)/ros2_ws/src/$(p)) > $(SITE)/tsla-workspace.pth
	@for p in $(PKGS); do (cd ros2_ws/src/$$p && $(CURDIR)/$(PY) setup.py -q egg_info >/dev/null 2>&1) \
	  || { echo "make setup: setup.py egg_info failed in ros2_ws/src/$$p"; exit 1; }; done
	@printf '#!%s\nimport sys\nfrom tsla_tools.cli import main\n\nif __name__ == "__main__":\n    sys.exit(main())\n' "$(CURDIR)/$(PY)" > $@
	@chmod +x $@

# colcon build gives the ros2 layout (ament index marker + lib/<pkg>/<exe>) for `ros2 run`.
# The workspace's packages are ros2_ws/src (the project's, and any `tsla new controller` made)
# and examples/ (plugin packages built as a user builds theirs): colcon installs each into
# ros2_ws/install, where the controller registry finds their entry points.
$(BUILD_STAMP): $(DEPS_STAMP) $(SRC) $(ANFIS_SO)
	cd ros2_ws && source ../$(VENV)/bin/activate && colcon build --base-paths src ../examples --event-handlers console_cohesion- summary- >/dev/null
	@touch $@

# The suite on TEST_WORKERS pytest-xdist workers (one per core by default), each on a ROS domain
# block of its own (tests/conftest.py); tests of one xdist_group run on one worker, in order.
# Prints the wall time and keeps pytest's exit code.
TEST_WORKERS ?= auto
test: setup
	@start=$$(date +%s); code=0; \
	  $(PY) -m pytest -q tests examples -n $(TEST_WORKERS) --dist loadgroup || code=$$?; \
	  t=$$(( $$(date +%s) - start )); \
	  echo "make test: $$((t / 60)) min $$((t % 60)) s wall, $(TEST_WORKERS) workers (pytest exit $$code)"; \
	  exit $$code

lint: setup
	$(VENV)/bin/ruff check ros2_ws/src tests benchmarks
	$(VENV)/bin/mypy
	$(PY) tests/workspace/type_counts.py

demo: setup
	$(VENV)/bin/tsla experiment scenarios/paper.yaml --out results --overwrite
	@echo "report: $(CURDIR)/results/report.md"

# The teacher study (MPC as the stage-1 teacher, the ANFIS as its stand-in): a second target,
# because its lockstep stage 1 alone takes ~15 min on 2 cores. Writes results-teacher/
# (teacher.md, study.json, figures/teacher_*.png); a folder of its own, beside results/.
teacher: setup
	$(VENV)/bin/tsla teacher scenarios/mpc_teacher.yaml --out results-teacher --overwrite
	@echo "section: $(CURDIR)/results-teacher/teacher.md"

# The DAgger student of the teacher study (the swing recipe) and its certificate over
# |phi0| <= 26 deg from rest, 1,000 starts: about 16 min on 2 cores. Writes results-dagger/,
# which scenarios/mpc_teacher.yaml reads.
dagger: setup
	$(VENV)/bin/tsla dagger --preset swing --out results-dagger --overwrite
	$(VENV)/bin/tsla roa certify --controller anfis --set model=results-dagger/student.json \
	  --phi-max 26 --n 1000 --out results-dagger/cert26

# The student for the bench: make dagger's student taught on for two more iterations at
# 1 kHz on the ip02 profile (it drives; the NMPC labels the measured state it sees at every
# 5th tick), and its certificate on that plant: about 20 min on 2 cores after make dagger.
# Writes results-dagger-ip02/, which scenarios/mpc_teacher.yaml reads.
dagger-ip02: setup
	@test -f results-dagger/student.json || $(MAKE) dagger
	$(VENV)/bin/tsla dagger --preset swing --previous results-dagger --iterations 2 --mix 0 \
	  --rate-hz 1000 --hardware ip02 --label-every 5 --jobs 2 --out results-dagger-ip02 --overwrite
	$(VENV)/bin/tsla roa certify --controller anfis --set model=results-dagger-ip02/student.json \
	  --phi-max 26 --n 1000 --rate-hz 1000 --hardware ip02 --out results-dagger-ip02/cert26


# The ANFIS packages bench_anfis.py compares the trainer with live in their own environment,
# never in .venv (torch is the local CPU wheel). `make bench` runs them if it exists.
PEERS_VENV := benchmarks/.venv-peers
PEERS_STAMP := $(PEERS_VENV)/.deps-stamp
.PHONY: peers
peers: $(PEERS_STAMP)

$(PEERS_STAMP): benchmarks/peers/requirements.txt benchmarks/peers/requirements.lock
	@test -x $(PEERS_VENV)/bin/python || $(PYTHON) -m venv $(PEERS_VENV)
	$(PEERS_VENV)/bin/python -m pip install -q --disable-pip-version-check \
	  -c benchmarks/peers/requirements.lock -r benchmarks/peers/requirements.txt
	@touch $@

# The compiled ANFIS loop with its phase timers, for benchmarks/anfis_profile.py.
ANFIS_PROFILE_SO := benchmarks/out/_cepoch_profile.so
$(ANFIS_PROFILE_SO): $(ANFIS_DIR)/_cepoch.c $(ANFIS_DIR)/_cepoch_kernels.h Makefile
	@mkdir -p $(@D)
	$(CC) $(ANFIS_CFLAGS) -DTSLA_PROFILE -o $@ $< $(ANFIS_LIBS)

# BASELINE=path/to/metrics.json compares the demo's response metrics with an earlier run's.
bench: setup peers $(ANFIS_PROFILE_SO)
	$(PY) benchmarks/run.py --out benchmarks/results.md $(if $(BASELINE),--baseline $(BASELINE))

model: setup
	$(VENV)/bin/tsla model

clean:
	rm -rf ros2_ws/build ros2_ws/install ros2_ws/log results results-teacher $(ANFIS_SO)
