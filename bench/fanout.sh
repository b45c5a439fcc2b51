#!/usr/bin/env bash
# WebSocket fan-out on loopback (issue 5): the server's CPU with N WebSocket clients on
# GET /ws against the same server with none (the baseline, measured in the same run),
# the snapshots/s each client gets, and the server's own STATE-to-snapshot latency
# (GET /api/telemetry). Figures in docs/performance.md.
#
#   bench/fanout.sh [BUILD_DIR]     default: $FANOUT_BUILD_DIR, else build/
#
# Each run: testbed-server on free ports (--db in a temporary directory, --quiet) and
# `testbed-robot --fleet R --name-prefix r`; a generated scenario (R agents r1..rR on a
# grid, all following a circle reference; control 100 Hz, log 50 Hz, stream 50 Hz, so the
# robots report at 50 Hz) is created with POST /api/experiments and started with POST
# .../start once every daemon is there. Once all R robots are running it waits SETTLE_S,
# then measures two windows of WINDOW_S each, in alternating order from run to run:
#   baseline: no WebSocket client;
#   fan-out:  bench-ws-fanout with C clients on ws://127.0.0.1:PORT/ws (the window starts
#             when the clients print "counting": every hello received, 1 s warm-up).
# In each window: server, server io thread and daemon CPU (utime + stime from
# /proc/PID/stat and /proc/PID/task/PID/stat over the window / wall time), and
# GET /api/telemetry at both ends (snapshots, drops, the latency percentiles over the last
# 10 000 states, i.e. the last 5 s with 100 robots at 20 Hz, and the tick's over the last
# 200 ticks, 10 s at 20 Hz: keep windows >= 10 s, or they mix in the window before).
# Then it SIGTERMs the server and the daemons and checks nothing it started is left.
# RUNS runs; the summary gives the medians over the runs (ratios: medians of the runs'
# ratios) and every run's figures.
#
# Needs only what the build makes, bash and coreutils (HTTP through bash's /dev/tcp).
# Traffic stays on 127.0.0.1. Logs and answers in BUILD_DIR/fanout/.
# Environment: FANOUT_RUNS (5), FANOUT_WINDOW_S (20, whole seconds), FANOUT_SETTLE_S (3),
# FANOUT_CLIENTS (10), FANOUT_ROBOTS (100), FANOUT_WS_RATE (20). About 55 s a run.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD_DIR="${1:-${FANOUT_BUILD_DIR:-$ROOT/build}}"
BIN="$BUILD_DIR/bin"
OUT="$BUILD_DIR/fanout"
RUNS="${FANOUT_RUNS:-5}"
WINDOW_S="${FANOUT_WINDOW_S:-20}"
SETTLE_S="${FANOUT_SETTLE_S:-3}"
CLIENTS="${FANOUT_CLIENTS:-10}"
ROBOTS="${FANOUT_ROBOTS:-100}"
WS_RATE="${FANOUT_WS_RATE:-20}"
CONTROL_RATE=100 LOG_RATE=50 STREAM_RATE=50  # [Hz]; the report rate is max(log_rate, 50) = 50 Hz

BENCH_NAME=fanout LEFTOVER_GLOBS=('testbed-*' 'bench-*') CLIENT_NAME=bench-ws-fanout
# shellcheck source=lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"

# ---------------------------------------------------------------- JSON

# A number from flat JSON (the server's keys are unique within what is searched).
json_num() { sed -nE "s/.*\"$2\":(-?[0-9.eE+-]+).*/\1/p" <<<"$1"; }
# The text of an object member: json_obj JSON key -> {...} (no nested objects inside).
json_obj() { sed -nE "s/.*\"$2\":(\{[^}]*\}).*/\1/p" <<<"$1"; }

