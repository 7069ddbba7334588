#!/bin/sh
# Installs the tools `dodger bench jitter` compares against and loads the
# machine with: cyclictest (rt-tests) and stress-ng. Debian and Ubuntu;
# run as root (or through sudo). `dodger bench` runs this script itself when
# a tool it needs is missing and it runs as root.
set -eu

if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null 2>&1; then
        exec sudo "$0" "$@"
    fi
    echo "install-bench-tools.sh: run as root (apt-get needs it)" >&2
    exit 1
fi

export DEBIAN_FRONTEND=noninteractive
apt-get update
apt-get install -y --no-install-recommends rt-tests stress-ng

command -v cyclictest >/dev/null
command -v stress-ng >/dev/null
echo "cyclictest: $(command -v cyclictest); stress-ng: $(command -v stress-ng)"
