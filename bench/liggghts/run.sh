#!/usr/bin/env bash
# Side-by-side benchmark: LIGGGHTS 3.8.0 (Debian package) vs dem_core (`twin bench`).
# See README.md.  Usage:
#   bench/liggghts/run.sh [--liggghts-only] [--dem-json FILE] [--reuse-liggghts] [--repeats N]
# Env: OUT (output dir, default bench/liggghts/out), REPEATS (default 1; the median is used),
#      RANKS (default "1 2"), STEPS (default 5000), LONG_STEPS (default 12500; 0 skips it),
#      CASES (default "A B"), ROLLINGS (default "epsd2 cdt"), LONG_CDT=1 (also run B/cdt long),
#      WAIT_IDLE (s, default 0: before each run wait up to this long for an idle machine),
#      REP_OFFSET (default 0; k>0 keeps the repeats already in $OUT and adds rep k+1...).
set -euo pipefail

HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
ROOT=$(cd "$HERE/../.." && pwd)
OUT=${OUT:-$HERE/out}
REPEATS=${REPEATS:-1}
RANKS=${RANKS:-"1 2"}
STEPS=${STEPS:-5000}
LONG_STEPS=${LONG_STEPS:-12500}
CASES=${CASES:-"A B"}
ROLLINGS=${ROLLINGS:-"epsd2 cdt"}
LIGGGHTS_ONLY=${LIGGGHTS_ONLY:-0}
REUSE=0
DEM_JSON=""

while [ $# -gt 0 ]; do
  case "$1" in
    --liggghts-only) LIGGGHTS_ONLY=1 ;;
    --dem-json) DEM_JSON=$(realpath "$2"); shift ;;
    --reuse-liggghts) REUSE=1 ;;          # only re-parse logs already in $OUT
    --repeats) REPEATS=$2; shift ;;
    -h|--help) sed -n 2,10p "$0"; exit 0 ;;
    *) echo "unknown argument: $1" >&2; exit 2 ;;
  esac
  shift
done

mkdir -p "$OUT"
OUT=$(cd "$OUT" && pwd)

if [ "$REUSE" = 0 ]; then
  # (a) LIGGGHTS from the Debian package
  if ! command -v liggghts >/dev/null 2>&1; then
    apt-get update && apt-get install -y liggghts
  fi

  python3 "$HERE/xyzr2data.py" "$ROOT/data/bench/bed_settled.xyzr" "$OUT/bed.data"

  # Open MPI on one host: shared memory + self only, bootstrap over loopback.
  # mpirun's PMIx server still listens on all addresses, so when we can, the whole MPI job
  # runs in a private network namespace with only loopback (nothing can leave the machine).
  NETNS=()
  if command -v unshare >/dev/null && unshare -n true 2>/dev/null; then
    NETNS=(unshare -n sh -c 'ip link set lo up 2>/dev/null; exec "$@"' sh)
  fi
  MPIRUN=("${NETNS[@]}" mpirun --allow-run-as-root --oversubscribe
          --mca pml ob1 --mca btl self,vader
          --mca oob_tcp_if_include lo --mca oob_tcp_disable_ipv6_family 1)
  # GNU time: peak RSS (largest single process, KiB), wall, user, sys of the whole mpirun tree
  TIMECMD=()
  [ -x /usr/bin/time ] && TIMECMD=(/usr/bin/time -f "%M %e %U %S" -o)

  # Optional: before each run wait (up to WAIT_IDLE s) until others use < 10 % of the CPUs.
  wait_idle() {
    local waited=0 a b
    while [ "$waited" -lt "${WAIT_IDLE:-0}" ]; do
      a=($(head -1 /proc/stat)); sleep 2; b=($(head -1 /proc/stat)); waited=$((waited + 2))
      local busy=$(( (b[1]+b[2]+b[3]+b[6]+b[7]+b[8]) - (a[1]+a[2]+a[3]+a[6]+a[7]+a[8]) ))
      local tot=$(( busy + (b[4]+b[5]) - (a[4]+a[5]) ))
      [ $((busy * 10)) -lt "$tot" ] && return 0
    done
    return 0
  }

  run_lig() {  # case rolling np steps tag
    local c=$1 r=$2 np=$3 n=$4 tag=$5
    local extra=()
    [ "$c" = B ] && extra=(-var stl "$ROOT/data/bench/blade.stl" -var forcefile "$OUT/force.$tag.txt")
    wait_idle
    echo "== LIGGGHTS case $c rolling $r ranks $np steps $n ($tag)" >&2
    local pre=()
    [ ${#TIMECMD[@]} -gt 0 ] && pre=("${TIMECMD[@]}" "$OUT/time.$tag")
    # machine-wide CPU counters before/after, to tell how much of the machine others used
    { nproc; head -1 /proc/stat; } > "$OUT/stat.$tag"
    # NB: '-screen none' crashes LIGGGHTS 3.8.0 when it reads an STL, so send screen to a file.
    (cd "$HERE" && "${pre[@]}" "${MPIRUN[@]}" -np "$np" liggghts -in "in.case$c" \
        -var rolling "$r" -var steps "$n" -var datafile "$OUT/bed.data" "${extra[@]}" \
        -log "$OUT/log.$tag" -screen "$OUT/screen.$tag")
    head -1 /proc/stat >> "$OUT/stat.$tag"
    grep -m1 "^Loop time" "$OUT/log.$tag" >&2
  }

  REP_OFFSET=${REP_OFFSET:-0}   # >0: keep earlier repeats, number the new ones from here + 1
  if [ "$REP_OFFSET" = 0 ]; then
    rm -f "$OUT"/log.*_rep* "$OUT"/screen.*_rep* "$OUT"/force.*_rep* "$OUT"/time.*_rep* "$OUT"/stat.*_rep*
  fi
  if [ "$LONG_STEPS" -gt 0 ]; then rm -f "$OUT"/*.long_*; fi
  # (b) timing runs
  for c in $CASES; do
    for r in $ROLLINGS; do
      for np in $RANKS; do
        for rep in $(seq $((REP_OFFSET + 1)) $((REP_OFFSET + REPEATS))); do
          run_lig "$c" "$r" "$np" "$STEPS" "${c}_${r}_np${np}_rep${rep}"
        done
      done
    done
  done
  # (c) physics run: case B, epsd2, 2 ranks, 12,500 steps (0.4 s)
  if [ "$LONG_STEPS" -gt 0 ]; then
    run_lig B epsd2 2 "$LONG_STEPS" "long_B_epsd2_np2"
    if [ "${LONG_CDT:-0}" = 1 ]; then run_lig B cdt 2 "$LONG_STEPS" "long_B_cdt_np2"; fi
  fi
fi

# (d) dem_core side, same invocation
if [ -z "$DEM_JSON" ] && [ "$LIGGGHTS_ONLY" = 0 ]; then
  echo "== dem_core: cargo run --release -p twin_node --bin twin -- bench --format json" >&2
  (cd "$ROOT" && cargo run --release -p twin_node --bin twin -- bench --format json) > "$OUT/dem.json"
  DEM_JSON=$OUT/dem.json
fi

args=(--outdir "$OUT")
[ -n "$DEM_JSON" ] && [ "$LIGGGHTS_ONLY" = 0 ] && args+=(--dem-json "$DEM_JSON")
python3 "$HERE/compare.py" "${args[@]}"