# GET /api/telemetry into the associative array named $2 (and file $3).
telemetry() {
  local -n t="$2"
  local r body lat tick cpu
  r="$(http GET "$1" /api/telemetry)"
  [ "$(status_of "$r")" = 200 ] || die "GET /api/telemetry: $(head -1 <<<"$r")"
  body="$(body_of "$r")"
  printf '%s\n' "$body" >"$3"
  lat="$(json_obj "$body" state_to_snapshot_us)" tick="$(json_obj "$body" tick_us)"
  cpu="$(json_obj "$body" tick_cpu_us)"
  # shellcheck disable=SC2034  # t names the caller's array
  t=([clients]="$(json_num "$body" clients)" [snapshots]="$(json_num "$body" snapshots)"
     [dropped]="$(json_num "$body" dropped)"
     [p50]="$(json_num "$lat" p50)" [p99]="$(json_num "$lat" p99)" [max]="$(json_num "$lat" max)"
     [count]="$(json_num "$lat" count)" [mean]="$(json_num "$lat" mean)"
     [tick_p50]="$(json_num "$tick" p50)" [tick_p99]="$(json_num "$tick" p99)"
     [cpu_p50]="$(json_num "$cpu" p50)" [cpu_p99]="$(json_num "$cpu" p99)")
}

# Robots running, from GET /api/robots through bench-roundtrip-summary.
robots_running() {
  http GET "$1" /api/robots | "$BIN/bench-roundtrip-summary" --prefix r | sed -n 's/^running=//p'
}

# ---------------------------------------------------------------- the scenario

# R agents r1..rR on a grid, all following the circle reference itself. Long enough for
# both windows.
write_scenario() { grid_scenario "fanout-$1" "$1" r "$2"; }

# ---------------------------------------------------------------- one window

# Measures one window with no client (baseline) or CLIENTS clients (fanout); results into
# the associative array named $3.
measure() {
  local kind="$1" http_port="$2" dir="$4"
  local -n m="$3"
  local -A ta=() tb=()
  local t_a t_b srv_a srv_b io_a io_b rob_a rob_b cli_a=0 cli_b=0 key val
  if [ "$kind" = fanout ]; then
    # It counts 5 s longer than the window, so that the window ends with every client still
    # there even when this shell is slow (a loaded machine).
    "$BIN/bench-ws-fanout" --port "$http_port" --clients "$CLIENTS" --seconds $((WINDOW_S + 5)) --warmup 1 \
        >"$dir/clients.out" 2>"$dir/clients.log" &
    CLIENT_PID=$!
    for _ in $(seq 2000); do  # 40 s: the connections, 10 hellos of ~7 MB, the warm-up
      grep -q '^counting$' "$dir/clients.out" 2>/dev/null && break
      alive "$CLIENT_PID" || { cat "$dir/clients.log" >&2; die "bench-ws-fanout exited before counting"; }
      sleep 0.02
    done
    grep -q '^counting$' "$dir/clients.out" || die "bench-ws-fanout did not start counting in 40 s"
  fi
  t_a="$(now_s)"; srv_a="$(cpu_ticks "$SERVER_PID")"; io_a="$(cpu_ticks "$SERVER_PID" "$SERVER_PID")"
  rob_a="$(cpu_ticks "$ROBOTS_PID")"
  [ -z "$CLIENT_PID" ] || cli_a="$(cpu_ticks "$CLIENT_PID")"
  telemetry "$http_port" ta "$dir/telemetry-$kind-start.json"
  pause_s "$WINDOW_S"
  t_b="$(now_s)"; srv_b="$(cpu_ticks "$SERVER_PID")"; io_b="$(cpu_ticks "$SERVER_PID" "$SERVER_PID")"
  rob_b="$(cpu_ticks "$ROBOTS_PID")"
  [ -z "$CLIENT_PID" ] || cli_b="$(cpu_ticks "$CLIENT_PID")"
  telemetry "$http_port" tb "$dir/telemetry-$kind-end.json"
  local dt; dt="$(calc "$t_b - $t_a" 3)"
  m=([srv_cpu]="$(calc "100 * ($srv_b - $srv_a) / $CLK_TCK / $dt" 2)"
     [io_cpu]="$(calc "100 * ($io_b - $io_a) / $CLK_TCK / $dt" 2)"
     [rob_cpu]="$(calc "100 * ($rob_b - $rob_a) / $CLK_TCK / $dt" 2)"
     [cli_cpu]="$(calc "100 * ($cli_b - $cli_a) / $CLK_TCK / $dt" 2)"
     [clients]="${tb[clients]}" [snap_rate]="$(calc "(${tb[snapshots]} - ${ta[snapshots]}) / $dt" 2)"
     [dropped]="$(calc "${tb[dropped]} - ${ta[dropped]}" 0)"
     [state_rate]="$(calc "(${tb[count]} - ${ta[count]}) / $dt" 0)"
     [p50]="${tb[p50]}" [p99]="${tb[p99]}" [max]="${tb[max]}" [mean]="${tb[mean]}"
     [tick_p50]="${tb[tick_p50]}" [tick_p99]="${tb[tick_p99]}"
     [cpu_p50]="${tb[cpu_p50]}" [cpu_p99]="${tb[cpu_p99]}")
  if [ "$kind" = fanout ]; then
    wait "$CLIENT_PID" || { cat "$dir/clients.log" >&2; die "bench-ws-fanout failed"; }
    CLIENT_PID=""
    while IFS='=' read -r key val; do [ -z "$val" ] || m["c_$key"]="$val"; done <"$dir/clients.out"
    [ "${m[c_clients]:-}" = "$CLIENTS" ] || die "bench-ws-fanout printed no results (see $dir/clients.out)"
    { [ "${ta[clients]}" = "$CLIENTS" ] && [ "${m[clients]}" = "$CLIENTS" ]; } ||
      die "the server counted ${ta[clients]} clients at the start of the window and ${m[clients]} at its end, not $CLIENTS"
  fi
}

