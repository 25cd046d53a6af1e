# Sourced by the scripts that open a report in headless Chromium (check-report.sh,
# bench-report-open.sh). find_chromium NAME sets $browser to $CHROMIUM, else the first of
# chromium / chromium-browser on PATH; when there is none it prints "NAME: Chromium not found" and
# exits 77 (ctest and gtest count that as skipped).
find_chromium() {
  browser=${CHROMIUM:-}
  if [ -z "$browser" ]; then
    for b in chromium chromium-browser; do
      if command -v "$b" >/dev/null 2>&1; then browser=$b; break; fi
    done
  fi
  if [ -z "$browser" ] || ! command -v "$browser" >/dev/null 2>&1; then
    echo "$1: Chromium not found (Debian package chromium; scripts/install-deps.sh)" >&2
    exit 77
  fi
}
