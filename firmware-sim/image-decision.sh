# What run.sh does with the aarch64 image, given how it went (sourced by run.sh; its test is
# firmware-sim/tool/tests/image_decision.rs):
#   image_decision BUILD_STATUS QEMU   (BUILD_STATUS: build.sh's exit status; QEMU: yes|no)
# prints `run`, `skip: WHY` or `fail: WHY`. A build that fails is a failure everywhere. A target
# or a QEMU that cannot be installed is a skip on a user's machine and a failure under
# CI=true: CI must not pass on an ECU image it never built or ran.
image_decision() {
  local missing=""
  case $1 in
    0) [ "$2" = yes ] || missing="QEMU (qemu-system-aarch64) cannot be installed" ;;
    3) missing="the Rust target aarch64-unknown-none cannot be installed" ;;
    *) echo "fail: the aarch64 image does not build (build.sh exit status $1)"; return ;;
  esac
  if [ -z "$missing" ]; then
    echo run
  elif [ "${CI:-}" = true ]; then
    echo "fail: $missing, and CI=true requires the image under QEMU"
  else
    echo "skip: $missing here (see build.sh's messages)"
  fi
}
