#!/usr/bin/env bash
# A leader chain live and offline (issue 12.4, docs/control.md Finding 5): N agents on a line
# reference, a1 following the reference and a(i) following a(i-1) at offset (0.5, 0), agent i
# starting at (-0.6 i, ±0.2, 0°) (the scenario of tests/robot_client/leader_chain_harness.h).
# Runs it offline (testbed-sim) and live (testbed-server --run with `testbed-robot --fleet N`,
# at TIME_SCALE), and prints the peak |e| of each over every agent and sample, and the live
# run's end (finished, or stopped by the divergence monitor with its `diverged` event).
#
#   bench/chain.sh N CONTROL_RATE LOG_RATE DURATION [TIME_SCALE] [BUILD_DIR]
#
# Logs and the store in BUILD_DIR/chain/. Needs sqlite3. Traffic stays on 127.0.0.1. A live run
# takes DURATION / TIME_SCALE seconds plus a few; keep it short on a shared machine.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
N="$1" RATE="$2" LOG="$3" DURATION="$4" SCALE="${5:-1}"
BUILD_DIR="${6:-$ROOT/build}"
BIN="$BUILD_DIR/bin"
OUT="$BUILD_DIR/chain"
BENCH_NAME=chain
# shellcheck source=bench/lib.sh
source "$ROOT/bench/lib.sh"
rm -rf "$OUT" && mkdir -p "$OUT"

awk -v n="$N" -v c="$RATE" -v l="$LOG" -v d="$DURATION" 'BEGIN {
  printf "{\"name\": \"chain-%d\", \"duration\": %s, \"control_rate\": %d, \"log_rate\": %d,\n", n, d, c, l
  printf " \"reference\": {\"type\": \"line\", \"speed\": 0.5, \"start\": [0, 0, 0]},\n \"agents\": [\n"
  for (i = 1; i <= n; ++i)
    printf "  {\"id\": \"a%d\", \"robot\": \"agent1\", \"leader\": \"%s\", \"start\": [%.1f, %s, 0], \"offset\": [0.5, 0]}%s\n",
           i, (i == 1 ? "reference" : "a" (i - 1)), -0.6 * i, (i % 2 ? "0.2" : "-0.2"), (i < n ? "," : "")
  printf " ]}\n"
}' >"$OUT/chain.json"

"$BIN/testbed-sim" "$OUT/chain.json" --out "$OUT/offline" --quiet
offline="$(awk -F, 'NR == 1 { for (i = 1; i <= NF; ++i) col[$i] = i; next }
  { e = sqrt($col["ex"] ^ 2 + $col["ey"] ^ 2); if (e > m) m = e } END { printf "%.4g", m }' \
  "$OUT/offline/samples.csv")"
say "offline: peak |e| $offline m"

start_server "$OUT" --db "$OUT/testbed.db" --time-scale "$SCALE" --run "$OUT/chain.json" --quiet
start_fleet "$N" a "$OUT"
status=""
end_s=$(calc "$(now_s) + $DURATION / $SCALE + 30" 0)
while [ "$(calc "$(now_s)" 0)" -lt "$end_s" ]; do
  status="$(body_of "$(http GET "$HTTP_PORT" /api/experiments/1)" | grep -oE '"status": *"[a-z]+"' | head -1 | sed -E 's/.*"([a-z]+)"$/\1/')"
  case "$status" in finished | stopped | aborted) break ;; esac
  pause_s 0.2
done
stop_all
live="$(sqlite3 "$OUT/testbed.db" "SELECT printf('%.4g', max(sqrt(ex * ex + ey * ey))) FROM samples WHERE experiment = 1")"
diverged="$(sqlite3 "$OUT/testbed.db" "SELECT detail FROM events WHERE experiment = 1 AND kind = 'diverged'")"
say "live (time scale $SCALE): $status, peak |e| $live m${diverged:+; diverged: $diverged}"
