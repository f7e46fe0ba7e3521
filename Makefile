# Set-up, demo and tests. Everything runs inside .venv with localhost-only ROS discovery.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
STAMP := $(VENV)/.installed
BUILT := install/.built
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export ROS_DOMAIN_ID ?= 42
PKG_FILES := $(wildcard src/*/setup.py src/*/setup.cfg src/*/package.xml src/*/config/*.yaml \
               src/*/scenarios/*.yaml src/*/tracks/*.yaml src/*/sweeps/*.yaml src/*/layouts/*.json src/*/launch/*.py src/*/resource/*)

.PHONY: all setup build demo test bench clean distclean
all: build

setup: $(STAMP)
$(STAMP): requirements.txt constraints.txt
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --disable-pip-version-check -q \
	    -r requirements.txt -c constraints.txt
	touch $@

# --symlink-install: Python sources are used in place, so editing code needs no rebuild;
# colcon runs again only when package metadata or data files change.
build: $(BUILT)
$(BUILT): $(STAMP) $(PKG_FILES)
	source $(VENV)/bin/activate && colcon build --symlink-install > build.log 2>&1 \
	    || { cat build.log; exit 1; }
	touch $@

demo: build
	source env.sh && maglev run --scenario step100 --mode lockstep

test: build
	source env.sh && python -m pytest tests -q

# the realtime rows run cyclictest beside each run (the machine's own latency limit)
RT_TESTS := rt-tests=2.4-1
bench: build
	@command -v cyclictest >/dev/null || { \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $(RT_TESTS) \
	      || DEBIAN_FRONTEND=noninteractive apt-get install -y -qq rt-tests; \
	  else echo "bench: cyclictest (Debian rt-tests) is not installed and this is not root:" \
	            "the realtime rows run without the latency probe"; fi; }
	source env.sh && python -m maglev_tools.bench $(ARGS)

clean:
	rm -rf build install log build.log
distclean: clean
	rm -rf $(VENV) runs
