# shellcheck shell=bash
# What bench/roundtrip.sh and bench/fanout.sh share: sourced by them, not run. They set,
# before sourcing it (under `set -euo pipefail`):
#   BENCH_NAME      the prefix of say/die ("roundtrip" -> "[roundtrip] ...")
#   BIN             the directory of testbed-server and testbed-robot (read when called)
# and optionally:
#   LEFTOVER_GLOBS  the names (globs) of the children leftovers reports ("testbed-*")
#   CLIENT_NAME     what stop_all calls CLIENT_PID in its messages ("client")
# Sourcing it installs the EXIT/INT/TERM traps (cleanup: stop everything, remove $TMP).

# ---------------------------------------------------------------- messages

say() { printf '\033[1m[%s]\033[0m %s\n' "$BENCH_NAME" "$*" >&2; }
die() { printf '[%s] error: %s\n' "$BENCH_NAME" "$*" >&2; exit 1; }

# --help: the script's header comment, from its second line to the first line that is
# not a comment.
print_help() { awk 'NR > 1 && !/^#/ { exit } NR > 1 { sub(/^# ?/, ""); print }' "$0"; }

# ---------------------------------------------------------------- processes

# What stop_all and cleanup stop. TMP: a scratch directory of the script's, if any.
SERVER_PID="" ROBOTS_PID="" CLIENT_PID="" SLEEP_PID="" TMP=""
UDP_PORT="" HTTP_PORT=""
[ -n "${CLIENT_NAME:-}" ] || CLIENT_NAME=client
declare -p LEFTOVER_GLOBS >/dev/null 2>&1 || LEFTOVER_GLOBS=('testbed-*')
# shellcheck disable=SC2034  # for the scripts' CPU figures
CLK_TCK="$(getconf CLK_TCK)"

# True while PID runs (a zombie, exited but not yet waited for, does not count).
alive() {
  local s
  s="$(cat "/proc/$1/stat" 2>/dev/null)" || return 1
  s="${s##*) }"
  [ "${s%% *}" != Z ]
}

# SIGTERM, up to 5 s to exit, then SIGKILL; the exit status in STOP_RC. Not in a
# subshell: only this shell can wait for its children.
stop_pid() {
  local pid="$1" name="$2"
  STOP_RC=0
  [ -n "$pid" ] || return 0
  if alive "$pid"; then
    kill -TERM "$pid" 2>/dev/null || true
    for _ in $(seq 50); do alive "$pid" || break; sleep 0.1; done
    if alive "$pid"; then
      say "$name ($pid) did not exit 5 s after SIGTERM: SIGKILL"
      kill -KILL "$pid" 2>/dev/null || true
    fi
  fi
  wait "$pid" 2>/dev/null || STOP_RC=$?
}

# Processes of ours still there: children of this shell whose name matches one of
# LEFTOVER_GLOBS, as "name(pid) ...".
leftovers() {
  local f s comm ppid g
  for f in /proc/[0-9]*/stat; do
    s="$(cat "$f" 2>/dev/null)" || continue
    comm="${s#*(}" comm="${comm%)*}"
    s="${s##*) }"; read -r _ ppid _ <<<"$s"
    [ "$ppid" = "$$" ] || continue
    for g in "${LEFTOVER_GLOBS[@]}"; do
      # shellcheck disable=SC2053  # $g is a glob
      if [[ "$comm" == $g ]]; then
        ! alive "${f//[^0-9]/}" || printf '%s(%s) ' "$comm" "${f//[^0-9]/}"
        break
      fi
    done
  done
  return 0
}

# The client first (if any), then the server (it commands the robots to stop and waits,
# at most 1 s, for their ACKs), then the daemons. Exit statuses in STOP_RCS
# ("server/daemons").
stop_all() {
  local srv
  stop_pid "$CLIENT_PID" "$CLIENT_NAME"
  stop_pid "$SERVER_PID" testbed-server; srv=$STOP_RC
  stop_pid "$ROBOTS_PID" testbed-robot
  # shellcheck disable=SC2034  # read by the scripts
  STOP_RCS="$srv/$STOP_RC"
  CLIENT_PID="" SERVER_PID="" ROBOTS_PID=""
}

