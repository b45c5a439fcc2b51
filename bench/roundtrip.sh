#!/usr/bin/env bash
# Reference-to-state round trip on loopback (issue 3), against a bare UDP ping-pong
# measured in the same command as the floor. Figures in docs/performance.md.
#
#   bench/roundtrip.sh            build if needed, then: the floor, 4 robots, 100 robots
#
# For each fleet size N: testbed-server on free ports runs a generated scenario (N agents
# P1..PN, all following a circle reference; control 100 Hz, log 50 Hz, stream 50 Hz)
# with --run, one `testbed-robot --fleet N --name-prefix P` plays it, and after the
# experiment has run a while the script reads GET /api/robots twice, WINDOW_S seconds
# apart, together with both processes' CPU time from /proc/PID/stat. Then it SIGTERMs
# the server and the daemons and checks that nothing it started is left.
#
# Needs only what the build installs, bash and coreutils: HTTP goes through bash's
# /dev/tcp and the JSON through bench-roundtrip-summary (nlohmann), so neither curl nor
# python3 is needed. Network traffic stays on 127.0.0.1. Ends by itself in about a
# minute; logs and the generated scenarios are in build/roundtrip/.
# Environment: ROUNDTRIP_WINDOW_S (15), ROUNDTRIP_SETTLE_S (3), ROUNDTRIP_FLEETS ("4 100"),
# ROUNDTRIP_BUILD=0 (skip the build and run the binaries in build/bin as they are).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BIN="$ROOT/build/bin"
OUT="$ROOT/build/roundtrip"
WINDOW_S="${ROUNDTRIP_WINDOW_S:-15}"
SETTLE_S="${ROUNDTRIP_SETTLE_S:-3}"
read -ra FLEETS <<<"${ROUNDTRIP_FLEETS:-4 100}"
DEADLINE_S=150  # hard bound on the run after the build [s]
CONTROL_RATE=100 LOG_RATE=50 STREAM_RATE=50  # [Hz]; the report rate is max(log_rate, 50) = 50 Hz

BENCH_NAME=roundtrip
# shellcheck source=lib.sh
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
check_deadline() { [ "$SECONDS" -lt "$DEADLINE_S" ] || die "still running after ${DEADLINE_S} s: giving up"; }

# ---------------------------------------------------------------- processes

FLOOR_P50=""

# Datagrams the kernel dropped on PID's UDP sockets because their receive buffer was full
# (the `drops` column of /proc/net/udp, matched by socket inode).
udp_drops() {
  local inodes
  inodes="$(for fd in /proc/"$1"/fd/*; do readlink "$fd" 2>/dev/null; done | sed -n 's/^socket:\[\([0-9]*\)\]$/\1/p' | tr '\n' ' ')"
  awk -v want=" $inodes" 'NR > 1 && index(want, " " $10 " ") { d += $NF } END { print d + 0 }' /proc/net/udp
}

# ---------------------------------------------------------------- HTTP and JSON

# Snapshot of the fleet from GET /api/robots into the associative array named $2; the
# response is kept in file $3 if given.
snapshot() {
  local port="$1" keep="${3:-/dev/null}" k v
  local -n into="$2"
  into=()
  while IFS='=' read -r k v; do into["$k"]="$v"; done < <(http GET "$port" /api/robots | tee "$keep" | "$BIN/bench-roundtrip-summary" --prefix P --period-us $((1000000 / CONTROL_RATE)) ${FLOOR_P50:+--floor-us "$FLOOR_P50"})
  [ "${#into[@]}" -gt 0 ] || die "GET /api/robots on port $port gave nothing readable"
}

# ---------------------------------------------------------------- the scenario

# N agents P1..PN on a grid, all following the circle reference itself (pure tracking, no
# compensation).
write_scenario() { grid_scenario "roundtrip-$1" "$1" P 120 '"ly_comp": "none"'; }

# ---------------------------------------------------------------- one fleet

