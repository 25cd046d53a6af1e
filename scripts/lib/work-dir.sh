# Sourced by the bench and evaluation scripts (bench-24h.sh, bench-fleet.sh, bench-triad.sh,
# eval-out-of-family.sh): sets `work` to $WORK (created if missing, kept at the end) or to a new
# temporary directory removed when the script exits.
if [ -n "${WORK:-}" ]; then
  work=$WORK
  mkdir -p "$work"
else
  work=$(mktemp -d)
  trap 'rm -rf "$work"' EXIT
fi
