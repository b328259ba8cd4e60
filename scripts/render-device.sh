#!/usr/bin/env bash
# Installs Mesa's lavapipe (a Vulkan driver on the CPU) new enough for SAPIEN, where the distribution has one:
# Debian 12 from bookworm-backports, Debian 13 and later from main. Idempotent; prints one line and exits 0
# where none can be had (the suite then runs without a render device: ray-cast clouds and images).
set -uo pipefail
MIN_MESA="24.3"
say() { echo "render device: $*"; }
mesa_version() { dpkg-query -W -f='${Version}' mesa-vulkan-drivers 2>/dev/null | sed 's/^[0-9]*://; s/[-+~].*//'; }
new_enough() { [ -n "$1" ] && [ "$(printf '%s\n%s\n' "$MIN_MESA" "$1" | sort -V | head -n1)" = "$MIN_MESA" ]; }

have=$(mesa_version)
if new_enough "$have"; then say "Mesa lavapipe $have (already installed)"; exit 0; fi
[ -r /etc/os-release ] && . /etc/os-release
if [ "${ID:-}" != "debian" ] || ! command -v apt-get >/dev/null; then
    say "none installed (not Debian: install a Vulkan driver, Mesa >= $MIN_MESA, for SAPIEN cameras)"; exit 0
fi
SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
release=()
case "${VERSION_CODENAME:-}" in
    bookworm)
        # the backports suite on the mirror the machine already uses
        list=/etc/apt/sources.list.d/aae-bookworm-backports.list
        if [ ! -e "$list" ]; then
            mirror=$(grep -hsE '^URIs:' /etc/apt/sources.list.d/*.sources | awk '{print $2}' | grep -v security | head -n1)
            [ -n "$mirror" ] || mirror=$(grep -hsE '^deb ' /etc/apt/sources.list | awk '{print $2}' | grep -v security | head -n1)
            if [ -z "$mirror" ]; then say "none installed (no Debian mirror found in the apt sources)"; exit 0; fi
            echo "deb $mirror bookworm-backports main" | $SUDO tee "$list" >/dev/null
        fi
        release=(-t bookworm-backports) ;;
    bullseye|buster|stretch|"")
        say "none installed (Debian ${VERSION_CODENAME:-?} has no Mesa >= $MIN_MESA)"; exit 0 ;;
esac
if ! $SUDO apt-get update -qq >/dev/null 2>&1 \
   || ! DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${release[@]}" mesa-vulkan-drivers libvulkan1 >/dev/null 2>&1; then
    say "none installed (apt could not install mesa-vulkan-drivers${release:+ from ${release[1]}})"; exit 0
fi
have=$(mesa_version)
if new_enough "$have"; then say "Mesa lavapipe $have installed"; else say "Mesa $have installed, older than $MIN_MESA: SAPIEN will not use it"; fi