# ---------------------------------------------------------------- one run

# Run k: results in the associative arrays BASE_k and FAN_k.
run_once() {
  local k="$1" dir="$OUT/run-$1" http_port id r running
  mkdir -p "$dir"
  local db="$TMP/run-$k"; mkdir -p "$db"
  write_scenario "$ROBOTS" $((SETTLE_S + 2 * WINDOW_S + 90)) >"$dir/scenario.json"
  SERVER_LOG_DIR="$dir" start_server "$db" --db "$db/testbed.db" --ws-rate "$WS_RATE" --quiet
  start_fleet "$ROBOTS" r "$dir"
  http_port="$HTTP_PORT"
  say "run $k: server $SERVER_PID (UDP $UDP_PORT, HTTP $http_port), daemons $ROBOTS_PID"

  r="$(http POST "$http_port" /api/experiments "$dir/scenario.json")"
  [ "$(status_of "$r")" = 201 ] || die "POST /api/experiments: $(body_of "$r")"
  id="$(json_num "$(body_of "$r")" id)"
  for _ in $(seq 150); do  # 409 until every daemon is connected and assigned
    r="$(http POST "$http_port" "/api/experiments/$id/start")"
    [ "$(status_of "$r")" = 200 ] && break
    [ "$(status_of "$r")" = 409 ] || die "POST /api/experiments/$id/start: $(body_of "$r")"
    alive "$ROBOTS_PID" || { cat "$dir/robots.log" >&2; die "testbed-robot exited"; }
    sleep 0.2
  done
  [ "$(status_of "$r")" = 200 ] || die "experiment $id did not start in 30 s: $(body_of "$r")"
  for _ in $(seq 100); do
    running="$(robots_running "$http_port")"
    [ "$running" = "$ROBOTS" ] && break
    sleep 0.1
  done
  [ "$running" = "$ROBOTS" ] || die "only $running of $ROBOTS robots running 10 s after the start"
  say "run $k: experiment $id running with $ROBOTS robots; settling ${SETTLE_S} s"
  pause_s "$SETTLE_S"

  declare -gA "BASE_$k" "FAN_$k"
  local order=(baseline fanout)
  [ $((k % 2)) = 1 ] || order=(fanout baseline)
  for kind in "${order[@]}"; do
    say "run $k: $kind window, ${WINDOW_S} s"
    if [ "$kind" = baseline ]; then measure baseline "$http_port" "BASE_$k" "$dir"
    else measure fanout "$http_port" "FAN_$k" "$dir"; fi
  done
  running="$(robots_running "$http_port")"
  [ "$running" = "$ROBOTS" ] || say "warning: at the end only $running of $ROBOTS robots were running"

  stop_all
  local left; left="$(leftovers)"
  [ -z "$left" ] || die "left running after SIGTERM: $left"
  say "run $k: stopped (exit codes server/daemons: $STOP_RCS); nothing left running"
}

# ---------------------------------------------------------------- main

