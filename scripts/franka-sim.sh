#!/usr/bin/env bash
# franka-sim (PyPI, Apache-2.0): a server of the Franka Control Interface, protocol version 10
# (the FR3), over MuJoCo, so that FrankaArm can be tested over the wire without a robot.
#
#   scripts/franka-sim.sh start    install it (once, into its own pinned venv), write the FR3
#                                  model, start the server on 127.0.0.1:1337 (its hand on 1338)
#                                  and wait until it answers
#   scripts/franka-sim.sh stop     stop the server this script started (SIGTERM, by its PID)
#   scripts/franka-sim.sh kill     kill it at once (SIGKILL): the robot's link dies mid-motion
#   scripts/franka-sim.sh status   say whether it runs; exit 0 if it does, 1 if not
#
# Everything lives in target/franka-sim/ (FRANKA_SIM_DIR), which is never committed: the venv,
# the model, the server's log (server.log) and its PID (server.pid). The server checks every
# command against the FR3's limits and aborts a motion that breaks them, as the robot does
# (--enforce-motion-limits). Its hand holds a virtual object 32 mm wide, the width of the
# wall's bricks, so that the wall's grasps succeed (FRANKA_SIM_OBJECT_WIDTH; FRANKA_SIM_HAND=0
# starts it without the hand). FRANKA_SIM_MAX_JOINT_ACCELERATION makes the robot stricter than
# the FR3 (see scripts/franka-sim-server.py). The server takes one client at a time.
set -euo pipefail

VERSION=1.1.7
root="$(cd "$(dirname "$0")/.." && pwd)"
dir="${FRANKA_SIM_DIR:-$root/target/franka-sim}"
venv="$dir/venv"
model="$dir/fr3.xml"
pidfile="$dir/server.pid"
log="$dir/server.log"
host=127.0.0.1

running() {
    [[ -f "$pidfile" ]] && kill -0 "$(cat "$pidfile")" 2>/dev/null
}

install() {
    if [[ -x "$venv/bin/run-franka-sim-server" ]] \
        && [[ "$("$venv/bin/python" -c 'import importlib.metadata as m; print(m.version("franka-sim"))' 2>/dev/null)" == "$VERSION" ]]; then
        return
    fi
    echo "franka-sim: installing franka-sim==$VERSION into $venv"
    rm -rf "$venv"
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check "franka-sim==$VERSION"
}

start() {
    if running; then
        echo "franka-sim: already running (PID $(cat "$pidfile"))"
        return
    fi
    mkdir -p "$dir"
    install
    "$venv/bin/python" "$root/scripts/franka-sim-mjcf.py" "$model" >/dev/null
    local args=(--enforce-motion-limits)
    if [[ "${FRANKA_SIM_HAND:-1}" == 0 ]]; then
        args+=(--no-gripper)
    else
        args+=(--gripper-object-width "${FRANKA_SIM_OBJECT_WIDTH:-0.032}")
    fi
    # Its own session, so that a Ctrl-C in this terminal or the end of the caller's process
    # group leaves it alone: only `stop` or `kill` ends it. A higher priority where allowed
    # (root), since the robot it stands for keeps its 1 kHz on time: a late simulator step is
    # seen as a jump in the commands and the motion is aborted.
    local nice=()
    [[ "$(id -u)" == 0 ]] && nice=(nice -n -10)
    FR3_MJCF="$model" PYTHONUNBUFFERED=1 setsid "${nice[@]}" "$venv/bin/python" "$root/scripts/franka-sim-server.py" \
        "${args[@]}" >"$log" 2>&1 </dev/null &
    echo $! >"$pidfile"
    if ! "$venv/bin/franka-sim-check" --host "$host" --timeout 30 >/dev/null 2>&1 || ! running; then
        echo "franka-sim: the server did not come up; its log ($log) ends:" >&2
        tail -n 20 "$log" >&2 || true
        stop_with TERM >/dev/null
        exit 1
    fi
    echo "franka-sim: running on $host:1337 (PID $(cat "$pidfile"), log $log)"
}

stop_with() {
    local signal=$1
    if ! running; then
        rm -f "$pidfile"
        echo "franka-sim: not running"
        return
    fi
    local pid
    pid="$(cat "$pidfile")"
    kill "-$signal" "$pid"
    for _ in $(seq 100); do
        kill -0 "$pid" 2>/dev/null || break
        sleep 0.1
    done
    if kill -0 "$pid" 2>/dev/null; then
        echo "franka-sim: PID $pid outlived SIGTERM by 10 s; killing it" >&2
        kill -KILL "$pid"
    fi
    rm -f "$pidfile"
    echo "franka-sim: stopped (PID $pid, SIG$signal)"
}

case "${1:-}" in
start) start ;;
stop) stop_with TERM ;;
kill) stop_with KILL ;;
status)
    if running; then
        echo "franka-sim: running (PID $(cat "$pidfile"))"
    else
        echo "franka-sim: not running"
        exit 1
    fi
    ;;
*)
    echo "usage: $0 start|stop|kill|status" >&2
    exit 2
    ;;
esac
