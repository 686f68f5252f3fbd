#!/usr/bin/env bash
# Isolated network namespaces for DDS tests (DEVELOPERS.md, Network rule): every DDS
# participant of a test (the twin node, the Cyclone DDS peer) runs inside one, so discovery
# never reaches the host's or the LAN's participants. Needs root (ip netns).
#
#   scripts/netns.sh create NAME        create NAME with loopback up and multicast routed to lo
#   scripts/netns.sh exec NAME CMD...   run CMD inside NAME
#   scripts/netns.sh delete NAME        delete NAME (no error if it does not exist)
#   scripts/netns.sh run NAME CMD...    create, run CMD inside, delete (also on failure or
#                                       signal); exits with CMD's status
#
# Loopback has no MULTICAST flag and no multicast route by default; DDS discovery (SPDP)
# multicasts to 239.255.0.1, so both are set up.
set -euo pipefail

usage() { sed -n '2,13p' "$0" >&2; exit 2; }

create() {
    ip netns add "$1"
    ip netns exec "$1" ip link set lo up
    ip netns exec "$1" ip link set lo multicast on
    ip netns exec "$1" ip route add 224.0.0.0/4 dev lo
}

delete() {
    if ip netns list | awk '{print $1}' | grep -qx -- "$1"; then
        # Processes still inside keep the namespace's network alive but not its name.
        ip netns del "$1"
    fi
}

[ $# -ge 2 ] || usage
cmd=$1 name=$2
shift 2
case "$cmd" in
    create) create "$name" ;;
    delete) delete "$name" ;;
    exec) [ $# -ge 1 ] || usage; exec ip netns exec "$name" "$@" ;;
    run)
        [ $# -ge 1 ] || usage
        create "$name"
        trap 'delete "$name"' EXIT
        trap 'exit 130' INT TERM
        set +e
        ip netns exec "$name" "$@"
        status=$?
        set -e
        exit "$status"
        ;;
    *) usage ;;
esac