cleanup() {
  trap - EXIT INT TERM
  [ -z "$SLEEP_PID" ] || kill "$SLEEP_PID" 2>/dev/null || true
  stop_all
  local left p; left="$(leftovers)"
  [ -z "$left" ] || { say "still running: $left(SIGKILL)"; for p in ${left//[^0-9 ]/}; do kill -KILL "$p" 2>/dev/null || true; done; }
  [ -z "$TMP" ] || rm -rf "$TMP"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# CPU time (user + system) of PID and all its threads [clock ticks]; with a second
# argument TID, of that one thread.
cpu_ticks() {
  local s f
  s="$(cat "/proc/$1${2:+/task/$2}/stat")"
  s="${s##*) }"
  read -ra f <<<"$s"
  echo $((f[11] + f[12]))  # fields 14 (utime) and 15 (stime) of proc(5)
}

now_s() { echo "${EPOCHREALTIME/,/.}"; }

# sleep that a signal interrupts at once (a foreground sleep would hold the trap back).
pause_s() {
  sleep "$1" & SLEEP_PID=$!
  wait "$SLEEP_PID" || true
  SLEEP_PID=""
}

# ---------------------------------------------------------------- numbers

# calc EXPR [DIGITS]: EXPR evaluated by awk, printed with DIGITS decimals (1).
calc() { awk "BEGIN { printf \"%.${2:-1}f\", $1 }"; }

# The median of the arguments (the middle one for an odd count).
median() {
  printf '%s\n' "$@" | sort -g | awk '{ v[NR] = $1 } END { if (NR % 2) print v[(NR + 1) / 2]; else print (v[NR / 2] + v[NR / 2 + 1]) / 2 }'
}
minimum() { printf '%s\n' "$@" | sort -g | head -1; }
maximum() { printf '%s\n' "$@" | sort -g | tail -1; }

# ---------------------------------------------------------------- HTTP

# METHOD http://127.0.0.1:PORT/PATH [BODY_FILE] through bash's /dev/tcp (HTTP/1.0: the
# server closes); prints the whole response. With TESTBED_TOKEN set (start_server reads
# the server's), it sends it as `Authorization: Bearer`: through the environment of the
# inner shell, not its command line, which other users can read in /proc.
http() {
  # shellcheck disable=SC2016  # the inner shell expands them
  TESTBED_TOKEN="${TESTBED_TOKEN:-}" timeout 5 bash -c '
    exec 3<>"/dev/tcp/127.0.0.1/$1" || exit 1
    len=0; [ -z "$3" ] || len=$(wc -c <"$3")
    {
      printf "%s %s HTTP/1.0\r\nHost: 127.0.0.1\r\n" "$0" "$2"
      [ -z "$TESTBED_TOKEN" ] || printf "Authorization: Bearer %s\r\n" "$TESTBED_TOKEN"
      printf "Content-Type: application/json\r\nContent-Length: %s\r\n\r\n" "$len"
      [ -z "$3" ] || cat "$3"
    } >&3
    cat <&3' "$1" "$2" "$3" "${4:-}"
}
status_of() { sed -n '1s/^HTTP\/[0-9.]* \([0-9]*\).*/\1/p' <<<"$1"; }
body_of() { sed '1,/^\r$/d' <<<"$1"; }

# ---------------------------------------------------------------- server and daemons

# start_server DIR ARGS...: testbed-server --udp-port 0 --http-port 0 ARGS... in working
# directory DIR, stdout and stderr into server.out and server.log of SERVER_LOG_DIR
# (default DIR). Waits (5 s at most) for its start-up line
#   testbed-server: UDP 127.0.0.1:PORT, HTTP http://127.0.0.1:PORT/
# and sets SERVER_PID, UDP_PORT and HTTP_PORT. If the directory of its database (that of
# --db FILE, else DIR) holds a testbed.token, its content goes into TESTBED_TOKEN.
start_server() {
  local dir="$1" logs="${SERVER_LOG_DIR:-$1}" line="" db="" a prev=""
  shift
  (cd "$dir" && exec "$BIN/testbed-server" --udp-port 0 --http-port 0 "$@" \
      >"$logs/server.out" 2>"$logs/server.log") &
  SERVER_PID=$!
  for _ in $(seq 100); do
    line="$(grep -m1 '^testbed-server: UDP' "$logs/server.out" 2>/dev/null || true)"
    [ -n "$line" ] && break
    alive "$SERVER_PID" || { cat "$logs/server.log" >&2; die "testbed-server did not start"; }
    sleep 0.05
  done
  [ -n "$line" ] || die "testbed-server printed no ports in 5 s"
  UDP_PORT="$(sed -nE 's/.*UDP [0-9.]+:([0-9]+),.*/\1/p' <<<"$line")"
  HTTP_PORT="$(sed -nE 's#.*HTTP http://[0-9.]+:([0-9]+)/.*#\1#p' <<<"$line")"
  { [ -n "$UDP_PORT" ] && [ -n "$HTTP_PORT" ]; } || die "no ports in the start-up line '$line'"

  for a in "$@"; do
    [ "$prev" != --db ] || db="$a"
    prev="$a"
  done
  if [ -z "$db" ]; then db="$dir"
  else
    [[ "$db" == /* ]] || db="$dir/$db"
    db="$(dirname "$db")"
  fi
  if [ -f "$db/testbed.token" ]; then
    TESTBED_TOKEN="$(tr -d ' \t\r\n' <"$db/testbed.token")"
  fi
  return 0
}

# start_fleet N PREFIX DIR: `testbed-robot --fleet N --name-prefix PREFIX --quiet` on the
# server's UDP_PORT, stdout and stderr into DIR/robots.out and DIR/robots.log; sets
# ROBOTS_PID.
start_fleet() {
  "$BIN/testbed-robot" --fleet "$1" --name-prefix "$2" --server "127.0.0.1:$UDP_PORT" --quiet \
      >"$3/robots.out" 2>"$3/robots.log" &
  ROBOTS_PID=$!
}

# ---------------------------------------------------------------- scenarios

# grid_scenario NAME N PREFIX DURATION [AGENT_EXTRA]: a scenario of N agents PREFIX1..PREFIXN
# on a 10-column grid 0.3 m apart around the circle's start, heading 0, all following the
# circle reference itself; CONTROL_RATE, LOG_RATE and STREAM_RATE [Hz] from the caller.
# AGENT_EXTRA (JSON members, e.g. '"ly_comp": "none"') is added to every agent.
grid_scenario() {
  awk -v name="$1" -v n="$2" -v p="$3" -v d="$4" -v extra="${5:+, $5}" \
      -v c="$CONTROL_RATE" -v l="$LOG_RATE" -v s="$STREAM_RATE" 'BEGIN {
    printf "{\n  \"name\": \"%s\",\n  \"duration\": %d.0,\n", name, d
    printf "  \"control_rate\": %d,\n  \"log_rate\": %d,\n  \"stream_rate\": %d,\n", c, l, s
    printf "  \"gains\": {\"Ke\": 1.5, \"Kz\": 10.0, \"L\": 0.05},\n"
    printf "  \"reference\": {\"type\": \"circle\", \"speed\": 0.5, \"turn_rate\": 0.1, \"start\": [0, 0, 0]},\n"
    printf "  \"agents\": [\n"
    for (i = 1; i <= n; ++i) {
      x = -1.5 + 0.3 * ((i - 1) % 10); y = -1.5 + 0.3 * int((i - 1) / 10)
      printf "    {\"id\": \"%s%d\", \"robot\": \"agent%d\", \"leader\": \"reference\", \"start\": [%.2f, %.2f, 0]%s}%s\n",
             p, i, 1 + (i - 1) % 2, x, y, extra, (i < n ? "," : "")
    }
    printf "  ]\n}\n"
  }'
}
