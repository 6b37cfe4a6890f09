# Two commands on a fresh machine: `make demo` (the node on a built-in scene) and `make test`.
# Both create .venv and install the pinned requirements on first use.
VENV ?= .venv
PYTHON ?= python3
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test check drives test-main test-fast test-ros2 test-kilted test-oldest benchmark hil soak guidance params clean

$(STAMP): requirements.txt setup.py setup.cfg package.xml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade "pip>=23"
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $@

demo: $(STAMP)
	$(VENV)/bin/windrow_centerline_demo

# The whole suite: the lint and type checks, everything on the pinned Jazzy wheels, the package built
# with colcon and tested as ROS users run it, the node once more on Kilted's, the core once more with
# the oldest numpy and matplotlib (each environment made on first use).
test: check test-main test-ros2 test-kilted test-oldest

# ruff (ruff.toml) and mypy (mypy.ini): zero findings at the level their files set.
check: $(STAMP)
	$(VENV)/bin/ruff check windrow_centerline test launch scripts
	$(VENV)/bin/mypy

# On both cores: a pytest-xdist worker per core, test by test but for the files with costly module
# fixtures (xdist_group: each on one worker, its fixtures made once).
XDIST := -n 2 --dist loadgroup

test-main: $(STAMP)
	$(PY) -m pytest $(XDIST)

# The loop while changing the code (30 s): the tests that start no node process, replay no
# slice and render no long drive, on both cores (test by test: none has a costly fixture); every
# module of the package is imported by them.
test-fast: $(STAMP)
	$(PY) -m pytest -q -m "not slow" -n 2 --dist load

# The package built with colcon and tested as ROS users run it: launch_testing, ros2 run / param /
# topic, colcon test (scripts/test_ros2.sh; the workspace is built once into .ros2ws).
test-ros2: .venv-colcon/.installed
	scripts/test_ros2.sh

KILTED := .venv-kilted
OLDEST := .venv-oldest

# one more environment per requirements-NAME.txt, in .venv-NAME
.venv-%/.installed: requirements-%.txt setup.py setup.cfg package.xml
	$(PYTHON) -m venv .venv-$*
	.venv-$*/bin/python -m pip install --quiet --upgrade "pip>=23"
	.venv-$*/bin/python -m pip install --quiet -r $<
	.venv-$*/bin/python -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $@

test-kilted: $(KILTED)/.installed
	$(KILTED)/bin/python -m pytest $(XDIST) test/ros/test_node.py test/ros/test_dds.py test/ros/test_reference_node.py \
	    test/ros/test_steering_node.py

# no ROS there: the layers below ros/ and the tests that need nothing of ROS
test-oldest: $(OLDEST)/.installed
	$(OLDEST)/bin/python -m pytest -m "not slow" test/detection test/guidance test/sim test/evaluation \
	    test/io/test_cloud.py test/io/test_urdf.py test/io/test_bags.py test/io/test_bag_errors.py test/io/test_bag_poses.py \
	    test/cli_support test/cli/test_accuracy.py test/cli/test_calibrate.py test/cli/test_evaluate.py \
	    test/cli/test_guidance_report.py test/cli/test_make_slice.py \
	    test/test_params.py test/test_layering.py test/test_docs.py

benchmark: $(STAMP)
	$(VENV)/bin/windrow_centerline_benchmark --real ../shared/real

hil: $(STAMP)
	scripts/hil_benchmark.sh

# 30 minutes of the demo's sample slice looped through the node (memory, latency, drops).
soak: $(STAMP)
	test -d out/sample_curve_4s_seed7 || $(VENV)/bin/windrow_centerline_make_slice out/sample_curve_4s_seed7 --scenario curve --seconds 4 --seed 7
	ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=$${ROS_DOMAIN_ID:-92} $(VENV)/bin/windrow_centerline_soak out/sample_curve_4s_seed7 --minutes 30

# Guidance figures on the simulated scenarios and 100 m of empty field (about 10 minutes).
guidance: $(STAMP)
	$(VENV)/bin/windrow_centerline_guidance --json out/guidance.json

# The drive matrix: every feature with every rig in closed loop (about 35 minutes on 2 cores).
drives: $(STAMP)
	$(VENV)/bin/windrow_centerline_drives --json out/drives.json --replay out/drive_slices

# Regenerate from the parameter table: the params files, the table in docs/parameters.md and the
# settings classes' fields (a test checks all four).
params: $(STAMP)
	$(VENV)/bin/windrow_centerline_params --format settings > windrow_centerline/settings_fields.py
	$(VENV)/bin/windrow_centerline_params --format yaml > config/windrow_centerline.yaml
	$(VENV)/bin/windrow_centerline_params --format yaml --paper > config/windrow_centerline_paper.yaml
	$(VENV)/bin/windrow_centerline_params --update-table docs/parameters.md

clean:
	rm -rf $(VENV) $(KILTED) $(OLDEST) .venv-colcon .ros2ws build *.egg-info
