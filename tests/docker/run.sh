#!/usr/bin/env bash
# make test-docker: the container test (tests/docker/container_check.py) on a real docker
# engine. Starts one when none answers (Debian's docker.io, as root; stopped again at the end),
# picks the base image: MTRC_BASE_IMAGE if set; else the Dockerfile's pinned python image when
# it is here or a registry gives it; else a stand-in built from Debian packages
# (tools/docker-base.sh, cached under /var/cache/mtrc-docker). The image build is cached by the
# engine between runs (base, apt and pip layers); the times of each step are printed.
set -euo pipefail
cd "$(dirname "$0")/../.."

start=$SECONDS
bash tools/docker-engine.sh start
trap 'bash tools/docker-engine.sh stop' EXIT
echo "test-docker: engine ready in $((SECONDS - start)) s"

pinned=$(sed -n 's/^ARG BASE_IMAGE=//p' docker/Dockerfile)
base=${MTRC_BASE_IMAGE:-}
start=$SECONDS
if [[ -n "$base" ]]; then
    echo "test-docker: base image $base (MTRC_BASE_IMAGE)"
elif docker image inspect "$pinned" >/dev/null 2>&1; then
    base=$pinned
    echo "test-docker: base image $pinned (pinned, already here)"
elif pulled=$(timeout 120 docker pull -q "$pinned" 2>&1); then
    base=$pinned
    echo "test-docker: base image $pinned (pinned, pulled)"
else
    echo "test-docker: no image registry reachable (docker pull $pinned: ${pulled##*$'\n'})"
    echo "test-docker: the base image is built from Debian packages instead (tools/docker-base.sh)"
    base=mtrc-base:bookworm-python3.11
    MTRC_BASE_IMAGE=$base bash tools/docker-base.sh
fi
echo "test-docker: base ready in $((SECONDS - start)) s"

export MTRC_BASE_IMAGE=$base
compose=(docker compose)
docker compose version >/dev/null 2>&1 || compose=(docker-compose)
start=$SECONDS
"${compose[@]}" -f docker/compose.yaml -p mtrc-test build
echo "test-docker: image built with docker/compose.yaml in $((SECONDS - start)) s"
start=$SECONDS
.venv/bin/python -m pytest tests/docker/container_check.py -v -p no:cacheprovider
echo "test-docker: container tests took $((SECONDS - start)) s"
