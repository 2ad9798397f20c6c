#!/bin/sh
# Steps of deploy/Dockerfile (run inside the image build, as root):
#   python           python3 with venv, from apt when the base lacks them
#   apt PKG...       the Debian packages the base lacks (none missing: nothing is fetched)
#   venv             /opt/venv with pip, setuptools and wheel
#   deps [EXTRA]     the project's dependencies (or those of EXTRA) from /tmp/pyproject.toml
# Python packages come from /tmp/wheels without an index when it holds wheels.
set -eu
WHEELS=/tmp/wheels

apt_missing() {
    missing=""
    for pkg in "$@"; do
        dpkg-query -W -f='${Status}\n' "$pkg" 2>/dev/null | grep -q '^install ok installed$' \
            || missing="$missing $pkg"
    done
    if [ -n "$missing" ]; then
        apt-get update
        # shellcheck disable=SC2086
        DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends $missing
        rm -rf /var/lib/apt/lists/*
    fi
}

pip_install() {
    if ls "$WHEELS"/*.whl >/dev/null 2>&1; then
        /opt/venv/bin/pip install --no-index --find-links "$WHEELS" "$@"
    else
        /opt/venv/bin/pip install "$@"
    fi
}

step=$1
shift
case "$step" in
python)
    if ! command -v python3 >/dev/null 2>&1; then
        apt_missing python3 python3-venv
    elif ! python3 -c 'import ensurepip, venv' 2>/dev/null; then
        apt_missing python3-venv
    fi
    ;;
apt)
    apt_missing "$@"
    ;;
venv)
    python3 -m venv /opt/venv
    pip_install 'setuptools>=68' wheel
    ;;
deps)
    /opt/venv/bin/python - "${1:-}" >/tmp/requirements.txt <<'PY'
import sys
import tomllib

project = tomllib.load(open("/tmp/pyproject.toml", "rb"))["project"]
extra = sys.argv[1]
reqs = project["optional-dependencies"][extra] if extra else project["dependencies"]
print("\n".join(r for r in reqs if not r.startswith(project["name"] + "[")))
PY
    pip_install -r /tmp/requirements.txt
    rm /tmp/requirements.txt
    ;;
*)
    echo "image-install.sh: unknown step $step" >&2
    exit 2
    ;;
esac
