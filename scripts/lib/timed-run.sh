# Sourced by the bench scripts (bench-24h.sh, bench-stream.sh): one command timed by GNU time.
#
# timed_run NAME WIDTH LABEL COMMAND...: runs COMMAND with stdout and stderr to $work/out.txt and
# $work/err.txt, prints LABEL (padded to WIDTH) with the wall time, CPU (user + sys), peak RSS and
# the load average, and appends "LABEL wall" to $work/times.txt. A failure prints the command's
# stderr after "NAME: LABEL failed (rc):" and exits 2, except exit 1 of `thermocal validate`
# (its third word): a verdict (a limit exceeded), not a failure of the run.
timed_run() {
  local name=$1 width=$2 label=$3
  shift 3
  /usr/bin/time -f "%e %U %S %M" -o "$work/time.txt" "$@" >"$work/out.txt" 2>"$work/err.txt" || {
    local rc=$?
    if [ "$rc" -ne 1 ] || [ "${3:-}" != validate ]; then
      echo "$name: $label failed ($rc):" >&2
      cat "$work/err.txt" >&2
      exit 2
    fi
  }
  local wall user sys rss
  read -r wall user sys rss <"$work/time.txt"
  printf "%-${width}s wall %6.2f s  CPU %6.2f s  peak RSS %5d MiB  (load %s)\n" "$label" "$wall" \
    "$(awk -v u="$user" -v s="$sys" 'BEGIN {print u + s}')" $((rss / 1024)) \
    "$(cut -d' ' -f1 /proc/loadavg)"
  echo "$label $wall" >>"$work/times.txt"
}
