#!/usr/bin/env bash
# hp6glue set-up, main job and tests on a Debian 12 or 13 machine.
#   tools/dev.sh demo [ARGS]   set up, then run the main job on the bundled example (hp6glue demo)
#   tools/dev.sh test          set up, then run every test: ctest (C++ + consumer) and pytest (installed package),
#                              with line coverage: cpp/src from ctest (gcovr), python/hp6glue from pytest
#                              (pytest-cov; the whole suite fails under 90 %); build/coverage{,-cpp}.xml
#   tools/dev.sh test-portable the same with numpy's SIMD kernels limited in pytest and not in its subprocesses
#   tools/dev.sh wheel         build the wheel, repair it with auditwheel (manylinux, libraries bundled with
#                              their licences) and the sdist, into dist/
#   tools/dev.sh wheel-check   install dist/'s repaired wheel into a fresh venv, run hp6glue demo, check ldd and
#                              the dependency tree (tools/check_wheel.py)
#   tools/dev.sh setup         only the set-up: Debian packages, virtual environment, build and install
#   tools/dev.sh lint          ruff, clang-format and mypy (type) checks
#   tools/dev.sh bench [NAME]  run the benchmarks in benchmarks/ and print their figures
#   tools/dev.sh sanitize      build the C++ tests under AddressSanitizer + UBSan and run them (must be clean)
# The set-up is idempotent: it installs only missing Debian packages, creates the environment once, and
# rebuilds and reinstalls the package only when its sources changed.
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
VENV=${HP6GLUE_VENV:-$ROOT/.venv}
BUILD=${HP6GLUE_BUILD:-$ROOT/build}
PYTHON=${PYTHON:-python3}
JOBS=${HP6GLUE_JOBS:-$(nproc 2>/dev/null || echo 2)}
# Line coverage the whole pytest run must reach (percent of python/hp6glue's statements).
COV_MIN=${HP6GLUE_COV_MIN:-90}

# Debian packages (same names on Debian 12 and 13; their versions differ, the CMake code handles both).
APT_PACKAGES=(g++ pkg-config libeigen3-dev liborocos-kdl-dev liburdfdom-dev libfcl-dev libassimp-dev
  libgtest-dev python3-dev python3-venv chromium libhwy-dev patchelf)
# Python tools needed to build (no build isolation, so the CMake build directory stays valid).
BUILD_TOOLS=("scikit-build-core>=0.10" "pybind11>=2.12" "cmake>=3.18" ninja setuptools wheel)
# Python tools for the portable wheel and the sdist (tools/dev.sh wheel); auditwheel uses Debian's patchelf.
# auditwheel 6.7 and later want patchelf >= 0.14.5; Debian 12 has 0.14.3.
WHEEL_TOOLS=("auditwheel>=6.1,<6.7" "build>=1.0")
DIST=${HP6GLUE_DIST:-$ROOT/dist}
# three.js for the report, fetched once at build time (tools/fetch_three_js.py) and shared by every build.
export HP6GLUE_THREE_JS_DIR=${HP6GLUE_THREE_JS_DIR:-$BUILD/three}

log() { printf '[hp6glue] %s\n' "$*" >&2; }

apt_setup() {
  local missing=()
  for p in "${APT_PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  local sudo=""
  [ "$(id -u)" -ne 0 ] && sudo="sudo"
  log "installing Debian packages: ${missing[*]}"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
}

venv_setup() {
  if [ ! -x "$VENV/bin/python" ]; then
    log "creating the virtual environment $VENV"
    "$PYTHON" -m venv "$VENV"
  fi
  local stamp="$VENV/.hp6glue-tools"
  local want
  want=$(printf '%s\n' "${BUILD_TOOLS[@]}" | sha1sum | cut -c1-12)
  if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
    log "installing build tools into the environment"
    "$VENV/bin/python" -m pip install -q --upgrade pip
    "$VENV/bin/python" -m pip install -q "${BUILD_TOOLS[@]}"
    echo "$want" >"$stamp"
  fi
}

source_hash() {
  # Every file that goes into the package or its build.
  (cd "$ROOT" && {
    if git rev-parse --is-inside-work-tree >/dev/null 2>&1; then
      git ls-files -co --exclude-standard -- CMakeLists.txt pyproject.toml cpp python third_party tools/fetch_three_js.py
    else
      find CMakeLists.txt pyproject.toml cpp python third_party tools/fetch_three_js.py -type f
    fi
  } | LC_ALL=C sort | xargs -d '\n' sha1sum | sha1sum | cut -c1-16)
}

