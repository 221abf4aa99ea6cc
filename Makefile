# The two commands of a fresh machine: `make run` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
TEST_STAMP := $(VENV)/.installed-test

.PHONY: run test lint bench clean video-deps mavproxy-deps

include web/web.mk

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e .
	touch $@

$(TEST_STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e '.[test]'
	touch $@ $(STAMP)

run: $(STAMP) web-vendor
	$(BIN)/auslun serve

test: lint web-vendor browser-deps video-deps mavproxy-deps
	@rc=0; $(BIN)/python -m pytest -n 2 -m 'not realtime' || rc=$$?; \
	  $(BIN)/python -m pytest -m realtime || rc=$$?; exit $$rc

lint: $(TEST_STAMP)
	$(BIN)/ruff check auslun_core gcs_server tests
	$(BIN)/mypy
	$(BIN)/lint-imports --no-cache

# Third-party video peers of the tests (Debian): ffprobe/ffmpeg open the camera's streams, and
# gst-rtsp-server (through the system Python's GObject bindings) serves its RTSP.
VIDEO_DEBS := ffmpeg gstreamer1.0-tools gstreamer1.0-plugins-base gstreamer1.0-plugins-good \
	gstreamer1.0-plugins-bad gir1.2-gst-rtsp-server-1.0 python3-gi python3-gst-1.0
video-deps:
	@if command -v ffprobe >/dev/null && command -v gst-launch-1.0 >/dev/null && /usr/bin/python3 -c \
	  "import gi; gi.require_version('GstRtspServer', '1.0'); from gi.repository import GstRtspServer" 2>/dev/null; \
	then echo "video-deps: ffmpeg, gstreamer and gst-rtsp-server present"; \
	elif [ "$$(id -u)" != 0 ]; then \
	  echo "video-deps: missing; as root: apt-get update && apt-get install -y $(VIDEO_DEBS)" >&2; exit 1; \
	else \
	  export DEBIAN_FRONTEND=noninteractive && apt-get update -q \
	  && apt-get install -y -q --no-install-recommends $(VIDEO_DEBS); \
	fi

# MAVProxy, the router of the interop test (tests/integration/test_mavproxy_router.py), in a venv of
# its own. --no-deps: MAVProxy's wheel declares the stack of its GUI modules (vtk, opencv-python,
# matplotlib, quantized-mesh-tile) that a headless router (--non-interactive --daemon, no console
# or map module) never imports, and its opencv-python would clash with our opencv-python-headless;
# only what the router and its default modules import is installed before it. The tests find it at
# .venv-mavproxy/bin/mavproxy.py (or $$AUSLUN_MAVPROXY) and skip loudly without it.
MAVPROXY_VERSION := 1.8.75
MAVPROXY_VENV := .venv-mavproxy
MAVPROXY_STAMP := $(MAVPROXY_VENV)/.installed-$(MAVPROXY_VERSION)
mavproxy-deps: $(MAVPROXY_STAMP)
$(MAVPROXY_STAMP):
	rm -rf $(MAVPROXY_VENV)
	$(PYTHON) -m venv $(MAVPROXY_VENV)
	$(MAVPROXY_VENV)/bin/pip install --quiet pymavlink defusedxml pyserial numpy pynmeagps
	$(MAVPROXY_VENV)/bin/pip install --quiet --no-deps MAVProxy==$(MAVPROXY_VERSION)
	$(MAVPROXY_VENV)/bin/mavproxy.py --version
	touch $@

bench: $(STAMP)
	$(BIN)/auslun bench plan

clean:
	rm -rf $(VENV) $(MAVPROXY_VENV) build *.egg-info
