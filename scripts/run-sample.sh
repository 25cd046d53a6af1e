#!/usr/bin/env bash
# The README's first command: installs what is missing, builds in Release, and runs the whole
# thermocal pipeline on the bundled sample chamber log (data/sample/standard-1hz.csv), leaving the
# results in out/sample/:
#   check -> segment -> simulate a held-out run -> fit -> lag (+ fit from the case temperature)
#   -> compensate -> lut -> export (PX4, ArduPilot) -> validate (report.json + report.html)
#   -> a flight-controller log -> batch -> a multi-position run: the accelerometer triad
#      (scale factors, non-orthogonality, offsets against temperature) fitted, compensated on a
#      held-out run, as LUT, C header and flight-stack parameters, validated -> a long 100 Hz log
#      streamed (one parse, the rows replayed from a spill)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/install-deps.sh"
echo "[sample] building (Release)"
bash "$root/scripts/build.sh" "$root/build" >/dev/null
tc="$root/build/src/thermocal"
log="$root/data/sample/standard-1hz.csv"
out="$root/out/sample"
rm -rf "$out"
mkdir -p "$out"
step() { echo; echo "[sample] $*"; }

step "1/14 check: read and validate $log"
"$tc" check "$log" | tee "$out/check.txt"

step "2/14 segment: soaks, heating and cooling ramps"
"$tc" segment "$log" | tee "$out/segments.txt"
"$tc" --quiet segment "$log" --json --out "$out/segments.json" >/dev/null

step "3/14 simulate: a held-out run of the same unit (other ramp rates and range)"
"$tc" simulate --profile "$root/data/profiles/mixed-rates.json" \
  --sensor "$root/data/sensors/consumer-mems.json" --rate-hz 1 --seed 2 \
  --out "$out/heldout.csv" --truth "$out/heldout-truth.json"
# A copy without the die thermometer: as a unit whose sensor temperature is missing.
awk -F, 'BEGIN { OFS = "," }
  /^#/ { print; next }
  !h { for (i = 1; i <= NF; ++i) if ($i == "sensor_temp_c") s = i; h = 1 }
  { n = 0; line = ""; for (i = 1; i <= NF; ++i) if (i != s) line = line (n++ ? "," : "") $i; print line }' \
  "$out/heldout.csv" > "$out/heldout-case-only.csv"

step "4/14 fit: offset models (polynomial, dT/dt, RBF, drift; chosen by cross-validation)"
"$tc" fit "$log" --out "$out/model.json" | tee "$out/fit.txt"

step "5/14 lag: case -> die thermal lag (CVODES + Ceres), and a fit on the lag-predicted temperature"
"$tc" lag "$log" --drive case --nodes 1 --out "$out/lag.json" | tee "$out/lag.txt"
"$tc" fit --temperature lag --lag "$out/lag.json" "$log" --out "$out/model-lag.json" \
  > "$out/fit-lag.txt"
echo "fit on the lag-predicted temperature: $out/model-lag.json (summary in fit-lag.txt)"

step "6/14 compensate: the held-out run, and its case-only copy with the lag model"
"$tc" compensate "$out/model.json" "$out/heldout.csv" --out "$out/heldout-compensated.csv"
"$tc" compensate "$out/model-lag.json" "$out/heldout-case-only.csv" \
  --out "$out/heldout-case-only-compensated.csv"

step "7/14 lut: lookup tables (automatic step for 0.1 % interpolation error)"
"$tc" lut "$out/model.json" --format csv --band --out "$out/lut.csv"
"$tc" lut "$out/model.json" --format json --out "$out/lut.json"
"$tc" lut "$out/model.json" --format c-header --c-type float --out "$out/thermocal_lut.h"

step "8/14 export: flight-stack parameter files"
"$tc" export "$out/model.json" --format px4 --out "$out/px4-tc.params"
"$tc" export "$out/model.json" --format ardupilot --out "$out/ardupilot-tcal.parm"

