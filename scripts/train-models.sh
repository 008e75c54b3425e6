#!/usr/bin/env bash
# Regenerates the shipped default models data/<task>/<generator>.h5 (dm, cdm, cvae-lstm for
# two_car, quadrotor and cr3bp) from the shipped datasets data/<task>/train.h5, with the exact
# commands we used. Each training checkpoints (MODEL.ckpt) and a rerun resumes where it stopped;
# MODEL.loss.csv / MODEL.loss.svg are the loss curves.
# Usage: scripts/train-models.sh [TASK:GENERATOR[:VARIANT] ...]   (default: the nine shipped)
#   VARIANT retrieval: the retrieval-conditioned x0-predicting candidates of issue 40
#   (docs/training.md), written to OUT_DIR/<task>/<generator>-retrieval.h5; VARIANT v: the
#   shipped commands with prediction=v, written to OUT_DIR/<task>/<generator>-v.h5; VARIANT
#   unet: the 1-D temporal U-Net denoiser (denoiser=unet), OUT_DIR/<task>/<generator>-unet.h5.
#   QUEUES (default 2): trainings run in this many parallel queues, each with
#   THREADS (default: cores / QUEUES) LibTorch threads.   DSRUN (default build/dsrun)
#   OUT_DIR (default data): where the models go.
set -euo pipefail
cd "$(dirname "$0")/.."
dsrun=${DSRUN:-build/dsrun}
out=${OUT_DIR:-data}
queues=${QUEUES:-2}
threads=${THREADS:-$(( $(nproc) / queues > 0 ? $(nproc) / queues : 1 ))}
models=("$@")
[ ${#models[@]} -gt 0 ] || models=(two_car:dm two_car:cdm quadrotor:dm cr3bp:dm cr3bp:cvae-lstm
  two_car:cvae-lstm quadrotor:cvae-lstm quadrotor:cdm cr3bp:cdm)

train() {  # TASK GENERATOR [VARIANT]: the exact command for one model
  local task=$1 gen=$2 variant=${3:-} args=() file=$2
  case $task:$gen${variant:+:$variant} in
    # Retrieval-conditioned denoisers (issue 40): the denoiser also sees a nearby training
    # condition's optimum and predicts x0 of the residual from it; two_car and quadrotor at the
    # updates of the shipped model, cr3bp at 150 of its 250 epochs
    # (bench/results/<task>/precision.txt and learned_vs_lookup.txt compare them).
    # v-prediction candidates (issue 40): the shipped models' commands with prediction=v, which
    # bench/results/two_car/prediction_ablation.txt found as precise as eps at low noise and as
    # x0 from pure noise; written to OUT_DIR/<task>/<generator>-v.h5.
    two_car:dm:v | two_car:cdm:v) args=(--epochs 150 --generator-opt prediction=v) ;;
    quadrotor:dm:v | quadrotor:cdm:v) args=(--epochs 300 --generator-opt prediction=v) ;;
    cr3bp:dm:v | cr3bp:cdm:v) args=(--epochs 250 --generator-opt hidden=512 --generator-opt prediction=v) ;;
    # U-Net candidates (issue 40, denoiser=unet): a 1-D temporal U-Net of 32 x (1, 2, 2)
    # channels over the task's steps, prediction=v; 40 epochs of two_car (the U-Net learns
    # about 10 MLP epochs' worth per epoch at twice the time:
    # bench/results/two_car/denoisers.txt); written to OUT_DIR/<task>/<generator>-unet.h5.
    two_car:dm:unet | two_car:cdm:unet)
      args=(--epochs 40 --generator-opt denoiser=unet --generator-opt prediction=v
        --generator-opt unet_width=32 --generator-opt unet_mults=1,2,2) ;;
    two_car:dm:retrieval | two_car:cdm:retrieval)
      args=(--epochs 150 --generator-opt retrieval=on --generator-opt prediction=x0) ;;
    cr3bp:dm:retrieval | cr3bp:cdm:retrieval)
      args=(--epochs 150 --generator-opt hidden=512 --generator-opt retrieval=on
        --generator-opt prediction=x0) ;;
    quadrotor:dm:retrieval | quadrotor:cdm:retrieval)
      args=(--epochs 300 --generator-opt retrieval=on --generator-opt prediction=x0) ;;
    # two_car: the at-scale collection (uniform shard 0 + the 32 two_car:b1 shards, --assemble
    # two_car: 113956 optima). 150 epochs of 401 updates (batch 256, 90% of the rows): 60k
    # updates, 2.1x the 600 epochs of 47 on the 13276 optima before; width 256 x 3 as there.
    # prediction=v (the :v variant's command): over 3 seeds x 200 it beat the eps models on
    # iterations, raw V and Vendi (bench/results/two_car/cdm_v.txt, denoisers.txt).
    two_car:dm | two_car:cdm) args=(--epochs 150 --generator-opt prediction=v) ;;
    # 12 epochs of 401 updates: 1.7x the updates of the 60 epochs of 47 before.
    two_car:cvae-lstm) args=(--epochs 12) ;;
    # quadrotor: the at-scale collection (51274 optima, --assemble quadrotor). 300 epochs of 181
    # updates (batch 256): 54k updates, twice those of the 12612-optimum trial that met the raw-V
    # targets (bench/results/quadrotor/models_12612.txt: 600 epochs of 45); width 256 x 3 as there.
    quadrotor:dm | quadrotor:cdm) args=(--epochs 300) ;;
    # 10 epochs of 181 updates: 2.4x the updates of the 40 epochs of 19 on the 5419 before.
    quadrotor:cvae-lstm) args=(--epochs 10) ;;
    # cr3bp: the at-scale collection's shards (data/cr3bp/collection, --assemble). dm and cdm
    # at the same batch (256) and epochs, so the same number of updates; the cdm from scratch,
    # its V from the task plugin itself (violation_source=task, the default: the adaptive
    # integrator the solver sees). Width 512 x 3 blocks: bench/results/cr3bp/architectures.txt
    # (raw V 2.65 against 2.85 for 256 x 3). 250 epochs of 76 updates on the 21446 optima:
    # 1.9x the updates of the 600 epochs of 17 on the 4816 before.
    cr3bp:dm | cr3bp:cdm) args=(--epochs 250 --generator-opt hidden=512) ;;
    cr3bp:cvae-lstm) args=(--epochs 100) ;;
    *) echo "train-models.sh: unknown model $task:$gen${variant:+:$variant}" >&2; return 2 ;;
  esac
  [ -z "$variant" ] || file=$gen-$variant
  mkdir -p "$out/$task"
  "$dsrun" train --task "$task" --generator "$gen" --data "data/$task/train.h5" \
    --out "$out/$task/$file.h5" --seed 1 --threads "$threads" "${args[@]}"
}

pids=()
for ((q = 0; q < queues; ++q)); do
  (
    for ((i = q; i < ${#models[@]}; i += queues)); do
      m=${models[i]}
      IFS=: read -r task gen variant <<< "$m"
      echo "== queue $q: $task $gen${variant:+ $variant} ($(date -u +%H:%M:%S))"
      start=$(date +%s)
      train "$task" "$gen" "$variant"
      echo "== queue $q: $task $gen${variant:+ $variant} done in $(( $(date +%s) - start )) s"
    done
  ) &
  pids+=($!)
done
rc=0
for p in "${pids[@]}"; do wait "$p" || rc=1; done
exit $rc
