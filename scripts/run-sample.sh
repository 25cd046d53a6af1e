#!/usr/bin/env bash
# The README's first command: installs what is missing, builds in Release, and runs the whole
# thermocal pipeline on the bundled sample chamber log, leaving the results in out/sample/.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/install-deps.sh"
echo "[sample] building (Release)"
bash "$root/scripts/build.sh" "$root/build" >/dev/null
tc="$root/build/src/thermocal"
log="$root/data/sample/standard-1hz.csv"
out="$root/out/sample"
mkdir -p "$out"

echo "[sample] 1/2 check: $log"
"$tc" check "$log" | tee "$out/check.txt"
echo "[sample] 2/2 segment"
"$tc" segment "$log" | tee "$out/segments.txt"
"$tc" segment "$log" --json --out "$out/segments.json" >/dev/null

echo
echo "[sample] results in $out:"
ls -1 "$out" | sed 's/^/  /'