step "9/14 validate: hysteresis and residuals on both runs against data/specs/consumer-mems.json"
"$tc" validate "$out/model.json" "$log" "$out/heldout.csv" \
  --spec "$root/data/specs/consumer-mems.json" --report "$out/report"

step "10/14 validate: the case-only calibration on the case-only held-out run"
"$tc" validate "$out/model-lag.json" "$out/heldout-case-only.csv" \
  --spec "$root/data/specs/consumer-mems.json" --report "$out/report-case-only"

step "11/14 flight-controller log: a run written as a PX4 ULog, fitted and exported as it is"
# The simulator writes a ULog as PX4's logger does (sensor_gyro every row, sensor_accel every
# second row, device id 0x2F0022): fit reads it directly (gyro and accel averaged onto one time
# base) and export takes TC_G0_ID / TC_A0_ID from the log.
"$tc" simulate --profile "$root/data/profiles/mixed-rates.json" \
  --sensor "$root/data/sensors/consumer-mems.json" --rate-hz 1 --seed 3 --format ulog \
  --out "$out/px4-run.ulg"
"$tc" fit "$out/px4-run.ulg" --out "$out/model-ulog.json" > "$out/fit-ulog.txt"
"$tc" export "$out/model-ulog.json" --format px4 --out "$out/px4-tc-ulog.params"
grep -E "TC_[GA]0_ID" "$out/px4-tc-ulog.params"

step "12/14 batch: a simulated fleet of 8 units (2 with a planted defect) through the whole pipeline, out-of-family units"
# simulate --fleet draws 8 units of the sensor type (the description as the population's mean,
# a spread per coefficient; docs/simulator.md) through a 2.8 h profile at 1 Hz; seed 3 plants a
# bump (unit-02, gyro_x) and a 5x dT/dt term (unit-07, gyro_x). fleet-truth.json says which.
"$tc" simulate --fleet 8 --defects 2 --seed 3 --rate-hz 1 \
  --profile "$root/data/profiles/fleet-short.json" \
  --sensor "$root/data/sensors/consumer-mems.json" --out "$out/fleet-sim"
set +e  # exit 1 when a unit misses the spec: the fleet table says which and why
"$tc" batch "$out/fleet-sim/manifest.csv" --out "$out/fleet" --jobs 2 \
  --spec "$root/data/specs/consumer-mems.json"
batch_exit=$?
set -e
[ "$batch_exit" -le 1 ] || exit "$batch_exit"
echo "planted (fleet-sim/fleet-truth.json):"
grep -E '"(unit|kind|channel)": ' "$out/fleet-sim/fleet-truth.json" | grep -B1 -A1 '"kind"' | sed 's/^ */  /'
echo "fleet summary: $out/fleet/fleet.json and $out/fleet/fleet.html"

step "13/14 multi-position: the accelerometer triad against temperature (the scalar |g| method)"
# The unit turned by hand through 12 orientations at each of five soaks (data/profiles/
# multi-position.json; a sensor with scale-factor errors and non-orthogonality drifting with
# temperature, and gyros that feel gravity: g-sensitivity G): fit detects the positions, fits
# the triad and, from the same positions and the calibrated up direction, the gyro's G; a
# held-out run at other soak temperatures and orientations is compensated with K(T) (raw - b(T))
# and the gyros with raw - offset(T) - G n.
tri="$out/triad"
mkdir -p "$tri"
"$tc" simulate --profile "$root/data/profiles/multi-position.json" \
  --sensor "$root/data/sensors/consumer-mems-triad.json" --rate-hz 1 --seed 1 \
  --out "$tri/multi-position.csv" --truth "$tri/multi-position-truth.json"
"$tc" simulate --profile "$root/data/profiles/multi-position-heldout.json" \
  --sensor "$root/data/sensors/consumer-mems-triad.json" --rate-hz 1 --seed 2 \
  --out "$tri/heldout.csv" --truth "$tri/heldout-truth.json"
