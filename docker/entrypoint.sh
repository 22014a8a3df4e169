#!/bin/sh
# The container's entrypoint: before the command (`mtrc serve ...`) runs,
# - the session-log directory ($MTRC_LOGS, default /app/logs: the volume) must be a directory
#   this user can write, else one line says so and the container exits 2 (a root-owned bind
#   mount would otherwise serve and silently record nothing);
# - the pairing token is kept in $MTRC_TOKEN_FILE (default $MTRC_LOGS/pairing-token, in the
#   volume), made on the first start, so the tablet's address stays valid across restarts.
#   MTRC_SERVER__TOKEN set: that token is used and no file is read or written.
#   MTRC_TOKEN_FILE set to empty: a fresh token on every start.
set -eu

logs=${MTRC_LOGS:-/app/logs}
fail() {
    echo "mtrc-entrypoint: $*" >&2
    exit 2
}

probe="$logs/.write-probe-$$"
if [ ! -d "$logs" ]; then
    fail "$logs is not a directory: session logs cannot be recorded"
fi
if ! (: >"$probe") 2>/dev/null; then
    fail "$logs is not writable by $(id -un) (uid $(id -u)): session logs cannot be recorded;" \
        "make it writable for uid $(id -u) (chown $(id -u) DIR on the host) or use the named volume"
fi
rm -f "$probe"

token_file=${MTRC_TOKEN_FILE-$logs/pairing-token}
if [ -z "${MTRC_SERVER__TOKEN:-}" ] && [ -n "$token_file" ]; then
    if [ ! -s "$token_file" ]; then
        (umask 077 && python3 -c "import secrets; print(secrets.token_urlsafe(12))" >"$token_file")
    fi
    MTRC_SERVER__TOKEN=$(cat "$token_file")
    export MTRC_SERVER__TOKEN
fi

exec "$@"
