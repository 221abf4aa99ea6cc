# Operator console: vendored front-end libraries and the browser of the end-to-end test.
# Included by the main Makefile (`include web/web.mk`); paths are relative to the repository root.
#
#   make web-vendor    npm ci in web/ (versions locked in web/package-lock.json) when web/node_modules is
#                      missing or older than the lock file, then copy the dist files of leaflet and
#                      @geoman-io/leaflet-geoman-free into web/vendor/ (served at /vendor/; gitignored)
#   make browser-deps  Debian's chromium at /usr/bin/chromium (apt-get; root, as in CI).  Never `playwright install`.

# keep the includer's default goal (`make` alone must not become `make web-vendor`)
_WEB_MK_DEFAULT_GOAL := $(.DEFAULT_GOAL)

WEB_DIR := web
WEB_NODE_MODULES := $(WEB_DIR)/node_modules
WEB_NPM_STAMP := $(WEB_NODE_MODULES)/.package-lock.json
WEB_VENDOR := $(WEB_DIR)/vendor
WEB_VENDOR_STAMP := $(WEB_VENDOR)/.vendored
CHROMIUM := /usr/bin/chromium

.PHONY: web-vendor browser-deps web-clean

web-vendor: $(WEB_VENDOR_STAMP)

# npm ci writes node_modules/.package-lock.json: it stands for "node_modules installed from this lock".
$(WEB_NPM_STAMP): $(WEB_DIR)/package.json $(WEB_DIR)/package-lock.json
	@command -v npm >/dev/null 2>&1 || { \
	  echo "web-vendor: npm not found; install Node.js >= 20 with npm (e.g. apt-get install -y nodejs npm)" >&2; exit 1; }
	cd $(WEB_DIR) && npm ci --no-audit --no-fund --loglevel=error
	@touch $@

$(WEB_VENDOR_STAMP): $(WEB_NPM_STAMP)
	rm -rf $(WEB_VENDOR)
	mkdir -p $(WEB_VENDOR)/leaflet $(WEB_VENDOR)/leaflet-geoman
	cp $(WEB_NODE_MODULES)/leaflet/dist/leaflet.js $(WEB_NODE_MODULES)/leaflet/dist/leaflet.js.map \
	   $(WEB_NODE_MODULES)/leaflet/dist/leaflet.css $(WEB_NODE_MODULES)/leaflet/LICENSE $(WEB_VENDOR)/leaflet/
	cp -R $(WEB_NODE_MODULES)/leaflet/dist/images $(WEB_VENDOR)/leaflet/images
	cp $(WEB_NODE_MODULES)/@geoman-io/leaflet-geoman-free/dist/leaflet-geoman.js \
	   $(WEB_NODE_MODULES)/@geoman-io/leaflet-geoman-free/dist/leaflet-geoman.js.map \
	   $(WEB_NODE_MODULES)/@geoman-io/leaflet-geoman-free/dist/leaflet-geoman.css \
	   $(WEB_NODE_MODULES)/@geoman-io/leaflet-geoman-free/LICENSE $(WEB_VENDOR)/leaflet-geoman/
	@touch $@

browser-deps:
	@if [ -x $(CHROMIUM) ]; then echo "browser-deps: $(CHROMIUM) present"; \
	elif [ "$$(id -u)" != 0 ]; then \
	  echo "browser-deps: $(CHROMIUM) is missing; as root: apt-get update && apt-get install -y chromium" >&2; exit 1; \
	else \
	  export DEBIAN_FRONTEND=noninteractive && apt-get update -q && apt-get install -y -q chromium \
	  && test -x $(CHROMIUM); \
	fi

web-clean:
	rm -rf $(WEB_NODE_MODULES) $(WEB_VENDOR)

.DEFAULT_GOAL := $(_WEB_MK_DEFAULT_GOAL)
