#!/usr/bin/env bash
# The reference sweep (`make sweep`, pipelines/sweep.mk) on a Slurm cluster.
#
#   pipelines/slurm/sweep.sh [VAR=VALUE ...]
#   pipelines/slurm/sweep.sh SHARDS=8 PHOTONS=100000000 CONCENTRATIONS="6 8 10 12 14" OUT=$SCRATCH/led
#   pipelines/slurm/sweep.sh SHARDS=4 PARAMS="concentration=0.08,0.10,0.12 cap.height_mm=0.2,0.25,0.3"
#
# Variables (arguments or environment), those of `make sweep`:
#   SCENE CONCENTRATIONS PARAMS PHOTONS MODE MESHER OUT FARFIELD SPOT_BLOCKS TRACE_FLAGS STOKES PY
# (PARAMS: a design study, one run per grid point, as in pipelines/sweep.mk)
# and for Slurm:
#   SHARDS=N         shards per concentration (default 4): one array task each
#   CPUS_PER_TASK=N  CPUs (= trace threads) per array task (default 1; THREADS overrides the threads)
#   PARTITION TIME ACCOUNT   passed to every sbatch as --partition, --time, --account
#   SBATCH_FLAGS     further sbatch options for every job (e.g. "--qos=long --mem=2G")
#   MAX_REQUEUE=N    times a trace task whose step was killed requeues itself (default 3)
#   WAIT=1           block until the report job ends; exit 0 only if it completed
#
# Jobs, chained with --dependency=afterok (and --kill-on-invalid-dep, so a
# failure cancels what depends on it instead of leaving it pending):
#   prep    stokes spectra + mesh (skipped when $OUT/scene.spectra and .ply are up to date;
#           with PARAMS, every point's own $OUT/<point>/scene.spectra and .ply)
#   trace   one job array, index → (run, shard) as listed by this script, a run being a
#           concentration c<P> or a design study's point: `stokes trace --shard I/N`
#           into $OUT/<run>/shards/<I>of<N>.tally, --requeue
#   merge   one per run: stokes merge → $OUT/<run>/scene.tally, stokes analyze
#   report  stokes report → $OUT/report/
# The output directory has `make sweep`'s layout (plus c<P>/shards/ and slurm/,
# which holds the jobs' output files), so `make analyze OUT=…` and
# `stokes report` work on it unchanged. Running sweep.sh again over the same
# OUT submits only what is missing or out of date, by make's own rules
# (`make -q`); interrupted shards continue from their checkpoints, and a
# larger PHOTONS continues every shard.
#
# The cluster's nodes must see the repository (this script's make rules and
# target/release/stokes, or STOKES=…) and OUT at the same paths.
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
die() { echo "sweep.sh: $*" >&2; exit 2; }

sweep_vars=(SCENE CONCENTRATIONS PARAMS PHOTONS MODE MESHER OUT THREADS FARFIELD SPOT_BLOCKS TRACE_FLAGS STOKES PY)
for arg in "$@"; do
    case $arg in
        *=*) declare "${arg%%=*}=${arg#*=}"; export "${arg%%=*}" ;;
        -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
        *) die "arguments are VAR=VALUE (see --help), not '$arg'" ;;
    esac
done
# Make must not see a calling make's flags (e.g. -n, -j) in the jobs.
unset MAKEFLAGS MFLAGS MAKELEVEL

