#!/usr/bin/env bash
# Runs the end-to-end suite N times in a row from a fresh clone of this repository's HEAD
# (the first run is the whole .ci/run: build, venv, all tests), optionally with a CPU hog busy
# on one core beside it, and stops at the first failure. Timing assertions are collected for
# tools/timing_report.py.
#
#   tools/e2e_series.sh 30            # 30 consecutive runs
#   tools/e2e_series.sh 10 --hog      # 10 runs with one core kept busy
#   TRAY_SERIES_REUSE=/tmp/tray_series.X/p tools/e2e_series.sh 10 --hog
#                                     # in the clone of an earlier series (built, venv made):
#                                     # every run is the e2e suite alone
#
# Prints the count, each run's wall time and the slowest tests (pytest --durations).
#
# Two series (or a series and .ci/run) at once need disjoint TRAY_TRANSPORT_DOMAIN bases: the
# suite uses base, base+25 (fuzz), base+50..54 (execute, capture, simulation, soak) and
# base+100+N (lifecycle: N = 2, 7, 15, 19), e.g. 30, 14 and 60 together.
set -euo pipefail
N="${1:?runs}"
HOG="${2:-}"
SRC="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
WORK="$(mktemp -d /tmp/tray_series.XXXXXX)"
REUSE="${TRAY_SERIES_REUSE:-}"
if [[ -n "$REUSE" ]]; then
  cd "$REUSE"
  echo "reusing $REUSE at $(git log --oneline -1)"
else
  git clone -q "$SRC" "$WORK/p"
  cd "$WORK/p"
fi
export TRAY_TRANSPORT_TIMINGS="$WORK/timings.jsonl"
: "${TRAY_TRANSPORT_DOMAIN:=42}"
export TRAY_TRANSPORT_DOMAIN
hog_pid=""
cleanup() { [[ -n "$hog_pid" ]] && kill "$hog_pid" 2>/dev/null || true; }
trap cleanup EXIT
if [[ "$HOG" == "--hog" ]]; then
  # One busy process pinned to CPU 0 for the whole series.
  taskset -c 0 sh -c 'while :; do :; done' &
  hog_pid=$!
  echo "CPU hog on core 0: pid $hog_pid"
fi
echo "series in $WORK (timings: $TRAY_TRANSPORT_TIMINGS)"
for i in $(seq 1 "$N"); do
  start=$SECONDS
  if [[ $i -eq 1 && -z "$REUSE" ]]; then
    bash .ci/run > "$WORK/run$i.log" 2>&1 || { echo "run $i FAILED (see $WORK/run$i.log)"; tail -30 "$WORK/run$i.log"; exit 1; }
  else
    .venv/bin/python -m pytest tests/e2e -q -ra --durations=5 > "$WORK/run$i.log" 2>&1 || { echo "run $i FAILED (see $WORK/run$i.log)"; grep -E "^(FAILED|ERROR)|Error" "$WORK/run$i.log" | head -20; exit 1; }
  fi
  echo "run $i passed in $((SECONDS - start)) s: $(grep -E '[0-9]+ passed' "$WORK/run$i.log" | tail -1)"
done
echo "$N of $N runs passed"
python3 "$SRC/tools/timing_report.py" "$TRAY_TRANSPORT_TIMINGS"
echo "slowest tests (last run):"
grep -A7 "slowest" "$WORK/run$N.log" | tail -6 || true