package_setup() {
  local stamp="$VENV/.hp6glue-installed" want
  want=$(source_hash)
  if [ "$(cat "$stamp" 2>/dev/null)" = "$want" ] && "$VENV/bin/python" -c "import hp6glue._core" 2>/dev/null; then
    return 0
  fi
  log "building and installing hp6glue into $VENV"
  CMAKE_BUILD_PARALLEL_LEVEL=$JOBS "$VENV/bin/python" -m pip install -q --no-build-isolation \
    -Cbuild-dir="$BUILD/wheel" "$ROOT[test]"
  echo "$want" >"$stamp"
}

cpp_build() {
  local cmake="$VENV/bin/cmake"
  # The ctest tree is built with gcov counters (HP6GLUE_COVERAGE); a tree configured before that is
  # reconfigured once. The wheel's build (build/wheel) never has them.
  if ! grep -q '^HP6GLUE_COVERAGE:BOOL=ON$' "$BUILD/cpp/CMakeCache.txt" 2>/dev/null; then
    "$cmake" -S "$ROOT" -B "$BUILD/cpp" -G Ninja -DCMAKE_BUILD_TYPE=Release -DHP6GLUE_BUILD_TESTS=ON \
      -DHP6GLUE_COVERAGE=ON -DCMAKE_MAKE_PROGRAM="$VENV/bin/ninja" >/dev/null
  fi
  "$cmake" --build "$BUILD/cpp" -j "$JOBS"
}

run_ctest() {
  log "ctest"
  find "$BUILD/cpp" -name '*.gcda' -delete # counters of this run only
  (cd "$BUILD/cpp" && "$VENV/bin/ctest" --output-on-failure --no-tests=error -j "$JOBS")
  log "C++ line coverage of cpp/src from the ctest run (gcovr; lines not run: build/coverage-cpp.{txt,xml})"
  "$VENV/bin/gcovr" --root "$ROOT" --filter "$ROOT/cpp/src/" --object-directory "$BUILD/cpp" -j "$JOBS" \
    --sort uncovered-percent --txt "$BUILD/coverage-cpp.txt" --cobertura "$BUILD/coverage-cpp.xml" \
    --print-summary "$BUILD/cpp"
  # per file, least covered first, without the long "Missing" column
  awk '$1 == "File" || (NF >= 4 && $4 ~ /%$/) { printf "%-44s %7s %7s %6s\n", $1, $2, $3, $4; next }
       /^-+$/ { print substr($0, 1, 67); next } { print }' "$BUILD/coverage-cpp.txt"
}

# pytest's line-coverage options (pytest-cov, settings in [tool.coverage] of pyproject.toml; subprocesses of
# the CLI tests included): modules not fully covered and the total in the terminal, build/coverage.xml, and
# the COV_MIN threshold when the whole suite runs (no test path, -k or -m value among the arguments).
# --no-cov turns it off.
pytest_cov_args() {
  local a whole=1
  for a in "$@"; do
    case "$a" in -*) ;; *) whole=0 ;; esac
  done
  printf '%s\n' --cov=hp6glue --cov-report=term:skip-covered --cov-report="xml:$BUILD/coverage.xml"
  [ "$whole" = 1 ] && printf '%s\n' --cov-fail-under="$COV_MIN"
  return 0
}

# numpy's dispatched SIMD levels that this CPU has (those NPY_DISABLE_CPU_FEATURES may switch off; numpy
# refuses to disable its baseline).
simd_features() {
  "$VENV/bin/python" -c '
try:
    from numpy._core import _multiarray_umath as m
except ImportError:
    from numpy.core import _multiarray_umath as m
print(" ".join(f for f in m.__cpu_dispatch__ if m.__cpu_features__.get(f)))'
}

# pytest with this process's numpy kernels limited to the baseline and its subprocesses' not, so a test that
# compares floats exactly across processes fails (docs/DEVELOPING.md, "Floats across machines").
pytest_simd_split() {
  local features
  features=$(simd_features)
  log "pytest with NPY_DISABLE_CPU_FEATURES='$features' (subprocesses: every SIMD level)"
  cd "$ROOT"
  local cov
  mapfile -t cov < <(pytest_cov_args "$@")
  NPY_DISABLE_CPU_FEATURES="$features" HP6GLUE_SIMD_DISABLED="$features" HP6GLUE_SIMD_SPLIT=1 \
    "$VENV/bin/python" -m pytest "${cov[@]}" "$@"
}