absolute() { case $1 in /*) echo "$1" ;; *) echo "$PWD/$1" ;; esac; }
[ -z "${OUT:-}" ] || OUT=$(absolute "$OUT")
[ -z "${SCENE:-}" ] || SCENE=$(absolute "$SCENE")
STOKES=$(absolute "${STOKES:-$ROOT/target/release/stokes}")
[ -x "$STOKES" ] || die "no stokes binary at $STOKES: run \`make build\` (or set STOKES=…)"
SHARDS=${SHARDS:-4}
CPUS_PER_TASK=${CPUS_PER_TASK:-1}
THREADS=${THREADS:-$CPUS_PER_TASK}
MAX_REQUEUE=${MAX_REQUEUE:-3}
[[ $SHARDS =~ ^[1-9][0-9]*$ ]] || die "SHARDS must be a positive integer, not '$SHARDS'"
for cmd in sbatch squeue scontrol; do
    command -v "$cmd" >/dev/null || die "$cmd not found: this needs a Slurm cluster (or pipelines/slurm/local-cluster.sh start)"
done

MAKE_VARS=()
for v in "${sweep_vars[@]}"; do
    [ -z "${!v+set}" ] || MAKE_VARS+=("$v=${!v}")
done
mk() { make --no-print-directory -C "$ROOT" "${MAKE_VARS[@]}" "$@"; }
# Is TARGET up to date? (the value files were just brought up to date)
up_to_date() { mk -q SWEEP_VALUES_FORCE= "$@"; }

# The sweep as make resolves it (its defaults live in pipelines/sweep.mk only).
while IFS='=' read -r k v; do declare "sweep_$k=$v"; done < <(mk -s sweep-vars)
OUT=$(absolute "$sweep_OUT")
MAKE_VARS+=("OUT=$OUT")
read -ra runs <<<"$sweep_RUNS"
[ ${#runs[@]} -gt 0 ] || die "CONCENTRATIONS (or PARAMS) is empty"
# The spectra and mesh a run is traced with: one pair for a concentration
# sweep, a pair per point for a design study.
run_inputs() { # RUN
    if [ -n "$sweep_PARAMS" ]; then echo "$OUT/$1/scene.spectra $OUT/$1/scene.ply"; else echo "$OUT/scene.spectra $OUT/scene.ply"; fi
}
PREP=()
if [ -n "$sweep_PARAMS" ]; then
    for run in "${runs[@]}"; do PREP+=("$OUT/$run/scene.spectra" "$OUT/$run/scene.ply"); done
else
    PREP=("$OUT/scene.spectra" "$OUT/scene.ply")
fi

slurm=$OUT/slurm
mkdir -p "$slurm"
# One submission at a time on one output directory.
if [ -s "$slurm/jobs" ]; then
    live=$(squeue -h -o %i -j "$(paste -sd, "$slurm/jobs")" 2>/dev/null || true)
    [ -z "$live" ] || die "jobs of an earlier submission on $OUT are still queued or running ($(echo $live)): wait for them or scancel them"
fi
: > "$slurm/jobs"

# The value files (photons, runs, config) that make's rules depend on.
mk -s "$OUT/photons.txt" "$OUT/runs.txt" "$OUT/config.txt"

submission=$slurm/submission-$(date -u +%Y%m%dT%H%M%SZ)-$$
{
    declare -p ROOT OUT STOKES SHARDS MAX_REQUEUE MAKE_VARS PREP
} > "$submission.env"
task=$ROOT/pipelines/slurm/task.sh

common=(--parsable --chdir="$ROOT")
[ -z "${PARTITION:-}" ] || common+=(--partition="$PARTITION")
[ -z "${TIME:-}" ] || common+=(--time="$TIME")
[ -z "${ACCOUNT:-}" ] || common+=(--account="$ACCOUNT")
# shellcheck disable=SC2206
[ -z "${SBATCH_FLAGS:-}" ] || common+=($SBATCH_FLAGS)

submit() { # submit NAME OUTPUT DEPENDENCIES SBATCH-OPTIONS... -- TASK-ARGS...
    local name=$1 output=$2 deps=$3 opts=() id
    shift 3
    while [ "$1" != -- ]; do opts+=("$1"); shift; done
    shift
    [ -z "$deps" ] || opts+=(--dependency="afterok:$deps" --kill-on-invalid-dep=yes)
    id=$(sbatch "${common[@]}" --job-name="$name" --output="$output" "${opts[@]}" "$task" "$@")
    id=${id%%;*}
    echo "$id" >> "$slurm/jobs"
    echo "$id"
}

if [ -n "$sweep_PARAMS" ]; then
    echo "sweep.sh: $OUT: design study over $sweep_PARAMS: ${#runs[@]} point(s) × $SHARDS shard(s) of $sweep_PHOTONS photons each run (${sweep_SCENE})"
else
    echo "sweep.sh: $OUT: ${#runs[@]} concentration(s) × $SHARDS shard(s) of $sweep_PHOTONS photons each run (${sweep_SCENE})"
fi

prep=
if ! up_to_date "${PREP[@]}"; then
    prep=$(submit stokes-prep "$slurm/prep-%j.out" "" -- prep "$submission.env")
    echo "  prep    job $prep: spectra and mesh → $slurm/prep-$prep.out"
fi

# Which shards need tracing, by make's rules for <run>/trace.stamp and
# <run>/shards/<I>of<N>.shard. A stamp whose inputs other than the photon count
# changed starts its tallies afresh (as `make sweep` does); otherwise an
# interrupted or shorter shard is continued.
inputs_changed() { # RUN FILE: an input of RUN other than photons.txt is newer than FILE
    local input
    for input in $(run_inputs "$1") "$OUT/config.txt" $sweep_SCENE_INPUTS; do
        case $input in /*) ;; *) input=$ROOT/$input ;; esac # make's relative paths are the repository's
        [ "$input" -nt "$2" ] && return 0
    done
    return 1
}
tasks=$submission.tasks
: > "$tasks"
declare -A merge_needed
for r in "${runs[@]}"; do
    run=$OUT/$r
    [ -n "$prep" ] || ! up_to_date "$run/trace.stamp" || continue
    merge_needed[$r]=1
    if [ -e "$run/trace.stamp" ] && inputs_changed "$r" "$run/trace.stamp"; then
        echo "  $r: inputs changed: starting afresh"
        rm -rf "$run/shards" "$run/scene.tally" "$run/trace.stamp"
    fi
    for ((i = 0; i < SHARDS; i++)); do
        shard=$run/shards/${i}of$SHARDS
        # A shard stamped or checkpointed before its inputs changed is of another run.
        for f in "$shard.shard" "$shard.tally"; do
            if [ -e "$f" ] && inputs_changed "$r" "$f"; then rm -f "$shard.shard" "$shard.tally"; fi
        done
        [ -z "$prep" ] && up_to_date "$shard.shard" || echo "$r $i" >> "$tasks"
    done
done

declare -A run_tasks
array=
if [ -s "$tasks" ]; then
    n=$(wc -l < "$tasks")
    array=$(submit stokes-trace "$slurm/trace-%A_%a.out" "$prep" \
        --array="0-$((n - 1))" --cpus-per-task="$CPUS_PER_TASK" --requeue --open-mode=append \
        -- trace "$submission.env" "$tasks")
    echo "  trace   job array $array: $n task(s), each \`stokes trace --shard I/$SHARDS\` with $THREADS thread(s); output and summary line:"
    k=0
    while read -r r i; do
        echo "          task $k  $r shard $i/$SHARDS → $slurm/trace-${array}_$k.out"
        run_tasks[$r]+=":${array}_$k"
        k=$((k + 1))
    done < "$tasks"
fi

merges=()
for r in "${runs[@]}"; do
    run=$OUT/$r
    if [ -n "${merge_needed[$r]:-}" ]; then
        deps=${run_tasks[$r]:-}
        id=$(submit "stokes-merge-$r" "$slurm/merge-$r-%j.out" "${deps#:}" -- merge "$submission.env" "$r" merge)
        echo "  merge   job $id: $r, merge $SHARDS shards and analyze → $slurm/merge-$r-$id.out"
    elif ! up_to_date "$run/metrics.json"; then
        id=$(submit "stokes-merge-$r" "$slurm/merge-$r-%j.out" "" -- merge "$submission.env" "$r" analyze)
        echo "  analyze job $id: $r → $slurm/merge-$r-$id.out"
    else
        continue
    fi
    merges+=("$id")
done

report=
if [ ${#merges[@]} -gt 0 ] || ! up_to_date "$OUT/report/sweep.csv"; then
    deps=$(IFS=:; echo "${merges[*]}")
    report=$(submit stokes-report "$slurm/report-%j.out" "$deps" -- report "$submission.env")
    echo "  report  job $report → $OUT/report/ (table in $slurm/report-$report.out)"
else
    echo "  everything is up to date: nothing submitted"
    rm -f "$submission.env" "$tasks"
fi
[ -s "$tasks" ] || rm -f "$tasks"

[ "${WAIT:-0}" = 1 ] && [ -n "$report" ] || exit 0

echo "sweep.sh: waiting for report job $report"
while [ -n "$(squeue -h -o %i -j "$report" 2>/dev/null)" ]; do sleep 2; done
state=$(sacct -n -X -P -o State -j "$report" 2>/dev/null | head -n1 || true)
[ -n "$state" ] || state=$(scontrol -o show job "$report" 2>/dev/null | sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p')
echo "sweep.sh: report job $report ${state:-ended (state unknown)}"
if [ "$state" = COMPLETED ]; then
    cat "$OUT/report/table.txt"
    exit 0
fi
echo "sweep.sh: job states:" >&2
squeue -h -t all -o "  %i %j %T %r" -j "$(paste -sd, "$slurm/jobs")" >&2 2>/dev/null || true
exit 1
