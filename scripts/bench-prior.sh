#!/usr/bin/env bash
# The population-prior study of docs/prior.md: curve error of new units against their truth from a
# short profile with the prior, without it, and from the full profile without it. Builds
# prior_fleet_test (Release tree build/) and runs it in its study mode, which prints the table.
#   THERMOCAL_PRIOR_UNITS  units in the prior (default 10)
#   THERMOCAL_PRIOR_NEW    new units fitted (default 3)
#   THERMOCAL_PRIOR_ORDER / THERMOCAL_PRIOR_DTDT_ORDER  the common basis (default 3 / 0)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${THERMOCAL_BUILD_DIR:-$root/build}"
if [ ! -f "$build/CMakeCache.txt" ]; then
  cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
fi
cmake --build "$build" -j "${THERMOCAL_JOBS:-2}" --target prior_fleet_test thermocal >/dev/null
THERMOCAL_PRIOR_STUDY=1 "$build/tests/prior_fleet_test" \
  --gtest_filter=PriorFleet.PriorShortensTheRunOnNewUnits --gtest_brief=1 | grep -v '^\[\|^Running\|^$' || true
