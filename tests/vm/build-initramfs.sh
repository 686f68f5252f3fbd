#!/usr/bin/env bash
# Builds the CAN test VM: an uncompressed Debian kernel (vmlinux) and a busybox initramfs with
# the can/can-raw/can-dev/vcan modules, can-utils, the twin binaries and a scenario script.
#
# usage: build-initramfs.sh CACHE_DIR SCENARIO.sh BINARY...
#   CACHE_DIR   where the kernel .deb and extracted files are kept between runs
#   SCENARIO.sh run inside the VM as /scenario.sh, after vcan modules are loaded
#   BINARY      executables copied to /bin (with the shared libraries ldd lists)
# Writes CACHE_DIR/vmlinux (or vmlinuz) and CACHE_DIR/initrd.gz.
# Needs: apt-get (download only: no kernel is installed on the host), dpkg-deb, xz, cpio via
# busybox, busybox-static, can-utils (candump cansend cangen canplayer).
set -euo pipefail
cache=$(realpath -m "$1"); scenario=$2; shift 2
mkdir -p "$cache"
cd "$cache"

# 1. Kernel and CAN modules, from the package behind linux-image-amd64 (downloaded, not installed).
if [ ! -f kernel.ok ]; then
  pkg=$(apt-cache depends linux-image-amd64 | awk '/Depends: linux-image-[0-9]/{print $2; exit}')
  [ -n "$pkg" ] || { echo "build-initramfs: apt-cache knows no linux-image-amd64 (run apt-get update)" >&2; exit 2; }
  rm -rf deb kx && mkdir -p deb kx
  (cd deb && apt-get download "$pkg" >/dev/null)
  dpkg-deb --fsys-tarfile deb/*.deb | tar -x -C kx --wildcards './boot/vmlinuz-*' './lib/modules/*/kernel/net/can/*' './lib/modules/*/kernel/drivers/net/can/*'
  cp kx/boot/vmlinuz-* vmlinuz
  # An uncompressed ELF vmlinux boots faster under TCG (no in-guest decompression).
  off=$(python3 -c "print(open('vmlinuz','rb').read().find(b'\\xfd7zXZ\\x00'))" 2>/dev/null || echo -1)
  [ "$off" -ge 0 ] 2>/dev/null || off=
  rm -f vmlinux
  if [ -n "$off" ]; then
    tail -c +$((off + 1)) vmlinuz | xz -dc > vmlinux 2>/dev/null || true
    head -c 4 vmlinux | grep -q ELF || rm -f vmlinux
  fi
  touch kernel.ok
fi
moddir=$(ls -d kx/lib/modules/*)

# 2. The initramfs tree.
rm -rf root && mkdir -p root/bin root/lib/modules root/dev root/proc root/sys root/tmp
bb=$(command -v busybox)
file -L "$bb" 2>/dev/null | grep -q 'statically linked' || ldd "$bb" 2>&1 | grep -q 'not a dynamic' || { echo "build-initramfs: $bb is not static (apt-get install busybox-static)" >&2; exit 2; }
cp "$bb" root/bin/busybox
for m in net/can/can.ko net/can/can-raw.ko drivers/net/can/dev/can-dev.ko drivers/net/can/vcan.ko; do
  f=$(ls "$moddir"/kernel/$m* 2>/dev/null | head -1)
  [ -n "$f" ] || { echo "build-initramfs: module $m missing in $moddir" >&2; exit 2; }
  case "$f" in
    *.xz) xz -dc "$f" > root/lib/modules/$(basename "${m}") ;;
    *.zst) zstd -dcq "$f" > root/lib/modules/$(basename "${m}") ;;
    *) cp "$f" root/lib/modules/ ;;
  esac
done
copy_bin() {
  local b=$1
  cp "$b" root/bin/
  ldd "$b" 2>/dev/null | grep -oE '/[^ ]+' | while read -r lib; do
    mkdir -p "root$(dirname "$lib")"; cp -L "$lib" "root$lib"
  done
}
for t in candump cansend cangen canplayer; do
  p=$(command -v $t) || { echo "build-initramfs: $t missing (apt-get install can-utils)" >&2; exit 2; }
  copy_bin "$p"
done
for b in "$@"; do
  copy_bin "$b"
  # Debug info is not needed in the VM and would triple the initramfs.
  strip --strip-debug "root/bin/$(basename "$b")" 2>/dev/null || true
done
cp "$scenario" root/scenario.sh
# EXTRA_FILES: colon-separated data files for the scenario, copied to /.
IFS=: read -ra extra <<< "${EXTRA_FILES:-}"
for f in "${extra[@]}"; do [ -n "$f" ] && cp "$f" root/; done
cat > root/init <<'INIT'
#!/bin/busybox sh
/bin/busybox --install -s /bin
export PATH=/bin
mount -t proc proc /proc; mount -t sysfs sys /sys; mount -t devtmpfs dev /dev; mount -t tmpfs tmp /tmp
for m in can can-raw can-dev vcan; do insmod /lib/modules/$m.ko || echo "VMTEST module $m failed"; done
ip link set lo up
echo "VMTEST init done at $(cut -d' ' -f1 /proc/uptime) s"
cd /tmp
sh /scenario.sh < /dev/null
echo "VMTEST scenario exit $?"
echo "VMTEST summary done"
poweroff -f
INIT
chmod +x root/init root/scenario.sh
(cd root && find . | busybox cpio -o -H newc 2>/dev/null | gzip -1 > ../initrd.gz)
echo "build-initramfs: $(du -h initrd.gz | cut -f1) initramfs, kernel $(ls vmlinux 2>/dev/null || echo vmlinuz)"
