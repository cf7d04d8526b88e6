# Sourced by the training scripts: DEVICE (default flex: any `s3m-train --device` value) and the
# cargo feature that builds its backend (trainer/src/device.rs). Sets TRAINER_FEATURES for
# `cargo build` and DEVICE_ARGS for s3m-train; tch devices also get scripts/libtorch.sh's
# environment.
DEVICE=${DEVICE:-flex}
case "$DEVICE" in
    flex) feature= ;;
    tch-*) feature=tch; eval "$(bash "$(dirname "${BASH_SOURCE[0]}")/libtorch.sh")" ;;
    cuda*) feature=cuda ;;
    rocm*) feature=rocm ;;
    *) feature=${DEVICE%%:*} ;;
esac
TRAINER_FEATURES=(${feature:+--features "$feature"})
DEVICE_ARGS=(--device "$DEVICE")
