#!/usr/bin/env bash
# A dreamr sweep as a Slurm job array: one shard per array task, every shard writing into one
# sweep directory on a shared file system, after a job that solves the policies and builds the
# network once, and before a job that merges and reports.
#
#   docs/cluster/slurm-sweep.sh                 # submit the three jobs (prepare, shards, report)
#   SHARDS=32 SWEEP_DIR=/scratch/$USER/sf docs/cluster/slurm-sweep.sh
#   docs/cluster/slurm-sweep.sh shard           # what each array task runs (--shard auto)
#
# Resuming: a shard that was killed (time limit, preemption, node failure) keeps every episode
# it finished; resubmit just that index, e.g. `sbatch --array=7 docs/cluster/slurm-sweep.sh
# shard`, or the whole array (finished shards exit at once). Slurm's SIGTERM before the kill
# lets the episodes in flight end cleanly.
#
# Environment (sbatch passes it on to the jobs):
#   DREAMR       the dreamr binary            [default: target/release/dreamr, else dreamr on PATH]
#   SWEEP_DIR    the sweep directory          [default: $PWD/sweeps/sf-north]
#   SHARDS       array tasks                  [default: 16]
#   SWEEP_ARGS   the sweep's options          [default: below]
#   SUMO_HOME    SUMO 1.28 (e.g. from `module load`, or the eclipse-sumo wheel); without it dreamr
#                installs the pinned wheel into DREAMR_CACHE_DIR/venv once, in the prepare job
#   DREAMR_CACHE_DIR  policies and networks, on the shared file system [default: $PWD/.dreamr]
#   DREAMR_OSM_DIR    the OpenStreetMap data of the sf-* networks
#
#SBATCH --job-name=dreamr-sweep
#SBATCH --cpus-per-task=2
#SBATCH --mem=4G
#SBATCH --time=04:00:00
#SBATCH --output=%x-%A_%a.out
#SBATCH --signal=B:TERM@120
set -euo pipefail

: "${SWEEP_DIR:=$PWD/sweeps/sf-north}"
: "${SHARDS:=16}"
: "${DREAMR_CACHE_DIR:=$PWD/.dreamr}"
export DREAMR_CACHE_DIR
if [[ -z "${DREAMR:-}" ]]; then
  if [[ -x target/release/dreamr ]]; then DREAMR=$PWD/target/release/dreamr; else DREAMR=dreamr; fi
fi
export SWEEP_DIR SHARDS DREAMR

# The sweep: every array task must run it with the same options (a shard with others is
# refused: sweep.json says what differs). By default the paper's 9 alphas x (4 HHP betas and
# the direct flight) x 200 episodes of 30 minutes on sf-north.
read -r -a SWEEP <<< "${SWEEP_ARGS:---network sf-north --minutes 30 --episodes 200 --methods hhp,direct}"
export SWEEP_ARGS="${SWEEP[*]}"

case "${1:-submit}" in
  submit)
    prepare=$(sbatch --parsable --job-name=dreamr-prepare "$0" prepare)
    shards=$(sbatch --parsable --dependency="afterok:$prepare" --array="0-$((SHARDS - 1))" \
      "$0" shard)
    report=$(sbatch --parsable --dependency="afterok:$shards" --job-name=dreamr-report \
      --cpus-per-task=1 "$0" report)
    echo "submitted: prepare $prepare, shards $shards (0-$((SHARDS - 1))), report $report"
    echo "results in $SWEEP_DIR, the report in $SWEEP_DIR/report"
    ;;
  prepare)
    # SUMO found or installed, the network built, every policy set solved, sweep.json written.
    "$DREAMR" sweep run "${SWEEP[@]}" --prepare-only --out "$SWEEP_DIR"
    ;;
  shard)
    # --shard auto: SLURM_ARRAY_TASK_ID of SLURM_ARRAY_TASK_COUNT (any --array=A-B[:S]);
    # --jobs: the CPUs Slurm gave the task (one SUMO per worker).
    exec "$DREAMR" sweep run "${SWEEP[@]}" --shard auto --jobs "${SLURM_CPUS_PER_TASK:-1}" \
      --out "$SWEEP_DIR"
    ;;
  report)
    # Every shard wrote into SWEEP_DIR, so merging it into itself writes results.jsonl (the
    # bytes of an unsharded run) and fails, naming what is missing, if a shard did not finish.
    "$DREAMR" sweep merge "$SWEEP_DIR" --out "$SWEEP_DIR"
    "$DREAMR" sweep report "$SWEEP_DIR" --out "$SWEEP_DIR/report"
    ;;
  *)
    echo "usage: $0 [submit|prepare|shard|report]" >&2
    exit 2
    ;;
esac
