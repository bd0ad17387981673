#!/usr/bin/env bash
# Installs the system packages EgoAERO needs on Debian 12 (bookworm) or 13 (trixie), as root.
# SAPIEN's Vulkan renderer needs a device with descriptorBindingPartiallyBound; Debian 12's own lavapipe
# (Mesa 22) lacks it, so on bookworm the Mesa 25 lavapipe comes from bookworm-backports (see shared FACTS).
# Skipped when an NVIDIA GPU driver is present: its own Vulkan ICD serves SAPIEN.
set -euo pipefail

export DEBIAN_FRONTEND=noninteractive
# Python's venv module is a separate Debian package (python3-venv); `make setup` needs it.
if ! python3 -c "import ensurepip, venv" >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ]; then
    apt-get update -qq && apt-get install -y -qq python3-venv python3-pip git >/dev/null
  else
    echo "setup_system: python3-venv is missing; run 'sudo apt-get install python3-venv'" >&2
    exit 1
  fi
fi

if command -v nvidia-smi >/dev/null 2>&1 && nvidia-smi >/dev/null 2>&1; then
  echo "setup_system: NVIDIA driver present, skipping the CPU Vulkan driver"
  exit 0
fi
if dpkg-query -W -f='${Version}' mesa-vulkan-drivers 2>/dev/null | grep -qE '^(2[4-9]|[3-9][0-9])\.'; then
  echo "setup_system: mesa-vulkan-drivers $(dpkg-query -W -f='${Version}' mesa-vulkan-drivers) already installed"
  exit 0
fi
if [ "$(id -u)" != 0 ]; then
  echo "setup_system: run as root (or with sudo) to install mesa-vulkan-drivers; skipping" >&2
  exit 0
fi

major=$(cut -d. -f1 /etc/debian_version 2>/dev/null || echo unknown)
case "$major" in
  12)
    # Repeat the machine's own Debian mirror with the backports suite, so mirrors/snapshots keep working.
    uri=$(grep -hE '^[[:space:]]*(URIs:|deb )' /etc/apt/sources.list /etc/apt/sources.list.d/*.sources \
          /etc/apt/sources.list.d/*.list 2>/dev/null | grep -oE 'https?://[^ ]+' | grep -v security | head -n 1 || true)
    uri=${uri:-http://deb.debian.org/debian}
    echo "deb $uri bookworm-backports main" > /etc/apt/sources.list.d/egoaero-bookworm-backports.list
    apt-get update -qq
    apt-get install -y -qq -t bookworm-backports mesa-vulkan-drivers libvulkan1 >/dev/null
    ;;
  13|trixie*)
    apt-get update -qq
    apt-get install -y -qq mesa-vulkan-drivers libvulkan1 >/dev/null
    ;;
  *)
    echo "setup_system: /etc/debian_version says '$major'; install Mesa >= 24 lavapipe (mesa-vulkan-drivers) yourself" >&2
    exit 0
    ;;
esac
echo "setup_system: mesa-vulkan-drivers $(dpkg-query -W -f='${Version}' mesa-vulkan-drivers)"
