#!/usr/bin/env bash
# Registry-free images, for machines that reach no container registry (or no network):
#   1. a Debian base image from debootstrap + docker import (skipped when it exists);
#   2. a wheelhouse in deploy/wheels/, built with this machine's pip;
#   3. deploy/Dockerfile's two targets on that base: giveway:0.1.0 (runtime) and
#      giveway-sim:0.1.0 (sim). The build fetches nothing: the base already has every
#      Debian package the Dockerfile asks for, and pip installs from the wheelhouse.
# Usage (as root, with a running Docker engine):
#   bash deploy/offline-image.sh [--base-only] [--no-images] [--rebuild-base]
# Environment: GIVEWAY_BASE_IMAGE (default giveway-base:bookworm), GIVEWAY_DEBIAN_MIRROR
# (default http://deb.debian.org/debian), PYTHON (the interpreter whose pip builds the
# wheels; its version must be the base's, 3.11 for bookworm).
# Copy the wheelhouse and the base (docker save giveway-base:bookworm) to a computer
# without network, or the images themselves (docker save giveway:0.1.0).
set -euo pipefail

ROOT=$(cd "$(dirname "$0")/.." && pwd)
BASE_IMAGE=${GIVEWAY_BASE_IMAGE:-giveway-base:bookworm}
MIRROR=${GIVEWAY_DEBIAN_MIRROR:-http://deb.debian.org/debian}
SUITE=bookworm
PYTHON=${PYTHON:-python3}
WHEELS=$ROOT/deploy/wheels
RUNTIME_IMAGE=giveway:0.1.0
SIM_IMAGE=giveway-sim:0.1.0
images=1 base_only=0 rebuild_base=0
for arg in "$@"; do
    case "$arg" in
    --base-only) base_only=1 ;;
    --no-images) images=0 ;;
    --rebuild-base) rebuild_base=1 ;;
    -h | --help) sed -n '2,17p' "$0"; exit 0 ;;
    *) echo "offline-image.sh: unknown argument $arg" >&2; exit 2 ;;
    esac
done

say() { printf '[offline-image %s] %s\n' "$(date +%T)" "$*" >&2; }
need() { command -v "$1" >/dev/null 2>&1 || { echo "offline-image.sh: $1 is missing ($2)" >&2; exit 1; }; }
need docker "apt-get install docker.io"
docker info >/dev/null 2>&1 || { echo "offline-image.sh: no Docker engine answers (start dockerd)" >&2; exit 1; }

# The Debian packages the Dockerfile installs, read from it: python3 with venv, SUMO's libraries.
sim_packages=$(sed -n 's/^ARG SIM_PACKAGES="\(.*\)"$/\1/p' "$ROOT/deploy/Dockerfile")
[ -n "$sim_packages" ] || { echo "offline-image.sh: no SIM_PACKAGES in deploy/Dockerfile" >&2; exit 1; }

rootfs=""
cleanup() {
    if [ -n "$rootfs" ] && [ -d "$rootfs" ]; then
        for m in proc sys dev/pts dev; do
            mountpoint -q "$rootfs/$m" 2>/dev/null && umount -l "$rootfs/$m" || true
        done
        rm -rf --one-file-system "$rootfs"
    fi
}
trap cleanup EXIT

build_base() {
    [ "$(id -u)" -eq 0 ] || { echo "offline-image.sh: debootstrap needs root" >&2; exit 1; }
    need debootstrap "apt-get install debootstrap"
    local t0=$SECONDS
    rootfs=$(mktemp -d /tmp/giveway-rootfs.XXXXXX)
    say "debootstrap $SUITE (minbase) from $MIRROR"
    debootstrap --variant=minbase --include="python3,python3-venv,${sim_packages// /,}" \
        "$SUITE" "$rootfs" "$MIRROR" >"$rootfs.log" 2>&1 \
        || { tail -20 "$rootfs.log" >&2; rm -f "$rootfs.log"; exit 1; }
    rm -f "$rootfs.log"
    chroot "$rootfs" apt-get clean
    rm -rf "$rootfs"/var/lib/apt/lists/* "$rootfs"/usr/share/doc/* "$rootfs"/usr/share/man/* \
        "$rootfs"/usr/share/info/* "$rootfs"/var/log/*.log "$rootfs"/var/cache/debconf/*-old
    say "docker import $BASE_IMAGE"
    tar -C "$rootfs" --numeric-owner -c . | docker import \
        --change 'ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' \
        --change 'ENV LANG=C.UTF-8' \
        --change 'CMD ["/bin/bash"]' \
        - "$BASE_IMAGE" >/dev/null
    cleanup
    rootfs=""
    say "base $BASE_IMAGE: $(docker image inspect -f '{{.Size}}' "$BASE_IMAGE" | awk '{printf "%.0f MB", $1/1e6}') in $((SECONDS - t0)) s"
}

if [ "$rebuild_base" -eq 1 ] || ! docker image inspect "$BASE_IMAGE" >/dev/null 2>&1; then
    build_base
else
    say "base $BASE_IMAGE exists (--rebuild-base makes it again)"
fi
[ "$base_only" -eq 1 ] && exit 0

# Wheels for the base's Python: this machine's pip builds them, the build installs them.
base_py=$(docker run --rm --entrypoint python3 "$BASE_IMAGE" -c 'import sys; print("%d.%d" % sys.version_info[:2])')
host_py=$("$PYTHON" -c 'import sys; print("%d.%d" % sys.version_info[:2])')
if [ "$base_py" != "$host_py" ]; then
    echo "offline-image.sh: the base has Python $base_py, $PYTHON is $host_py: set PYTHON=python$base_py" >&2
    exit 1
fi
t0=$SECONDS
mkdir -p "$WHEELS"
say "wheelhouse deploy/wheels/ ($PYTHON -m pip wheel)"
(cd "$ROOT" && "$PYTHON" -m pip wheel -q --find-links "$WHEELS" -w "$WHEELS" '.[sim]' 'setuptools>=68' wheel) \
    2> >(grep -v "^WARNING: Location" >&2)
rm -f "$WHEELS"/giveway-*.whl
say "wheelhouse: $(ls "$WHEELS"/*.whl | wc -l) wheels, $(du -sm "$WHEELS" | cut -f1) MB in $((SECONDS - t0)) s"
[ "$images" -eq 1 ] || exit 0

for target in runtime sim; do
    tag=$RUNTIME_IMAGE
    [ "$target" = sim ] && tag=$SIM_IMAGE
    t0=$SECONDS
    say "docker build --target $target -t $tag"
    log=$(mktemp /tmp/giveway-build.XXXXXX)
    docker build -f "$ROOT/deploy/Dockerfile" --build-arg BASE="$BASE_IMAGE" \
        --target "$target" -t "$tag" "$ROOT" >"$log" 2>&1 \
        || { tail -40 "$log" >&2; rm -f "$log"; exit 1; }
    rm -f "$log"
    say "$tag: $(docker image inspect -f '{{.Size}}' "$tag" | awk '{printf "%.0f MB", $1/1e6}') in $((SECONDS - t0)) s"
done
