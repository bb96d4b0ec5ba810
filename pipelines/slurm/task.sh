#!/usr/bin/env bash
# One job of pipelines/slurm/sweep.sh, which submits it (not for running by hand).
# SUBMISSION is the sweep's pipelines/slurm file of variables (ROOT, MAKE_VARS,
# OUT, SHARDS, MAX_REQUEUE, PREP) that sweep.sh wrote into $OUT/slurm/.
#
#   task.sh prep   SUBMISSION         the spectra and meshes PREP lists (make): $OUT/scene.spectra
#                                     and scene.ply, or each design-study point's own
#   task.sh trace  SUBMISSION TASKS   array task: line SLURM_ARRAY_TASK_ID+1 of TASKS is
#                                     "RUN I", traced by make's rule for $OUT/RUN/shards/IofN.shard,
#                                     its commands run as one job step (RUN: cP or a point)
#   task.sh merge  SUBMISSION RUN merge|analyze
#                                     merge: stokes merge of the shards of RUN → RUN/scene.tally
#                                     and RUN/trace.stamp; then (both) make RUN/metrics.json
#   task.sh report SUBMISSION         make report/sweep.csv; prints the table
#
# A trace step that dies of a signal (SIGKILL from the OOM killer or a
# `scancel --signal=KILL JOB.STEP`, SIGTERM, ...) while this script lives is
# requeued by the script itself, at most MAX_REQUEUE times: the shard tally
# keeps its last checkpoint and the next run continues it. Node failure and
# preemption requeue through sbatch --requeue. A cancelled task (scancel JOB)
# is not requeued: its dependants are cancelled, and sweep.sh run again
# continues from the checkpoints.
set -euo pipefail
job=$1
# shellcheck source=/dev/null
source "$2"
mk() { make --no-print-directory -C "$ROOT" "${MAKE_VARS[@]}" "$@"; }
up_to_date() { mk -q SWEEP_VALUES_FORCE= "$@"; }
say() { echo "stokes sweep [$(date -u +%FT%TZ) ${SLURM_JOB_ID:-} on $(hostname -s)]: $*"; }

case $job in
prep)
    say "spectra and mesh"
    mk "${PREP[@]}"
    ;;
trace)
    read -r r i < <(sed -n "$((SLURM_ARRAY_TASK_ID + 1))p" "$3")
    restarts=${SLURM_RESTART_COUNT:-0}
    tally=$OUT/$r/shards/${i}of$SHARDS.tally
    say "$r shard $i/$SHARDS (array task ${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}, restart $restarts) → $tally"
    # The commands of the make rule, run as one job step so that a kill of
    # the step leaves this script to requeue the task.
    commands=$(mk -n SWEEP_VALUES_FORCE= "${tally%.tally}.shard")
    set +e
    srun --ntasks=1 --quiet bash -euo pipefail -c "$commands"
    rc=$?
    set -e
    if [ $rc -gt 128 ] && [ "$restarts" -lt "$MAX_REQUEUE" ]; then
        say "trace step ended by signal $((rc - 128)): requeueing (restart $((restarts + 1)) of at most $MAX_REQUEUE); it continues from the tally's last checkpoint"
        scontrol requeue "$SLURM_JOB_ID"
        sleep 300 # the requeue ends this job
    fi
    [ $rc = 0 ] || say "trace failed (status $rc)"
    exit $rc
    ;;
merge)
    r=$3
    run=$OUT/$r
    if [ "$4" = merge ]; then
        shards=()
        for ((i = 0; i < SHARDS; i++)); do shards+=("$run/shards/${i}of$SHARDS.tally"); done
        say "merging ${#shards[@]} shards of $r"
        "$STOKES" merge "${shards[@]}" -o "$run/scene.tally"
        touch "$run/trace.stamp"
    fi
    # The stamp is fresh now, so make only analyzes; if it would trace, the
    # inputs changed after the submission.
    if ! up_to_date "$run/trace.stamp"; then
        echo "$r: the scene or the sweep's settings changed after the traces were submitted; run sweep.sh again" >&2
        exit 1
    fi
    say "analyzing $r"
    mk "$run/metrics.json"
    ;;
report)
    say "report"
    mk "$OUT/report/sweep.csv"
    cat "$OUT/report/table.txt"
    ;;
*)
    echo "task.sh: unknown job '$job'" >&2
    exit 2
    ;;
esac
