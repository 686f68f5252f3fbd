#!/usr/bin/env bash
# Boots the CAN test VM built by build-initramfs.sh and prints its serial console.
# usage: run-vm.sh CACHE_DIR [TIMEOUT_S]
# TCG (software emulation), one vCPU, no network device: KVM is used only where /dev/kvm is
# writable and the CPU shows vmx/svm (on nested hosts KVM fails on this kernel).
set -euo pipefail
cache=$1; limit=${2:-300}
kernel=$cache/vmlinux; [ -f "$kernel" ] || kernel=$cache/vmlinuz
accel=tcg
if [ -w /dev/kvm ] && grep -qE 'vmx|svm' /proc/cpuinfo; then accel=kvm; fi
exec timeout "$limit" qemu-system-x86_64 -accel $accel -m 1024 -smp 1 -nographic -nic none -no-reboot \
  -kernel "$kernel" -initrd "$cache/initrd.gz" -append "console=ttyS0 panic=-1 quiet"