main() {
  if [ "${1:-}" = -h ] || [ "${1:-}" = --help ]; then print_help; return; fi
  [ $# -le 1 ] || die "one argument at most, the build directory (the knobs are environment variables: see --help)"
  for b in testbed-server testbed-robot bench-ws-fanout bench-roundtrip-summary; do
    [ -x "$BIN/$b" ] || die "$BIN/$b is missing: cmake --build $BUILD_DIR --target testbed-server testbed-robot bench-ws-fanout bench-roundtrip-summary"
  done
  rm -rf "$OUT"; mkdir -p "$OUT"
  TMP="$(mktemp -d "${TMPDIR:-/tmp}/fanout.XXXXXX")"
  local load_start; load_start="$(cut -d' ' -f1-3 /proc/loadavg)"
  for k in $(seq "$RUNS"); do run_once "$k"; done
  local load_end; load_end="$(cut -d' ' -f1-3 /proc/loadavg)"

  # Per-run figures, then their medians.
  local -a base_cpu fan_cpu diff ratio io_base io_fan io_diff io_ratio kinds rob_b rob_f cli per_client min_client total bytes size \
    p50_b p99_b p50_f p99_f mean_b mean_f tick50_b tick99_b tick50_f tick99_f cpu50_b cpu99_b cpu50_f cpu99_f cpu_diff age50 age99 snap_rate drops states events
  local k
  # shellcheck disable=SC2178  # b and f: namerefs to the runs' arrays
  for k in $(seq "$RUNS"); do
    unset -n b f; local -n b="BASE_$k" f="FAN_$k"
    base_cpu+=("${b[srv_cpu]}") fan_cpu+=("${f[srv_cpu]}")
    diff+=("$(calc "${f[srv_cpu]} - ${b[srv_cpu]}" 2)") ratio+=("$(calc "${f[srv_cpu]} / ${b[srv_cpu]}" 2)")
    io_base+=("${b[io_cpu]}") io_fan+=("${f[io_cpu]}")
    io_diff+=("$(calc "${f[io_cpu]} - ${b[io_cpu]}" 2)") io_ratio+=("$(calc "${f[io_cpu]} / ${b[io_cpu]}" 2)")
    kinds+=("${f[c_event_kinds]:-none}")
    rob_b+=("${b[rob_cpu]}") rob_f+=("${f[rob_cpu]}") cli+=("${f[cli_cpu]}")
    per_client+=("${f[c_snapshots_per_s_median]}") min_client+=("${f[c_snapshots_per_s_min]}")
    total+=("${f[c_snapshots_per_s_total]}") bytes+=("$(calc "${f[c_bytes_per_s_total]} / 1e6" 2)")
    size+=("${f[c_snapshot_bytes_mean]}") events+=("$(calc "${f[c_events]} / $CLIENTS / ${f[c_seconds]}" 2)")
    mean_b+=("${b[mean]}") mean_f+=("${f[mean]}")
    p50_b+=("${b[p50]}") p99_b+=("${b[p99]}") p50_f+=("${f[p50]}") p99_f+=("${f[p99]}")
    cpu50_b+=("${b[cpu_p50]}") cpu99_b+=("${b[cpu_p99]}") cpu50_f+=("${f[cpu_p50]}") cpu99_f+=("${f[cpu_p99]}")
    cpu_diff+=("$(calc "${f[cpu_p50]} - ${b[cpu_p50]}" 1)")
    tick50_b+=("${b[tick_p50]}") tick99_b+=("${b[tick_p99]}") tick50_f+=("${f[tick_p50]}") tick99_f+=("${f[tick_p99]}")
    age50+=("${f[c_age_p50_us]}") age99+=("${f[c_age_p99_us]}")
    snap_rate+=("${f[snap_rate]}") drops+=("$(calc "${f[dropped]} + ${b[dropped]}" 0)") states+=("${f[state_rate]}")
  done
  med() { calc "$(median "$@")" "${DIGITS:-0}"; }
  {
    echo "Machine: $(nproc) cores, $(sed -n 's/^model name\s*: //p' /proc/cpuinfo | head -1), Linux $(uname -r);"
    echo "load average at the start $load_start, at the end $load_end."
    echo "$RUNS runs; $ROBOTS robots reporting at 50 Hz; --ws-rate $WS_RATE; windows of ${WINDOW_S} s; $CLIENTS clients."
    echo
    echo "| medians of $RUNS runs | baseline: 0 clients | fan-out: $CLIENTS clients | fan-out − baseline | fan-out / baseline |"
    echo "|---|---|---|---|---|"
    echo "| server CPU [% of a core] | $(DIGITS=2 med "${base_cpu[@]}") | $(DIGITS=2 med "${fan_cpu[@]}") | $(DIGITS=2 med "${diff[@]}") | $(DIGITS=2 med "${ratio[@]}") |"
    echo "| its io thread (main thread) [% of a core] | $(DIGITS=2 med "${io_base[@]}") | $(DIGITS=2 med "${io_fan[@]}") | $(DIGITS=2 med "${io_diff[@]}") | $(DIGITS=2 med "${io_ratio[@]}") |"
    echo "| daemons' CPU [% of a core] | $(DIGITS=2 med "${rob_b[@]}") | $(DIGITS=2 med "${rob_f[@]}") | | |"
    echo "| state → snapshot p50 [µs] | $(med "${p50_b[@]}") | $(med "${p50_f[@]}") | | |"
    echo "| state → snapshot mean [µs] | $(med "${mean_b[@]}") | $(med "${mean_f[@]}") | | |"
    echo "| state → snapshot p99 [µs] | $(med "${p99_b[@]}") | $(med "${p99_f[@]}") | | |"
    echo "| tick: build + serialize + hand over, p50 [µs] | $(med "${tick50_b[@]}") | $(med "${tick50_f[@]}") | | |"
    echo "| tick p99 [µs] | $(med "${tick99_b[@]}") | $(med "${tick99_f[@]}") | | |"
    echo "| tick, io thread CPU time, p50 [µs] | $(med "${cpu50_b[@]}") | $(med "${cpu50_f[@]}") | $(med "${cpu_diff[@]}") | |"
    echo "| tick, io thread CPU time, p99 [µs] | $(med "${cpu99_b[@]}") | $(med "${cpu99_f[@]}") | | |"
    echo
    echo "Fan-out window, medians of $RUNS runs: snapshots/s per client $(DIGITS=2 med "${per_client[@]}")"
    echo "(lowest client of all runs $(minimum "${min_client[@]}")); delivered in all $(DIGITS=1 med "${total[@]}")/s,"
    echo "$(DIGITS=2 med "${bytes[@]}") MB/s; snapshot $(med "${size[@]}") bytes; server ticks $(DIGITS=2 med "${snap_rate[@]}")/s;"
    echo "states entering a snapshot $(med "${states[@]}")/s; events $(DIGITS=2 med "${events[@]}")/s per client"
    echo "(kinds received by all clients, each run: ${kinds[*]});"
    echo "snapshots dropped (both windows, each run) $(printf '%s+' "${drops[@]}" | sed 's/+$//');"
    echo "snapshot age at the client (client wall clock − t_wall) p50 $(med "${age50[@]}") µs, p99 $(med "${age99[@]}") µs;"
    echo "the clients' own CPU $(DIGITS=2 med "${cli[@]}") % of a core."
    echo
    echo "| run | order | server CPU base / fan-out [%] | ratio | mean base / fan-out [µs] | p50 base / fan-out [µs] | p99 base / fan-out [µs] | tick p50 / p99 base, fan-out [µs] | tick CPU p50 base / fan-out [µs] | per client [1/s] | age p50 / p99 [µs] |"
    echo "|---|---|---|---|---|---|---|---|---|---|---|"
    # shellcheck disable=SC2178
    for k in $(seq "$RUNS"); do
      unset -n b f; local -n b="BASE_$k" f="FAN_$k"
      echo "| $k | $([ $((k % 2)) = 1 ] && echo "base first" || echo "fan-out first") | ${b[srv_cpu]} / ${f[srv_cpu]} | ${ratio[$((k - 1))]} | $(calc "${b[mean]}" 0) / $(calc "${f[mean]}" 0) | $(calc "${b[p50]}" 0) / $(calc "${f[p50]}" 0) | $(calc "${b[p99]}" 0) / $(calc "${f[p99]}" 0) | $(calc "${b[tick_p50]}" 0) / $(calc "${b[tick_p99]}" 0), $(calc "${f[tick_p50]}" 0) / $(calc "${f[tick_p99]}" 0) | $(calc "${b[cpu_p50]}" 0) / $(calc "${f[cpu_p50]}" 0) | $(calc "${f[c_snapshots_per_s_min]}" 2)–$(calc "${f[c_snapshots_per_s_max]}" 2) | $(calc "${f[c_age_p50_us]}" 0) / $(calc "${f[c_age_p99_us]}" 0) |"
    done
  } | tee "$OUT/summary.md"
}

main "$@"
