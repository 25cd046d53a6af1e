#!/usr/bin/env bash
# A long high-rate chamber log for the streaming benchmarks (issue 14: "a 72 h 1 kHz log"),
# written row by row by awk (thermocal simulate holds the whole run in memory, ~160 bytes per
# row: 40 GB at 260 M rows). The profile: a triangle between -20 and +60 degC at 2 degC/min with
# 30 min soaks at both ends (2 h per cycle); sensor_temp_c with 0.01 degC of noise; gyro_x,
# gyro_y and accel_z = a linear offset in T + white noise (1e-3 rad/s, 5e-3 m/s^2). Not a
# physical chain (no lag, no dT/dt term): the benchmark measures the reading, not the model.
#
# Usage: scripts/gen-long-log.sh OUT [HOURS] [RATE_HZ]   (default 72 h at 1000 Hz: 259.2 M rows,
#   about 11 GB; about 2 s per million rows on one core)
# Exit 0 ok, 2 usage error.
set -euo pipefail
out=${1:-}
hours=${2:-72}
rate=${3:-1000}
if [ -z "$out" ] || ! [[ "$hours" =~ ^[0-9.]+$ ]] || ! [[ "$rate" =~ ^[0-9.]+$ ]]; then
  echo "usage: $0 OUT [HOURS] [RATE_HZ]" >&2
  exit 2
fi
{
  echo "time_s,sensor_temp_c,gyro_x_rad_s,gyro_y_rad_s,accel_z_m_s2"
  awk -v hours="$hours" -v rate="$rate" 'BEGIN {
    srand(3); pi = 3.141592653589793; ramp = 2400; half = ramp + 1800; period = 2 * half
    rows = int(hours * 3600 * rate + 0.5); dt = 1 / rate
    for (i = 0; i < rows; i++) {
      t = i * dt; u = t % period; v = (u < half) ? u : u - half
      if (u < half) temp = (v < ramp) ? -20 + v / 30 : 60; else temp = (v < ramp) ? 60 - v / 30 : -20
      d = temp - 25
      n1 = sqrt(-2 * log(1 - rand())) * cos(2 * pi * rand())
      n2 = sqrt(-2 * log(1 - rand())) * cos(2 * pi * rand())
      n3 = sqrt(-2 * log(1 - rand())) * cos(2 * pi * rand())
      printf "%.3f,%.4f,%.6f,%.6f,%.5f\n", t, temp + 0.01 * n1, 2e-3 + 8e-5 * d + 1e-3 * n2,
             -1e-3 + 5e-5 * d + 1e-3 * n3, 9.85 + 1e-3 * d + 5e-3 * n1
    }
  }'
} >"$out"