"$tc" fit "$tri/multi-position.csv" --out "$tri/model.json" > "$tri/fit.txt"
grep -A 12 "^accelerometer triad:" "$tri/fit.txt"
grep -A 5 "^gyro g-sensitivity" "$tri/fit.txt"
"$tc" compensate "$tri/model.json" "$tri/heldout.csv" --out "$tri/heldout-compensated.csv"
"$tc" lut "$tri/model.json" --format csv --out "$tri/lut.csv"
"$tc" lut "$tri/model.json" --format c-header --out "$tri/thermocal_lut.h"
"$tc" export "$tri/model.json" --format px4 --out "$tri/px4-tc.params"
"$tc" export "$tri/model.json" --format ardupilot --out "$tri/ardupilot-tcal.parm"
"$tc" validate "$tri/model.json" "$tri/heldout.csv" \
  --spec "$root/data/specs/consumer-mems-triad.json" --report "$tri/report"

step "14/14 a long high-rate log streamed: 2 h at 100 Hz fitted (from the file and from a pipe), checked, segmented and validated, parsed once (fit and validate replay a spill)"
# --read streamed (what the default, auto, does with any regular text file): the rows spilled to an unnamed temporary file
# ($THERMOCAL_SPILL_DIR or $TMPDIR) and replayed; memory independent of the rows. The models of
# the two reads agree (the segments on 1 s block means: docs/model-format.md "Fitting a long log").
long="$out/long"
mkdir -p "$long"
bash "$root/scripts/gen-long-log.sh" "$long/run-2h-100hz.csv" 2 100
TIMEFORMAT="  %R s"
for mode in streamed whole; do
  echo "fit --read $mode:"
  time "$tc" -q fit --read "$mode" "$long/run-2h-100hz.csv" --out "$long/model-$mode.json" \
    > "$long/fit-$mode.txt"
  grep -E "^[a-z0-9_]+ \[|  model:" "$long/fit-$mode.txt" | paste - - | sed 's/^/  /'
done
"$tc" check --read streamed "$long/run-2h-100hz.csv" | grep -E "rows|sha256" | sed 's/^/  /'
# segment streamed: nothing kept but the 1 s block means (no spill), segmented and mapped back
# to the rows (docs/segmentation.md "Streamed").
"$tc" -q segment --read streamed "$long/run-2h-100hz.csv" --out "$long/segments.json" |
  grep -E "segments on|heating:|cooling:|block means" | sed 's/^/  /'
# A compressed log through a pipe: copied to a temporary file, then streamed as the file (the
# same model but for the log's name: docs/log-format.md "Pipes").
gzip -1 -c "$long/run-2h-100hz.csv" > "$long/run-2h-100hz.csv.gz"
echo "fit --read streamed of the same log from zcat (a pipe):"
time zcat "$long/run-2h-100hz.csv.gz" |
  "$tc" -q fit --read streamed /dev/stdin --out "$long/model-pipe.json" > /dev/null
if diff <(grep -v -e '"path"' -e created_utc -e command_line "$long/model-streamed.json") \
  <(grep -v -e '"path"' -e created_utc -e command_line "$long/model-pipe.json") > /dev/null; then
  echo "  the same model as from the file"
else
  echo "[sample] the piped log's model differs from the file's" >&2
  exit 2
fi
rm -f "$long/run-2h-100hz.csv.gz"
echo "validate --read streamed (report.json; exit 1 would be a failed verdict, not an error):"
rc=0
"$tc" -q validate "$long/model-streamed.json" "$long/run-2h-100hz.csv" --read streamed \
  --no-html --spec "$root/data/specs/consumer-mems.json" --report "$long/report" \
  > "$long/validate.txt" || rc=$?
[ "$rc" -le 1 ] || exit "$rc"
grep -E "^(metric|verdict|hysteresis_max |residual_rms)" "$long/validate.txt" | sed 's/^/  /'
rm -f "$long/run-2h-100hz.csv"  # 32 MB

echo
echo "[sample] results in $out:"
ls -1 "$out" | sed 's/^/  /'
echo "[sample] open $out/report/report.html in a browser for the calibration report,"
echo "[sample] and $out/fleet/fleet.html for the fleet's (curves, envelopes, out-of-family units)"
