#!/usr/bin/env bash
# A docker engine and compose for `make test-docker`: when no engine answers, Debian's docker.io
# (and docker-compose, when the docker CLI has no `compose`) is installed and dockerd started
# here, as root; `stop` then stops only the dockerd that `start` started.
#
# Usage: tools/docker-engine.sh start|stop     (start: exit 0 once `docker info` answers)
set -euo pipefail

STATE=${MTRC_DOCKER_STATE:-/var/run/mtrc-dockerd.pid}
LOG=${MTRC_DOCKERD_LOG:-/var/log/mtrc-dockerd.log}

say() { echo "docker-engine: $*"; }

need_root() {
    if [[ $(id -u) -ne 0 ]]; then
        echo "docker-engine: $1 needs root (run as root, or start a docker engine first)" >&2
        exit 1
    fi
}

apt_install() {
    need_root "installing $*"
    say "apt-get install $*"
    export DEBIAN_FRONTEND=noninteractive
    if ! apt-get install -y -q --no-install-recommends "$@" >/dev/null 2>&1; then
        apt-get update -q >/dev/null
        apt-get install -y -q --no-install-recommends "$@" >/dev/null
    fi
}

start() {
    if ! command -v dockerd >/dev/null 2>&1 && ! docker info >/dev/null 2>&1; then
        apt_install docker.io
    fi
    if ! docker compose version >/dev/null 2>&1 && ! command -v docker-compose >/dev/null; then
        apt_install docker-compose
    fi
    if docker info >/dev/null 2>&1; then
        say "using the running docker engine ($(docker info -f '{{.ServerVersion}}'))"
        return 0
    fi
    need_root "starting dockerd"
    dockerd >"$LOG" 2>&1 &
    echo $! >"$STATE"
    for _ in $(seq 1 120); do
        if docker info >/dev/null 2>&1; then
            say "started dockerd $(docker info -f '{{.ServerVersion}}') (pid $(cat "$STATE"), log $LOG)"
            return 0
        fi
        if ! kill -0 "$(cat "$STATE")" 2>/dev/null; then
            tail -5 "$LOG" >&2
            echo "docker-engine: dockerd exited (log: $LOG)" >&2
            exit 1
        fi
        sleep 1
    done
    echo "docker-engine: dockerd did not answer within 120 s (log: $LOG)" >&2
    exit 1
}

stop() {
    [[ -s "$STATE" ]] || return 0
    pid=$(cat "$STATE")
    rm -f "$STATE"
    kill -TERM "$pid" 2>/dev/null || return 0
    for _ in $(seq 1 30); do
        kill -0 "$pid" 2>/dev/null || { say "stopped dockerd (pid $pid)"; return 0; }
        sleep 1
    done
    say "dockerd (pid $pid) still running after 30 s"
}

case "${1:-}" in
    start) start ;;
    stop) stop ;;
    *) echo "usage: $0 start|stop" >&2; exit 2 ;;
esac