# The wheel (same build folder as the installed package, so it is incremental), repaired by auditwheel for the
# oldest manylinux tag this machine's libraries allow, with the bundled libraries' licences; then the sdist.
wheel_build() {
  "$VENV/bin/python" -m pip install -q "${WHEEL_TOOLS[@]}"
  rm -rf "$DIST"
  mkdir -p "$DIST/raw"
  log "building the wheel"
  CMAKE_BUILD_PARALLEL_LEVEL=$JOBS "$VENV/bin/python" -m pip wheel -q --no-build-isolation --no-deps \
    -Cbuild-dir="$BUILD/wheel" -w "$DIST/raw" "$ROOT"
  local raw repaired
  raw=$(ls "$DIST"/raw/hp6glue-*.whl)
  log "auditwheel repair $(basename "$raw")"
  "$VENV/bin/auditwheel" repair -w "$DIST" "$raw" >/dev/null
  repaired=$(ls "$DIST"/hp6glue-*manylinux*.whl)
  "$VENV/bin/python" "$ROOT/tools/wheel_licenses.py" "$raw" "$repaired"
  rm -rf "$DIST/raw"
  log "building the sdist"
  "$VENV/bin/python" -m build -q --sdist --no-isolation -o "$DIST" "$ROOT" >/dev/null
  ls -l "$DIST"
}

setup() {
  apt_setup
  venv_setup
  package_setup
}

cmd=${1:-}
[ $# -gt 0 ] && shift
case "$cmd" in
  setup)
    setup
    cpp_build
    ;;
  demo)
    setup
    exec "$VENV/bin/hp6glue" demo "$@"
    ;;
  test)
    setup
    cpp_build
    run_ctest
    log "pytest (against the installed package)"
    cd "$ROOT"
    mapfile -t cov < <(pytest_cov_args "$@")
    "$VENV/bin/python" -m pytest "${cov[@]}" "$@"
    ;;
  test-portable)
    setup
    cpp_build
    run_ctest
    pytest_simd_split "$@"
    ;;
  wheel)
    setup
    wheel_build
    ;;
  wheel-check)
    venv_setup
    "$VENV/bin/python" "$ROOT/tools/check_wheel.py" --python "$PYTHON" "$(ls "$DIST"/hp6glue-*manylinux*.whl)"
    ;;
  lint)
    venv_setup
    # mypy pinned: a new release checks more (2.5 refused `except (A, *tuple)`), which must not fail CI unasked
    "$VENV/bin/python" -m pip install -q ruff clang-format "mypy==2.5.0"
    "$VENV/bin/ruff" check "$ROOT/python" "$ROOT/tests" "$ROOT/benchmarks" "$ROOT/examples"
    "$VENV/bin/ruff" format --check "$ROOT/python" "$ROOT/tests" "$ROOT/benchmarks" "$ROOT/examples"
    find "$ROOT/cpp" "$ROOT/tests/cpp" "$ROOT/examples" -name '*.[ch]pp' -print0 |
      xargs -0 "$VENV/bin/clang-format" --dry-run --Werror
    # typecheck: the package's sources with the settings of [tool.mypy] in pyproject.toml
    log "typecheck (mypy)"
    (cd "$ROOT" && "$VENV/bin/mypy")
    ;;
  sanitize)
    # The C++ unit tests under ASan + UBSan in their own build folder: any memory error, leak or undefined
    # behaviour fails the run (halt_on_error). The consumer test is left out (it installs a plain build).
    venv_setup
    flags="-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g"
    "$VENV/bin/cmake" -S "$ROOT" -B "$BUILD/sanitize" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
      -DHP6GLUE_BUILD_TESTS=ON -DCMAKE_MAKE_PROGRAM="$VENV/bin/ninja" -DCMAKE_CXX_FLAGS="$flags" \
      -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" \
      -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=address,undefined" >/dev/null
    "$VENV/bin/cmake" --build "$BUILD/sanitize" -j "$JOBS" --target hp6glue_tests
    log "ctest under ASan + UBSan"
    (cd "$BUILD/sanitize" &&
      ASAN_OPTIONS=detect_leaks=1:halt_on_error=1:abort_on_error=1 \
        UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
        "$VENV/bin/ctest" --output-on-failure --no-tests=error -j "$JOBS" -E cpp_consumer)
    ;;
  bench)
    setup
    cd "$ROOT"
    for b in benchmarks/bench_${1:-*}.py; do
      log "$b"
      "$VENV/bin/python" "$b"
    done
    ;;
  *)
    sed -n '2,17p' "$0" | sed 's/^# \{0,1\}//'
    [ -z "$cmd" ] || exit 2
    ;;
esac