# Runs N robots; leaves the results in the associative array FLEET_N (by name).
run_fleet() {
  local n="$1" dir="$OUT/fleet-$1" t_a t_b srv_a srv_b rob_a rob_b
  mkdir -p "$dir"
  write_scenario "$n" >"$dir/scenario.json"
  # In its own folder: the server records experiments (testbed.db) in its working directory.
  local db=()
  "$BIN/testbed-server" --help | grep -q -- '--db' && db=(--db "$dir/testbed.db")
  start_server "$dir" --run "$dir/scenario.json" "${db[@]}"
  start_fleet "$n" P "$dir"
  say "$n robots: server $SERVER_PID (UDP $UDP_PORT, HTTP $HTTP_PORT), daemons $ROBOTS_PID; waiting for all to run"

  local -A a=() b=()
  for _ in $(seq 150); do  # the experiment starts once all N daemons are assigned
    check_deadline
    alive "$ROBOTS_PID" || { cat "$dir/robots.log" >&2; die "testbed-robot exited"; }
    snapshot "$HTTP_PORT" a
    [ "${a[running]}" = "$n" ] && break
    sleep 0.2
  done
  [ "${a[running]}" = "$n" ] || die "$n robots: only ${a[running]} running after 30 s (see $dir/server.log)"
  pause_s "$SETTLE_S"
  snapshot "$HTTP_PORT" a "$dir/robots-start.http"; t_a="$(now_s)"; srv_a="$(cpu_ticks "$SERVER_PID")"; rob_a="$(cpu_ticks "$ROBOTS_PID")"
  say "$n robots running; measuring for ${WINDOW_S} s"
  pause_s "$WINDOW_S"
  snapshot "$HTTP_PORT" b "$dir/robots-end.http"; t_b="$(now_s)"; srv_b="$(cpu_ticks "$SERVER_PID")"; rob_b="$(cpu_ticks "$ROBOTS_PID")"
  local srv_drops rob_drops
  srv_drops="$(udp_drops "$SERVER_PID")" rob_drops="$(udp_drops "$ROBOTS_PID")"
  check_deadline
  { [ "${b[running]}" = "$n" ] && [ "${b[connected]}" = "$n" ]; } ||
    say "warning: at the end of the window only ${b[running]} of $n robots were running, ${b[connected]} connected"

  stop_all
  local left; left="$(leftovers)"
  [ -z "$left" ] || die "left running after SIGTERM: $left"
  say "$n robots: stopped (exit codes server/daemons: $STOP_RCS); nothing left running"

  local dt; dt="$(calc "$t_b - $t_a" 3)"
  declare -gA "FLEET_$n"
  local -n r="FLEET_$n"
  r=([p50]="${b[p50_median_us]}" [p50_min]="${b[p50_min_us]}" [p50_max]="${b[p50_max_us]}"
     [p99]="${b[p99_median_us]}" [p99_max]="${b[p99_max_us]}" [samples]="${b[samples]}"
     [srv_cpu]="$(calc "100 * ($srv_b - $srv_a) / $CLK_TCK / $dt")"
     [rob_cpu]="$(calc "100 * ($rob_b - $rob_a) / $CLK_TCK / $dt")"
     [rate]="$(calc "(${b[samples]} - ${a[samples]}) / $n / $dt")"
     [states]="$(calc "(${b[states]} - ${a[states]}) / $n / $dt")"
     [gaps]="$(calc "${b[sequence_gaps]} - ${a[sequence_gaps]}" 0)"
     [late]="$(calc "${b[late_datagrams]} - ${a[late_datagrams]}" 0)" [loss]="${b[loss_percent_max]}"
     [overruns]="$(calc "${b[overruns]} - ${a[overruns]}" 0)"
     [ticks]="$(calc "(${b[ticks]} - ${a[ticks]}) / $n / $dt")"
     [sched]="${b[schedule]}"
     [exec]="${b[exec_time_max_us]}" [rtt]="${b[rtt_median_us]}" [drops]="$srv_drops / $rob_drops")
}

# ---------------------------------------------------------------- main

json_field() { sed -E "s/.*\"$2\":([-0-9.e]+).*/\1/" <<<"$1"; }

