#!/usr/bin/env bash
# The README's second command: installs what is missing, builds in Release (GCC), runs the whole
# test suite through ctest, then builds it once more with clang++ under AddressSanitizer +
# UndefinedBehaviorSanitizer with libFuzzer's instrumentation, runs the suite there (all but the
# long whole-pipeline tests of tests/sanitizer-skip.txt, which the Release pass runs), and runs each
# libFuzzer target of that build for THERMOCAL_FUZZ_SECONDS (default 20) seconds: any finding
# fails the script.
# Set THERMOCAL_SKIP_SANITIZERS=1 or THERMOCAL_SKIP_FUZZ=1 to skip those passes locally.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
jobs="$(nproc 2>/dev/null || echo 2)"

bash "$root/scripts/install-deps.sh"

echo "[test] Release build"
bash "$root/scripts/build.sh" "$root/build"
(cd "$root/build" && ctest --output-on-failure -j "$jobs")

# The sanitizer tree: clang++, AddressSanitizer + UndefinedBehaviorSanitizer, and libFuzzer's
# coverage instrumentation, so that the same build runs the whole suite sanitised and then the
# fuzz targets (one build where two are not needed). -O2 -g without CMake's default -DNDEBUG, so
# that every assertion (Eigen's, and the library headers') runs under the sanitizers too;
# THERMOCAL_CHECK is on in every build anyway. Benchmarks are not needed there.
werror=OFF
if [ "${CI:-}" = "true" ]; then werror=ON; fi
skip_san="${THERMOCAL_SKIP_SANITIZERS:-0}"
skip_fuzz="${THERMOCAL_SKIP_FUZZ:-0}"
if [ "$skip_san" != "1" ] || [ "$skip_fuzz" != "1" ]; then
  echo "[test] ASan+UBSan+fuzzer build (clang++)"
  CXX=clang++ cmake -S "$root" -B "$root/build-asan" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
        -DTHERMOCAL_SANITIZE=ON -DTHERMOCAL_FUZZ=ON -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -g" \
        -DTHERMOCAL_BUILD_TESTS="$([ "$skip_san" = "1" ] && echo OFF || echo ON)" \
        -DTHERMOCAL_BUILD_BENCHMARKS=OFF -DTHERMOCAL_WERROR="$werror" >/dev/null
  cmake --build "$root/build-asan" -j "$jobs"
fi
if [ "$skip_san" != "1" ]; then
  # The whole-pipeline tests listed in tests/sanitizer-skip.txt run in the Release pass only.
  skip_re="$(grep -v -e '^#' -e '^$' "$root/tests/sanitizer-skip.txt" | paste -sd '|')"
  echo "[test] the suite under ASan+UBSan (without tests/sanitizer-skip.txt)"
  (cd "$root/build-asan" && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 \
     UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
     ctest --output-on-failure -j "$jobs" -E "$skip_re")
fi
if [ "$skip_fuzz" != "1" ]; then
  echo "[test] fuzzing (${THERMOCAL_FUZZ_SECONDS:-20} s per target)"
  THERMOCAL_FUZZ_BUILD="$root/build-asan" THERMOCAL_FUZZ_CONFIGURED=1 \
    bash "$root/scripts/fuzz.sh" "${THERMOCAL_FUZZ_SECONDS:-20}"
fi
echo "[test] all passed"
