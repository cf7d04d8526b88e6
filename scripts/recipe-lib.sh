# Sourced by the training recipes (scripts/things-street-model.sh, scripts/transfer-ablation.sh):
# rendering a set once and training `edge` joint resumably. Needs `bin` (the release binaries'
# folder), CROP, THREADS and DEVICE_ARGS (scripts/trainer-device.sh).

# synth DIR ARGS…: `s3m synth --out DIR ARGS…` unless DIR holds a complete set (.complete).
synth() {
  local dir=$1
  shift
  [ -f "$dir/.complete" ] || { $bin/s3m synth --out "$dir" "$@" && touch "$dir/.complete"; }
}

# train RUN STEPS DATA ARGS…: `edge` joint on the KITTI-layout set DATA/training for STEPS steps
# into RUN, lr LR (default 2e-4), a checkpoint every 100 steps; a run that has one continues
# from it.
train() {
  local run=$1 steps=$2 data=$3
  shift 3
  if [ -f "$run/latest" ]; then
    RAYON_NUM_THREADS=$THREADS $bin/s3m-train train "${DEVICE_ARGS[@]}" --resume "$run"
  else
    RAYON_NUM_THREADS=$THREADS $bin/s3m-train train "${DEVICE_ARGS[@]}" --preset edge --task joint \
      --data "$data/training" --format kitti2015 --steps "$steps" --crop "$CROP" --lr "${LR:-2e-4}" \
      --out "$run" --checkpoint-every 100 "$@"
  fi
}
