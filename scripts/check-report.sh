#!/usr/bin/env bash
# Opens a thermocal report (DIR/report.html, or PAGE) in headless Chromium and checks that it
# renders its plots: the rendered DOM (--dump-dom) holds at least MIN_SVG <svg> elements with drawn
# paths and the page's MARKER, and a screenshot (--screenshot) is a non-trivial PNG.
#
# Usage: scripts/check-report.sh REPORT_DIR [MIN_SVG] [SCREENSHOT.png]
#   MIN_SVG     default 1
#   SCREENSHOT  where to keep the screenshot (default: a temporary file, removed)
# Environment: CHROMIUM (default: chromium, else chromium-browser); PAGE (default report.html;
# fleet.html for a batch's fleet summary); MARKER (default id="overall-verdict", the report's
# verdict; id="yield" for fleet.html).
# Exit 0 ok, 1 check failed, 2 usage error, 77 Chromium not installed (ctest/gtest: skipped).
set -euo pipefail

if [ $# -lt 1 ] || [ $# -gt 3 ]; then
  echo "usage: $0 REPORT_DIR [MIN_SVG] [SCREENSHOT.png]" >&2
  exit 2
fi
dir=$1
min_svg=${2:-1}
page=${PAGE:-report.html}
marker=${MARKER:-id=\"overall-verdict\"}
html="$dir/$page"
if [ ! -f "$html" ]; then
  echo "check-report: $html: no such file" >&2
  exit 2
fi

# shellcheck source=lib/chromium.sh
. "$(dirname "${BASH_SOURCE[0]}")/lib/chromium.sh"
find_chromium check-report

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
shot=${3:-$work/shot.png}
url="file://$(cd "$(dirname "$html")" && pwd)/$(basename "$html")"

flags=(--headless --no-sandbox --disable-gpu --disable-quic --no-first-run
       --disable-background-networking --disable-component-update --disable-sync
       --disable-dev-shm-usage --hide-scrollbars)

# 1. Rendered DOM.
timeout 120 "$browser" "${flags[@]}" --user-data-dir="$(mktemp -d -p "$work")" \
  --dump-dom "$url" >"$work/dom.html" 2>"$work/dom.err" || {
  echo "check-report: chromium --dump-dom failed:" >&2
  tail -20 "$work/dom.err" >&2
  exit 1
}
n_svg=$(grep -o '<svg' "$work/dom.html" | wc -l)
n_path=$(grep -o '<path' "$work/dom.html" | wc -l)
if [ "$n_svg" -lt "$min_svg" ]; then
  echo "check-report: the rendered DOM has $n_svg <svg> elements, expected at least $min_svg" >&2
  exit 1
fi
if [ "$n_path" -lt "$n_svg" ]; then
  echo "check-report: the rendered DOM has only $n_path <path> elements for $n_svg plots" >&2
  exit 1
fi
if ! grep -qF "$marker" "$work/dom.html"; then
  echo "check-report: the rendered DOM has no $marker" >&2
  exit 1
fi

# 2. Screenshot of the top of the page (summary and the first plots).
rm -f "$shot"
timeout 120 "$browser" "${flags[@]}" --user-data-dir="$(mktemp -d -p "$work")" \
  --window-size=1100,2400 --screenshot="$shot" "$url" >"$work/shot.out" 2>"$work/shot.err" || {
  echo "check-report: chromium --screenshot failed:" >&2
  tail -20 "$work/shot.err" >&2
  exit 1
}
if [ ! -s "$shot" ]; then
  echo "check-report: no screenshot written" >&2
  exit 1
fi
magic=$(head -c 8 "$shot" | od -An -tx1 | tr -d ' \n')
if [ "$magic" != "89504e470d0a1a0a" ]; then
  echo "check-report: $shot is not a PNG" >&2
  exit 1
fi
# A blank 1100x2400 page compresses to a few kB; plots with thousands of coloured points and text
# give well over 50 kB.
size=$(stat -c %s "$shot")
if [ "$size" -lt 50000 ]; then
  echo "check-report: screenshot only $size bytes: the page looks blank" >&2
  exit 1
fi
echo "check-report: ok: $n_svg plots, $n_path paths in the rendered DOM; screenshot $size bytes"
