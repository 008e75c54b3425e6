#!/usr/bin/env bash
# Benchmark (issue 40): a task's learned generators against the lookup of their own training
# data, side by side at the protocol conditions (bench/solver_profiles.sh: SEEDS x SAMPLES, the
# protocol solver), with and without the Gauss-Newton projection of the guesses (option
# project), then candidate models (MODELS, each "GENERATOR=FILE", labelled by the file's stem,
# e.g. the retrieval-conditioned or v-prediction candidates of scripts/train-models.sh).
# Prints the tables; writes bench/results/<task>/learned_vs_lookup.txt (OUT_FILE overrides).
#   TASK (two_car)  SEEDS ("1 2 3")  SAMPLES (200)  PROJECT (3)  BUILD_DIR (build)
#   GENS (the generators of the first table, default "nearest cdm dm")
#   MODELS (e.g. "cdm=/work/runs/two_car/cdm-retrieval.h5 dm=/work/runs/two_car/dm-retrieval.h5")
# Run on a quiet machine: the times are wall-clock.
set -euo pipefail
cd "$(dirname "$0")/.."
task=${TASK:-two_car} project=${PROJECT:-3}
file=${OUT_FILE:-bench/results/$task/learned_vs_lookup.txt}
mkdir -p "$(dirname "$file")"
{
  echo "# TASK=$task GENS=\"${GENS:-nearest cdm dm}\" SEEDS=\"${SEEDS:-1 2 3}\" SAMPLES=${SAMPLES:-200} PROJECT=$project MODELS=\"${MODELS:-}\" bench/learned_vs_lookup.sh"
  TASK=$task GENERATORS="${GENS:-nearest cdm dm}" VARIANTS=$'plain:\nproject: g:project='"$project" \
    bash bench/solver_profiles.sh
  for m in ${MODELS:-}; do
    g=${m%%=*} f=${m#*=} stem=$(basename "${m#*=}" .h5)  # the setting's label: the file's stem
    TASK=$task GENERATORS="$g" VARIANTS="$stem: g:model=$f"$'\n'"$stem-project: g:model=$f g:project=$project" \
      bash bench/solver_profiles.sh
  done
} | tee "$file"
