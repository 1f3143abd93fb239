# colcon defaults for this workspace: `cd ebus_abs_ws && COLCON_DEFAULTS_FILE=$PWD/defaults.yaml colcon build`
build:
  base-paths: ["../src"]
  symlink-install: true
  build-base: build
  install-base: install
test:
  base-paths: ["../src"]
