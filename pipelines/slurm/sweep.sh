#!/usr/bin/env bash
# The reference sweep (`make sweep`, pipelines/sweep.mk) on a Slurm cluster.
#
#   pipelines/slurm/sweep.sh [VAR=VALUE ...]
#   pipelines/slurm/sweep.sh SHARDS=8 PHOTONS=100000000 CONCENTRATIONS="6 8 10 12 14" OUT=$SCRATCH/led
#
# Variables (arguments or environment), those of `make sweep`:
#   SCENE CONCENTRATIONS PHOTONS MODE MESHER OUT TRACE_FLAGS STOKES PY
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
#   prep    stokes spectra + mesh (skipped when $OUT/scene.spectra and .ply are up to date)
#   trace   one job array, index → (concentration, shard) as listed by this script:
#           `stokes trace --shard I/N` into $OUT/c<P>/shards/<I>of<N>.tally, --requeue
#   merge   one per concentration: stokes merge → $OUT/c<P>/scene.tally, stokes analyze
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

sweep_vars=(SCENE CONCENTRATIONS PHOTONS MODE MESHER OUT THREADS TRACE_FLAGS STOKES PY)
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
read -ra concentrations <<<"$sweep_CONCENTRATIONS"
[ ${#concentrations[@]} -gt 0 ] || die "CONCENTRATIONS is empty"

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
    declare -p ROOT OUT STOKES SHARDS MAX_REQUEUE MAKE_VARS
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

echo "sweep.sh: $OUT: ${#concentrations[@]} concentration(s) × $SHARDS shard(s) of $sweep_PHOTONS photons each run (${sweep_SCENE})"

prep=
if ! up_to_date "$OUT/scene.spectra" "$OUT/scene.ply"; then
    prep=$(submit stokes-prep "$slurm/prep-%j.out" "" -- prep "$submission.env")
    echo "  prep    job $prep: spectra and mesh → $slurm/prep-$prep.out"
fi

# Which shards need tracing, by make's rules for c<P>/trace.stamp and
# c<P>/shards/<I>of<N>.shard. A stamp whose inputs other than the photon count
# changed starts its tallies afresh (as `make sweep` does); otherwise an
# interrupted or shorter shard is continued.
inputs_changed() { # FILE: an input other than photons.txt is newer than FILE
    local input
    for input in "$OUT/scene.spectra" "$OUT/scene.ply" "$OUT/config.txt" $sweep_SCENE_INPUTS; do
        case $input in /*) ;; *) input=$ROOT/$input ;; esac # make's relative paths are the repository's
        [ "$input" -nt "$1" ] && return 0
    done
    return 1
}
tasks=$submission.tasks
: > "$tasks"
declare -A merge_needed
for c in "${concentrations[@]}"; do
    run=$OUT/c$c
    [ -n "$prep" ] || ! up_to_date "$run/trace.stamp" || continue
    merge_needed[$c]=1
    if [ -e "$run/trace.stamp" ] && inputs_changed "$run/trace.stamp"; then
        echo "  c$c: inputs changed: starting afresh"
        rm -rf "$run/shards" "$run/scene.tally" "$run/trace.stamp"
    fi
    for ((i = 0; i < SHARDS; i++)); do
        shard=$run/shards/${i}of$SHARDS
        # A shard stamped or checkpointed before its inputs changed is of another run.
        for f in "$shard.shard" "$shard.tally"; do
            if [ -e "$f" ] && inputs_changed "$f"; then rm -f "$shard.shard" "$shard.tally"; fi
        done
        [ -z "$prep" ] && up_to_date "$shard.shard" || echo "$c $i" >> "$tasks"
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
    while read -r c i; do
        echo "          task $k  c$c shard $i/$SHARDS → $slurm/trace-${array}_$k.out"
        run_tasks[$c]+=":${array}_$k"
        k=$((k + 1))
    done < "$tasks"
fi

merges=()
for c in "${concentrations[@]}"; do
    run=$OUT/c$c
    if [ -n "${merge_needed[$c]:-}" ]; then
        deps=${run_tasks[$c]:-}
        id=$(submit "stokes-merge-c$c" "$slurm/merge-c$c-%j.out" "${deps#:}" -- merge "$submission.env" "$c" merge)
        echo "  merge   job $id: c$c, merge $SHARDS shards and analyze → $slurm/merge-c$c-$id.out"
    elif ! up_to_date "$run/metrics.json"; then
        id=$(submit "stokes-merge-c$c" "$slurm/merge-c$c-%j.out" "" -- merge "$submission.env" "$c" analyze)
        echo "  analyze job $id: c$c → $slurm/merge-c$c-$id.out"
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
