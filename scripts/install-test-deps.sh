#!/usr/bin/env bash
# Installs what the test suite's real peers need, once (idempotent, skips what is present):
# - Debian: iproute2 (network namespaces for every DDS participant), qemu-system-x86,
#   busybox-static, can-utils, xz-utils and cpio (the CAN tests boot a small VM with a CAN-enabled kernel).
# - PyPI: cyclonedds (independent DDS peer), cantools + python-can (CAN golden vectors and
#   decoding), rosbags, mcap, mcap-ros2-support (independent bag readers/writers).
set -euo pipefail
apt_pkgs=()
command -v ip >/dev/null || apt_pkgs+=(iproute2)
command -v qemu-system-x86_64 >/dev/null || apt_pkgs+=(qemu-system-x86)
[ -x /bin/busybox ] || [ -x /usr/bin/busybox ] || apt_pkgs+=(busybox-static)
command -v candump >/dev/null || apt_pkgs+=(can-utils)
command -v xz >/dev/null || apt_pkgs+=(xz-utils)
command -v cpio >/dev/null || apt_pkgs+=(cpio)
# The CAN VM test downloads (never installs) Debian's kernel: it needs current apt lists.
need_lists=0
[ -n "$(apt-cache policy linux-image-amd64 2>/dev/null | awk '/Candidate:/ && $2 != "(none)" {print $2}')" ] || need_lists=1
if [ ${#apt_pkgs[@]} -gt 0 ] || [ "$need_lists" = 1 ]; then
    if [ "$(id -u)" -ne 0 ]; then
        echo "missing Debian packages: ${apt_pkgs[*]}; run as root or: sudo apt-get install -y ${apt_pkgs[*]}" >&2
        exit 1
    fi
    apt-get update -qq
    if [ ${#apt_pkgs[@]} -gt 0 ]; then
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${apt_pkgs[@]}" >/dev/null
    fi
fi
py_pkgs=(cyclonedds cantools python-can rosbags mcap mcap-ros2-support)
missing=()
for p in "${py_pkgs[@]}"; do
    python3 -m pip show -q "$p" >/dev/null 2>&1 || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
    python3 -m pip install -q "${missing[@]}"
fi
