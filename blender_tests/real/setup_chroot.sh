#!/bin/sh
# A Debian 13 (trixie) chroot with its packaged Blender 4.3 (Python 3.13, numpy 2), Xvfb and
# ImageMagick, for the tests in a real Blender binary (README "Tests in Blender"). Idempotent:
# an existing, complete chroot is kept. Needs root and the Debian package mirror.
# Usage: setup_chroot.sh DIR
set -eu
DIR=${1:-/var/tmp/flakelab-trixie}
if [ -x "$DIR/usr/bin/blender" ] && [ -x "$DIR/usr/bin/Xvfb" ] && [ -d "$DIR/usr/lib/python3/dist-packages/numpy" ] && [ -e "$DIR/.flakelab-complete" ]; then
    exit 0
fi
command -v debootstrap >/dev/null 2>&1 || apt-get install -y --no-install-recommends debootstrap >/dev/null
if [ ! -x "$DIR/usr/bin/apt-get" ]; then
    rm -rf "$DIR"
    debootstrap --variant=minbase trixie "$DIR" http://deb.debian.org/debian >/dev/null
fi
chroot "$DIR" /bin/sh -c 'export DEBIAN_FRONTEND=noninteractive; apt-get update -qq && apt-get install -y -qq --no-install-recommends blender python3-numpy xvfb xauth imagemagick libgl1-mesa-dri >/dev/null'
touch "$DIR/.flakelab-complete"
