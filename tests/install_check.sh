#!/usr/bin/env bash
# Install test, as a reader installs the library: build the wheel of thesislib, create an empty
# virtual environment, install the wheel with only its declared dependencies (from the package
# registry, at the pinned versions of environment.txt through --constraint), check that none of
# the optional groups came with it, import every module of the package and run the README's
# library example. Run by `make install-check` and `.ci/run`; it needs the network (or a pip
# cache) and prints the time of each step.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}
BUILDER=${BUILDER:-.venv/bin/python}
work=$(mktemp -d "${TMPDIR:-/tmp}/thesislib-install.XXXXXX")
trap 'rm -rf "$work"' EXIT

step() {
  local name=$1; shift
  local begin=$(date +%s)
  "$@"
  echo "== install-check $name: $(( $(date +%s) - begin )) s"
}

build_wheel() {
  # from a copy of what the wheel is made of, so that setuptools' build/ stays out of the checkout
  mkdir "$work/source"
  cp -r pyproject.toml README.md LICENSE src "$work/source/"
  rm -rf "$work"/source/src/*.egg-info
  "$BUILDER" -m pip wheel --quiet --no-deps --wheel-dir "$work/dist" "$work/source"
  ls "$work"/dist/thesislib-*.whl >/dev/null
}

empty_venv() {
  "$PYTHON" -m venv "$work/venv"
  # empty: pip and nothing else
  local extra
  extra=$("$work/venv/bin/python" -m pip list --format=freeze --exclude pip --exclude setuptools)
  [ -z "$extra" ] || { echo "the new virtual environment is not empty: $extra"; exit 1; }
}

install_wheel() {
  "$work/venv/bin/python" -m pip install --quiet --disable-pip-version-check \
    --constraint environment.txt "$work"/dist/thesislib-*.whl
}

check_modules() {
  # run outside the checkout, so that `import thesislib` can only find the installed wheel
  (cd "$work" && "$work/venv/bin/python" - <<'PY'
import importlib
import importlib.util
import pathlib
import pkgutil

import thesislib

location = pathlib.Path(thesislib.__file__).resolve()
assert "site-packages" in location.parts, f"thesislib imported from {location}, not the wheel"
# only the core: none of the optional groups' packages is installed
for name in ("myst_nb", "IPython", "jupyter_book", "rockit", "do_mpc", "gekko", "dymos",
             "dask", "distributed"):
    assert importlib.util.find_spec(name) is None, f"{name} is installed without being asked for"
modules = sorted(m.name for m in pkgutil.iter_modules(thesislib.__path__)
                 if not m.name.startswith("_"))
for name in modules:
    importlib.import_module(f"thesislib.{name}")
assert len(modules) >= 20, modules
print(f"imported thesislib and its {len(modules)} public modules from {location.parent}:")
print("  " + ", ".join(modules))
PY
  )
}

readme_example() {
  # the Python block that follows the marker in README.md
  awk '/<!-- install-check: library example -->/ {found=1; next}
       found && /^```python/ {inside=1; next}
       inside && /^```/ {exit}
       inside {print}' README.md > "$work/example.py"
  [ -s "$work/example.py" ] || { echo "README.md has no marked library example"; exit 1; }
  (cd "$work" && MPLBACKEND=Agg "$work/venv/bin/python" example.py)
}

begin=$(date +%s)
step wheel build_wheel
step venv empty_venv
step install install_wheel
step import check_modules
step readme-example readme_example
echo "install-check: the wheel installs into an empty venv, imports and runs the README example" \
  "($(( $(date +%s) - begin )) s)"
