#!/usr/bin/env bash
# Side-by-side benchmark: LIGGGHTS 3.8.0 (Debian package) vs dem_core (`twin bench`).
# See README.md.  Usage:
#   bench/liggghts/run.sh [--liggghts-only] [--dem-json FILE] [--reuse-liggghts] [--repeats N]
#                         [--physics-only]
# Env: OUT (output dir, default bench/liggghts/out), REPEATS (default 1; the median is used),
#      RANKS (default "1 2"), STEPS (default 5000), LONG_STEPS (default 12500; 0 skips it),
#      CASES (default "A B"), ROLLINGS (default "epsd2 cdt"), LONG_CDT=1 (also run B/cdt long),
#      WAIT_IDLE (s, default 0: before each run wait up to this long for an idle machine),
#      REP_OFFSET (default 0; k>0 keeps the repeats already in $OUT and adds rep k+1...),
#      PHYSICS_SEEDS (default 1; N>1 runs the long case B from realisations 0..N-1 of the bed,
#        the same as `twin bench --physics-seeds N`), LONG_RANKS (default 2: MPI ranks of the
#        long run), PHYSICS_ONLY=1 (= --physics-only: no timing runs; dem_core runs only
#        case B epsd2 with DEM_STEPS timed steps, default 100, at DEM_THREADS, default 2),
#      TWIN (the dem_core `twin` command, default "cargo run --release -p twin_node --bin twin --").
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
PHYSICS_SEEDS=${PHYSICS_SEEDS:-1}
LONG_RANKS=${LONG_RANKS:-2}
PHYSICS_ONLY=${PHYSICS_ONLY:-0}
DEM_STEPS=${DEM_STEPS:-100}
DEM_THREADS=${DEM_THREADS:-2}
TWIN=${TWIN:-"cargo run --release -p twin_node --bin twin --"}
REUSE=0
DEM_JSON=""

while [ $# -gt 0 ]; do
  case "$1" in
    --liggghts-only) LIGGGHTS_ONLY=1 ;;
    --dem-json) DEM_JSON=$(realpath "$2"); shift ;;
    --reuse-liggghts) REUSE=1 ;;          # only re-parse logs already in $OUT
    --repeats) REPEATS=$2; shift ;;
    --physics-only) PHYSICS_ONLY=1 ;;
    -h|--help) sed -n 2,15p "$0"; exit 0 ;;
    *) echo "unknown argument: $1" >&2; exit 2 ;;
  esac
  shift
done

case "$PHYSICS_SEEDS" in ''|*[!0-9]*|0) echo "PHYSICS_SEEDS must be a positive integer" >&2; exit 2 ;; esac
[ "$PHYSICS_SEEDS" -le 64 ] || { echo "PHYSICS_SEEDS: at most 64 (twin bench's limit)" >&2; exit 2; }
case "$LONG_RANKS" in ''|*[!0-9]*|0) echo "LONG_RANKS must be a positive integer" >&2; exit 2 ;; esac
if [ "$PHYSICS_ONLY" = 1 ] && [ "$LONG_STEPS" -le 0 ]; then
  echo "--physics-only needs LONG_STEPS > 0" >&2; exit 2
fi
if [ "$PHYSICS_ONLY" = 1 ] && [ "$DEM_STEPS" -ge "$LONG_STEPS" ]; then
  echo "DEM_STEPS must be below LONG_STEPS (twin bench only runs physics past --steps)" >&2; exit 2
fi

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

  run_lig() {  # case rolling np steps tag [datafile]
    local c=$1 r=$2 np=$3 n=$4 tag=$5 data=${6:-$OUT/bed.data}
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
        -var rolling "$r" -var steps "$n" -var datafile "$data" "${extra[@]}" \
        -log "$OUT/log.$tag" -screen "$OUT/screen.$tag")
    head -1 /proc/stat >> "$OUT/stat.$tag"
    grep -m1 "^Loop time" "$OUT/log.$tag" >&2
  }

  REP_OFFSET=${REP_OFFSET:-0}   # >0: keep earlier repeats, number the new ones from here + 1
  if [ "$PHYSICS_ONLY" = 1 ]; then
    REPEATS=0                   # no timing runs; earlier timing logs in $OUT are kept
  elif [ "$REP_OFFSET" = 0 ]; then
    rm -f "$OUT"/log.*_rep* "$OUT"/screen.*_rep* "$OUT"/force.*_rep* "$OUT"/time.*_rep* "$OUT"/stat.*_rep*
  fi
  if [ "$LONG_STEPS" -gt 0 ]; then rm -f "$OUT"/*.long_* "$OUT"/bed.seed*.data; fi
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
  # (c) physics run: case B, epsd2, LONG_RANKS (2) ranks, 12,500 steps (0.4 s); with
  #     PHYSICS_SEEDS=N > 1 once per realisation k = 0..N-1 of the bed (k = 0: as settled;
  #     k > 0: the seeded displacement of `twin bench --physics-seeds`), tags ..._seed<k>
  if [ "$LONG_STEPS" -gt 0 ]; then
    long_rollings=epsd2
    [ "${LONG_CDT:-0}" = 1 ] && long_rollings="epsd2 cdt"
    if [ "$PHYSICS_SEEDS" = 1 ]; then
      for r in $long_rollings; do
        run_lig B "$r" "$LONG_RANKS" "$LONG_STEPS" "long_B_${r}_np${LONG_RANKS}"
      done
    else
      for k in $(seq 0 $((PHYSICS_SEEDS - 1))); do
        data=$OUT/bed.data
        if [ "$k" -gt 0 ]; then
          data=$OUT/bed.seed$k.data
          python3 "$HERE/xyzr2data.py" "$ROOT/data/bench/bed_settled.xyzr" "$data" --perturb-seed "$k"
        fi
        for r in $long_rollings; do
          run_lig B "$r" "$LONG_RANKS" "$LONG_STEPS" "long_B_${r}_np${LONG_RANKS}_seed$k" "$data"
        done
      done
    fi
  fi
fi

# (d) dem_core side, same invocation
if [ -z "$DEM_JSON" ] && [ "$LIGGGHTS_ONLY" = 0 ]; then
  read -r -a twin_cmd <<< "$TWIN"
  dem_args=(bench --format json)
  [ "$LONG_STEPS" -gt 0 ] && dem_args+=(--physics-steps "$LONG_STEPS")   # default 12500 both
  if [ "$PHYSICS_ONLY" = 1 ]; then
    dem_rollings=epsd2
    [ "${LONG_CDT:-0}" = 1 ] && dem_rollings=epsd2,cdt
    dem_args=(bench --case b --rolling "$dem_rollings" --threads "$DEM_THREADS"
              --steps "$DEM_STEPS" --physics-steps "$LONG_STEPS" --format json)
  fi
  [ "$PHYSICS_SEEDS" -gt 1 ] && dem_args+=(--physics-seeds "$PHYSICS_SEEDS")
  echo "== dem_core: ${twin_cmd[*]} ${dem_args[*]}" >&2
  (cd "$ROOT" && "${twin_cmd[@]}" "${dem_args[@]}") > "$OUT/dem.json"
  DEM_JSON=$OUT/dem.json
fi

args=(--outdir "$OUT")
[ "$PHYSICS_ONLY" = 1 ] && args+=(--physics-only)
[ -n "$DEM_JSON" ] && [ "$LIGGGHTS_ONLY" = 0 ] && args+=(--dem-json "$DEM_JSON")
python3 "$HERE/compare.py" "${args[@]}"
