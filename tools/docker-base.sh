#!/usr/bin/env bash
# A stand-in for docker/Dockerfile's base image (python:3.11-slim on Debian bookworm) built from
# Debian packages, for machines that reach Debian's package archive but no image registry.
#
# debootstrap makes a minimal Debian bookworm with Debian's python3.11 (+ venv), the tree is kept
# as a tarball under $MTRC_DOCKER_CACHE (default /var/cache/mtrc-docker) and imported as the
# local image $MTRC_BASE_IMAGE (default mtrc-base:bookworm-python3.11). An image or tarball that
# is already there is reused, so only the first run on a machine pays for debootstrap. The
# host's own CAs (/usr/local/share/ca-certificates) are trusted in the image as on the host.
# Build with it: docker compose build --build-arg BASE_IMAGE=mtrc-base:bookworm-python3.11
#
# Usage (as root): tools/docker-base.sh
set -euo pipefail

IMAGE=${MTRC_BASE_IMAGE:-mtrc-base:bookworm-python3.11}
CACHE=${MTRC_DOCKER_CACHE:-/var/cache/mtrc-docker}
MIRROR=${MTRC_DEBIAN_MIRROR:-http://deb.debian.org/debian}
SUITE=bookworm  # the Debian release of docker/Dockerfile's base image
TARBALL="$CACHE/debian-$SUITE-python3.11.tar"
PACKAGES=python3,python3-venv,ca-certificates,netbase,tzdata

say() { echo "docker-base: $*"; }

if docker image inspect "$IMAGE" >/dev/null 2>&1; then
    say "reusing $IMAGE (Debian $SUITE from Debian packages, built before)"
    exit 0
fi

if [[ ! -s "$TARBALL" ]]; then
    if [[ $(id -u) -ne 0 ]]; then
        echo "docker-base: debootstrap needs root" >&2
        exit 1
    fi
    if ! command -v debootstrap >/dev/null 2>&1; then
        say "apt-get install debootstrap"
        DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends debootstrap \
            >/dev/null || { apt-get update -q >/dev/null && DEBIAN_FRONTEND=noninteractive \
            apt-get install -y -q --no-install-recommends debootstrap >/dev/null; }
    fi
    mkdir -p "$CACHE"
    root=$(mktemp -d "$CACHE/rootfs.XXXXXX")
    trap 'rm -rf "$root"' EXIT
    say "debootstrap --variant=minbase $SUITE from $MIRROR with $PACKAGES (a few minutes)"
    debootstrap --variant=minbase --include="$PACKAGES" "$SUITE" "$root" "$MIRROR" \
        >"$CACHE/debootstrap.log" 2>&1 || {
        tail -5 "$CACHE/debootstrap.log" >&2
        echo "docker-base: debootstrap failed (log: $CACHE/debootstrap.log)" >&2
        exit 1
    }
    # The same package sources as the python image (updates and security beside the release).
    rm -f "$root/etc/apt/sources.list"
    cat >"$root/etc/apt/sources.list.d/debian.sources" <<EOF
Types: deb
URIs: http://deb.debian.org/debian
Suites: $SUITE $SUITE-updates
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg

Types: deb
URIs: http://deb.debian.org/debian-security
Suites: $SUITE-security
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
EOF
    # This machine's own certificate authorities (e.g. of a TLS-intercepting proxy) are trusted
    # inside too, as on the host, so that pip in the image build reaches PyPI.
    if compgen -G "/usr/local/share/ca-certificates/*.crt" >/dev/null; then
        cp /usr/local/share/ca-certificates/*.crt "$root/usr/local/share/ca-certificates/"
        chroot "$root" update-ca-certificates >/dev/null
        say "trusting this machine's CAs: $(cd /usr/local/share/ca-certificates && echo *.crt)"
    fi
    rm -rf "$root"/var/cache/apt/archives/*.deb "$root"/var/lib/apt/lists/* "$root"/tmp/*
    tar -C "$root" --numeric-owner -cf "$TARBALL.part" .
    mv "$TARBALL.part" "$TARBALL"
    say "kept the tree as $TARBALL ($(du -h "$TARBALL" | cut -f1))"
else
    say "reusing $TARBALL"
fi

say "docker import as $IMAGE"
docker import \
    --change 'ENV LANG=C.UTF-8' \
    --change 'ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' \
    --change 'CMD ["python3"]' \
    --message "Debian $SUITE (debootstrap) with Debian's python3.11: a stand-in for python:3.11-slim" \
    "$TARBALL" "$IMAGE" >/dev/null
say "built $IMAGE from Debian packages (no image registry used)"
