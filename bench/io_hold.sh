#!/usr/bin/env bash
# How long a heavy request holds the server's io thread (issue 6 §3), the thread that also
# streams REFERENCE to the robots: the latency of GET /api/robots, answered on the io
# thread, while POST /api/scenarios/reference?points=20000 requests with a large waypoint
# scenario (30 000 waypoints, 634 KB, under the 1 MiB body limit) run one after another,
# against the same GETs with nothing else in flight (the baseline, in the same command).
# Figures in docs/reliability.md ("Limits").
#
#   bench/io_hold.sh [BUILD_DIR]     default: $IO_HOLD_BUILD_DIR, else build/
#
# Environment: IO_HOLD_POSTS (5 POSTs), IO_HOLD_BASELINE_S (3 s of baseline GETs).
# Traffic stays on 127.0.0.1; logs in BUILD_DIR/io_hold/.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD_DIR="${1:-${IO_HOLD_BUILD_DIR:-$ROOT/build}}"
BIN="$BUILD_DIR/bin"
OUT="$BUILD_DIR/io_hold"
POSTS="${IO_HOLD_POSTS:-5}"
BASELINE_S="${IO_HOLD_BASELINE_S:-3}"
BENCH_NAME=io_hold
# shellcheck source=lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

# One GET /api/robots; prints its wall time [ms].
timed_get() {
  local t0 t1 r
  t0="$(now_s)"
  r="$(http GET "$HTTP_PORT" /api/robots)"
  t1="$(now_s)"
  [ "$(status_of "$r")" = 200 ] || die "GET /api/robots: $(head -1 <<<"$r")"
  calc "1000 * ($t1 - $t0)" 2
}

# 30 000 waypoints 0.01 s apart on a zig-zag, compact JSON.
write_scenario() {
  awk 'BEGIN {
    n = 30000
    printf "{\"name\":\"big\",\"duration\":%.2f,\"reference\":{\"type\":\"waypoints\",\"points\":[", (n - 1) * 0.01
    for (i = 0; i < n; ++i)
      printf "%s[%.2f,%.3f,%.3f]", (i ? "," : ""), i * 0.01, i * 0.005, (i * 0.007) % 3
    printf "]},\"agents\":[{\"id\":\"a1\",\"robot\":\"agent1\",\"leader\":\"reference\",\"start\":[0,0,0]}]}\n"
  }'
}

main() {
  if [ "${1:-}" = -h ] || [ "${1:-}" = --help ]; then print_help; return; fi
  [ $# -le 1 ] || die "one argument at most, the build directory"
  [ -x "$BIN/testbed-server" ] || die "$BIN/testbed-server is missing: cmake --build $BUILD_DIR --target testbed-server"
  rm -rf "$OUT"; mkdir -p "$OUT"
  TMP="$(mktemp -d "${TMPDIR:-/tmp}/io_hold.XXXXXX")"
  write_scenario >"$OUT/big.json"
  SERVER_LOG_DIR="$OUT" start_server "$TMP" --db "$TMP/testbed.db" --quiet
  say "server $SERVER_PID on HTTP $HTTP_PORT; baseline ${BASELINE_S} s"

  local -a base=() loaded=() posts=()
  local end
  end="$(calc "$(now_s) + $BASELINE_S" 3)"
  while awk -v a="$(now_s)" -v b="$end" 'BEGIN { exit !(a < b) }'; do base+=("$(timed_get)"); done

  say "$POSTS POSTs of $(wc -c <"$OUT/big.json") bytes to /api/scenarios/reference?points=20000, with GETs meanwhile"
  (
    for _ in $(seq "$POSTS"); do
      t0="$(now_s)"
      r="$(http POST "$HTTP_PORT" '/api/scenarios/reference?points=20000' "$OUT/big.json")"
      echo "$(status_of "$r") $(calc "1000 * ($(now_s) - $t0)" 0)"
    done >"$OUT/posts.txt"
  ) &
  local poster=$!
  while alive "$poster"; do loaded+=("$(timed_get)"); done
  wait "$poster" || die "the POSTs failed"
  while read -r code ms; do
    [ "$code" = 200 ] || die "POST /api/scenarios/reference answered $code"
    posts+=("$ms")
  done <"$OUT/posts.txt"
  stop_all

  {
    echo "Machine: $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg)."
    echo
    echo "| GET /api/robots [ms] | requests | p50 | max | max / baseline max |"
    echo "|---|---|---|---|---|"
    echo "| baseline, nothing else in flight | ${#base[@]} | $(median "${base[@]}") | $(maximum "${base[@]}") | 1 |"
    echo "| during the POSTs | ${#loaded[@]} | $(median "${loaded[@]}") | $(maximum "${loaded[@]}") | $(calc "$(maximum "${loaded[@]}") / $(maximum "${base[@]}")" 2) |"
    echo
    echo "POST /api/scenarios/reference?points=20000 itself: median $(median "${posts[@]}") ms (of ${#posts[@]})."
  } | tee "$OUT/summary.md"
}

main "$@"
