#!/usr/bin/env bash
# How long a thermocal report takes to open in a browser: headless Chromium loads a page that
# holds REPORT_DIR/report.html in an iframe and records, in the page itself, the time from the
# start of navigation to the iframe's load event (the report parsed, its inline SVG plots built and
# laid out) and to the first animation frame after it (painted). The same page with an empty
# iframe is the baseline (Chromium's own start-up inside the page); both are printed, as the
# median of RUNS runs, with the report's size.
#
# Usage: scripts/bench-report-open.sh REPORT_DIR [RUNS]     (RUNS default 5)
# Environment: CHROMIUM (default: chromium, else chromium-browser).
# Exit 0 ok, 2 usage error, 77 Chromium not installed. A benchmark, not a test: it asserts nothing.
set -euo pipefail

if [ $# -lt 1 ] || [ $# -gt 2 ]; then
  echo "usage: $0 REPORT_DIR [RUNS]" >&2
  exit 2
fi
html="$1/report.html"
runs=${2:-5}
if [ ! -f "$html" ]; then
  echo "bench-report-open: $html: no such file" >&2
  exit 2
fi
# shellcheck source=lib/chromium.sh
. "$(dirname "${BASH_SOURCE[0]}")/lib/chromium.sh"
find_chromium bench-report-open

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cp "$html" "$work/report.html"
: >"$work/empty.html"
page() {  # $1: the iframe's document
  cat >"$work/open-$1" <<EOF
<!DOCTYPE html><html><body><pre id="t">pending</pre>
<iframe id="f" src="$1" style="width:1280px;height:900px"></iframe>
<script>
document.getElementById('f').addEventListener('load', function () {
  var loaded = performance.now();
  requestAnimationFrame(function () {
    document.getElementById('t').textContent =
        'load_ms=' + loaded.toFixed(1) + ' paint_ms=' + performance.now().toFixed(1);
  });
});
</script></body></html>
EOF
}
page report.html
page empty.html

flags=(--headless --no-sandbox --disable-gpu --disable-quic --no-first-run
       --disable-background-networking --disable-component-update --disable-sync
       --disable-dev-shm-usage --hide-scrollbars --window-size=1280,1000
       --allow-file-access-from-files)

measure() {  # $1: page; prints "load paint" per run
  for _ in $(seq "$runs"); do
    timeout 120 "$browser" "${flags[@]}" --user-data-dir="$(mktemp -d -p "$work")" \
      --dump-dom "file://$work/open-$1" 2>/dev/null |
      sed -n 's/.*load_ms=\([0-9.]*\) paint_ms=\([0-9.]*\).*/\1 \2/p'
  done
}
median() { sort -n | awk '{ v[NR] = $1 } END { if (NR == 0) print "n/a"; else print v[int((NR + 1) / 2)] }'; }

size=$(stat -c %s "$html")
report=$(measure report.html)
base=$(measure empty.html)
if [ -z "$report" ]; then
  echo "bench-report-open: Chromium loaded the page but recorded no time" >&2
  exit 1
fi
printf 'report.html %s bytes, %s runs (median):\n' "$size" "$runs"
printf '  report: load %s ms, painted %s ms\n' \
  "$(echo "$report" | awk '{ print $1 }' | median)" "$(echo "$report" | awk '{ print $2 }' | median)"
printf '  empty:  load %s ms, painted %s ms (baseline)\n' \
  "$(echo "$base" | awk '{ print $1 }' | median)" "$(echo "$base" | awk '{ print $2 }' | median)"