main() {
  if [ "${1:-}" = -h ] || [ "${1:-}" = --help ]; then print_help; return; fi
  [ $# -eq 0 ] || die "unknown argument '$1' (the knobs are environment variables: see --help)"
  if [ "${ROUNDTRIP_BUILD:-1}" = 0 ]; then
    say "ROUNDTRIP_BUILD=0: not building; using the binaries in $BIN as they are"
  else
    say "building (./testbed build)"
    "$ROOT/testbed" build >&2 || die "the build failed (ROUNDTRIP_BUILD=0 runs the binaries already built)"
  fi
  SECONDS=0  # the deadline counts from here
  for b in testbed-server testbed-robot bench-udp-pingpong bench-roundtrip-summary; do
    [ -x "$BIN/$b" ] || die "$BIN/$b was not built (bench/ needs libbenchmark-dev: ./testbed build installs it)"
  done
  rm -rf "$OUT"; mkdir -p "$OUT"

  say "floor: UDP ping-pong on 127.0.0.1, 148-byte datagrams"
  local floor busy
  floor="$(timeout 60 "$BIN/bench-udp-pingpong")" || die "bench-udp-pingpong failed"
  busy="$(timeout 60 "$BIN/bench-udp-pingpong" --busy-poll)" || die "bench-udp-pingpong --busy-poll failed"
  printf '%s\n%s\n' "$floor" "$busy" >"$OUT/pingpong.jsonl"
  local f50 f99 b50 b99
  f50="$(json_field "$floor" p50_us)" f99="$(json_field "$floor" p99_us)"
  b50="$(json_field "$busy" p50_us)" b99="$(json_field "$busy" p99_us)"
  FLOOR_P50="$f50"

  for n in "${FLEETS[@]}"; do run_fleet "$n"; done

  {
    echo "Machine: $(nproc) cores, $(sed -n 's/^model name\s*: //p' /proc/cpuinfo | head -1), Linux $(uname -r)"
    echo
    echo "| run | p50 [µs] | p99 [µs] | p50 / floor | p99 / floor | samples | server CPU | daemon CPU |"
    echo "|---|---|---|---|---|---|---|---|"
    echo "| UDP ping-pong, blocking recv (floor) | $f50 | $f99 | 1 | 1 | $(json_field "$floor" round_trips) | — | — |"
    echo "| UDP ping-pong, busy-poll | $b50 | $b99 | $(calc "$b50 / $f50" 2) | $(calc "$b99 / $f99" 2) | $(json_field "$busy" round_trips) | — | — |"
    local -n r
    for n in "${FLEETS[@]}"; do
      unset -n r; local -n r="FLEET_$n"
      echo "| $n robots, ${CONTROL_RATE} Hz | $(calc "${r[p50]}" 0) | $(calc "${r[p99]}" 0) (max $(calc "${r[p99_max]}" 0)) | $(calc "${r[p50]} / $f50" 0) | $(calc "${r[p99]} / $f99" 0) | ${r[samples]} | ${r[srv_cpu]} % | ${r[rob_cpu]} % |"
    done
    echo
    echo "Fleet p50: the median over robots of each robot's p50; p99: the median of the robots' p99 (max in"
    echo "brackets); samples: the server's count over the whole run. CPU: % of one core over the ${WINDOW_S} s"
    echo "window (utime + stime from /proc/PID/stat). Busy-poll spins both threads: on 2 cores its p99 is"
    echo "whatever else runs, so the floor is the blocking variant (the testbed's IO blocks too)."
    echo "Overruns, sequence gaps and late (reordered) datagrams from the daemons: in the window; loss (the"
    echo "server's count, reordering excluded) and UDP receive-buffer drops (/proc/net/udp): over the whole run."
    echo
    echo "Each robot's p50 split into whole control periods T = $((1000000 / CONTROL_RATE)) µs of schedule and the rest;"
    echo "robots grouped by their number of periods (median p50 and rest of each group, in µs):"
    echo
    echo "| run | groups: robots, p50, rest | p50 min–max over robots [µs] |"
    echo "|---|---|---|"
    for n in "${FLEETS[@]}"; do
      unset -n r; local -n r="FLEET_$n"
      echo "| $n robots | ${r[sched]} | $(calc "${r[p50_min]}" 0)–$(calc "${r[p50_max]}" 0) |"
    done
    echo
    echo "| run | round trips /robot/s | STATEs /robot/s | ticks /robot/s | overruns | seq gaps / late | loss, worst robot [%] | UDP rx drops, server / daemons | max tick exec [µs] | daemon PING RTT, median [µs] |"
    echo "|---|---|---|---|---|---|---|---|---|---|"
    for n in "${FLEETS[@]}"; do
      unset -n r; local -n r="FLEET_$n"
      echo "| $n robots | ${r[rate]} | ${r[states]} | ${r[ticks]} | ${r[overruns]} | ${r[gaps]} / ${r[late]} | $(calc "${r[loss]}" 2) | ${r[drops]} | $(calc "${r[exec]}" 1) | $(calc "${r[rtt]}" 0) |"
    done
  } | tee "$OUT/summary.md"
}

main "$@"
