#!/usr/bin/env bash
# The s3m ECU image end to end (firmware-sim/README.md):
#   firmware-sim/run.sh [--model M] [--pairs DIR] [--size WxH] [--frames N] [--work DIR]
# 1. prepares frame files from a directory of stereo pairs (default: 2 `s3m synth` pairs at
#    96x64), cropped to WxH (default: the first pair's size);
# 2. runs `s3m infer` on each (cropped) pair: the reference files;
# 3. runs the host build of the image over the frames, decodes its defmt log, writes `s3m
#    infer`'s files from its results and compares them byte for byte;
# 4. builds the aarch64 image with M linked in (build.sh: installs the target and QEMU when it
#    can), runs it under qemu-system-aarch64 (virt, cortex-a53 or $S3M_ECU_CPU, semihosting, -icount shift=0:
#    the cycle count is the instruction count), and compares the same way; then a copy of the
#    image with one bit of its linked weights flipped must refuse to boot.
# S3M_ECU_PROFILE=1: the image logs every layer's instruction count (src/profile.rs), and this
# prints each stage's share and the 25 costliest layers (summed over the GRU iterations).
# S3M_ECU_PCPROF=1: QEMU runs with firmware-sim/pcprof's plugin (built with cc), and this
# prints the 30 functions that ran the most instructions (kernels and their overheads).
# The model defaults to a random tiny int8 one. int8 results must be identical; f32 ones
# within decision 18's tolerances of the host's. Exit 0 when everything that ran passed; a
# failed image build fails, and so (under CI=true) does an image that cannot be built or run.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
model="" pairs="" size="" frames=2 work=""
while [ $# -gt 0 ]; do
  case "$1" in
    --model) model=$(realpath "$2"); shift 2 ;;
    --pairs) pairs=$(realpath "$2"); shift 2 ;;
    --size) size=$2; shift 2 ;;
    --frames) frames=$2; shift 2 ;;
    --work) work=$2; shift 2 ;;
    *) echo "unknown argument $1" >&2; exit 2 ;;
  esac
done
work=$(realpath -m "${work:-$root/target/ecu-run}")
rm -rf "$work"; mkdir -p "$work"
cd "$root"

echo "== building the host tools (dev profile, the test build's selection: nothing rebuilds after it)"
. scripts/main-crates.sh
cargo test -q "${MAIN_CRATES[@]}" --no-run
CARGO_TARGET_DIR=target/ecu-host cargo test -q "${ECU_CRATES[@]}" --no-run
s3m=target/debug/s3m tool=target/debug/s3m-ecu-tool train=target/debug/s3m-train
ecu_host=target/ecu-host/debug/s3m-ecu-host ecu_log=target/ecu-host/debug/s3m-ecu-log

if [ -z "$model" ]; then
  model="$work/tiny-int8.safetensors"
  "$train" random --preset tiny --int8 --seed 1 --out "$model"
fi
if [ -z "$pairs" ]; then
  pairs="$work/pairs"
  "$s3m" synth --out "$pairs" --frames "$frames" --size 96x64 --seed 3 >/dev/null
fi
"$tool" prepare --pairs "$pairs" --out "$work/frames" --limit "$frames" ${size:+--size "$size"} | tee "$work/prepare.txt"
size=$(awk 'NR==1 {print $NF}' "$work/prepare.txt")
width=${size%x*} height=${size#*x}
echo "model $model, ${width}x${height}"

echo "== s3m infer (the reference)"
for left in "$work"/frames/*_left.png; do
  id=$(basename "$left" _left.png)
  "$s3m" infer --model "$model" --left "$left" --right "${left%_left.png}_right.png" --out "$work/infer/$id" >/dev/null
done

profile_summary() { # profile_summary LOG: the profile lines (`profile STAGE LAYER COUNT`) summed
  awk '$2 == "profile" { s[$3] += $5; l[$3 " " $4] += $5; t += $5 }
    END {
      printf "  profile: %.3f G instructions in the forward pass\n", t / 1e9
      for (k in s) printf "  stage %-12s %8.3f G %5.1f %%\n", k, s[k] / 1e9, 100 * s[k] / t | "sort -k3 -rn"
      close("sort -k3 -rn")
      for (k in l) { split(k, p, " "); printf "  layer %-12s %-40s %8.3f G %5.1f %%\n", p[1], p[2], l[k] / 1e9, 100 * l[k] / t | "sort -k4 -rn | head -25" }
    }' "$1"
}

verdict=0
compare() { # compare NAME DIR: every frame's files against s3m infer's
  local name=$1 dir=$2 all=1
  for ref in "$work"/infer/*/; do
    id=$(basename "$ref")
    if "$tool" compare "$ref" "$dir/$id" > "$dir/compare-$id.txt"; then
      echo "  $name frame $id: identical to s3m infer ($(grep -c identical "$dir/compare-$id.txt") files)"
    else
      all=0; echo "  $name frame $id: NOT identical to s3m infer:"; sed 's/^/    /' "$dir/compare-$id.txt"
    fi
  done
  [ $all = 1 ]
}

echo "== host build of the image"
mkdir -p "$work/host"
(cd "$work/frames" && "$root/$ecu_host" --weights "$model" --width "$width" --height "$height" \
   --results "$work/host/results.bin" --log "$work/host/defmt.bin") || echo "  host image exit status $?"
"$ecu_log" "$ecu_host" "$work/host/defmt.bin" | tee "$work/host/log.txt" | sed 's/^/  /'
# The boot line names the file's precision: "boot ok: weights N B crc32 X int8 joint ...".
precision=$(awk '/boot ok:/ {print $9}' "$work/host/log.txt")
"$tool" render --results "$work/host/results.bin" --model "$model" --frames "$work/frames" --out "$work/host" >/dev/null
compare host "$work/host" || verdict=1

echo "== aarch64 image under QEMU"
built=0; elf=$(bash firmware-sim/build.sh "$model" "$width" "$height" | tail -1) || built=$?
qemu_here=$(command -v qemu-system-aarch64 >/dev/null && echo yes || echo no)
. firmware-sim/image-decision.sh
decision=$(image_decision "$built" "$qemu_here")
case $decision in
  fail:*) echo "  FAILED: ${decision#fail: }"; verdict=1 ;;
  skip:*) echo "  SKIPPED: ${decision#skip: }" ;;
esac
if [ "$decision" = run ]; then
  size -A "$elf" | awk '$1 ~ /^\.(text|rodata|data|bss|stack)$/ {printf "  %-8s %10d B\n", $1, $2}'
  mem=${S3M_ECU_QEMU_MEM:-2G}
  plugin=()
  if [ "${S3M_ECU_PCPROF:-0}" = 1 ]; then
    cc -shared -fPIC -O2 -o "$work/pcprof.so" firmware-sim/pcprof/pcprof.c
    plugin=(-plugin "$work/pcprof.so,out=$work/qemu/pcprof.txt")
  fi
  qemu() { qemu-system-aarch64 -machine virt -cpu "${S3M_ECU_CPU:-cortex-a53}" -m "$mem" -nographic -nic none \
             -semihosting -icount shift=0 "${plugin[@]}" -kernel "$1"; }
  mkdir -p "$work/qemu"
  start=$(date +%s.%N)
  status=0; (cd "$work/frames" && qemu "$root/$elf") || status=$?
  end=$(date +%s.%N)
  mv "$work/frames/defmt.bin" "$work/frames/results.bin" "$work/qemu/" 2>/dev/null || true
  echo "  QEMU exit status $status, wall time $(awk "BEGIN {printf \"%.1f\", $end - $start}") s"
  "$ecu_log" "$elf" "$work/qemu/defmt.bin" >"$work/qemu/log.txt"
  grep -v ' profile ' "$work/qemu/log.txt" | sed 's/^/  /'
  [ "${S3M_ECU_PROFILE:-0}" != 1 ] || profile_summary "$work/qemu/log.txt"
  [ "${S3M_ECU_PCPROF:-0}" != 1 ] || python3 firmware-sim/pcprof/symbols.py "$elf" "$work/qemu/pcprof.txt" 30
  "$tool" render --results "$work/qemu/results.bin" --model "$model" --frames "$work/frames" --out "$work/qemu" >/dev/null
  if [ "$precision" = int8 ]; then
    compare qemu "$work/qemu" || verdict=1
  else
    compare qemu "$work/qemu" || echo "  (f32: the pictures may differ; the values must be within tolerance)"
  fi
  tolerance=$([ "$precision" = int8 ] || echo --f32)
  "$tool" diverge $tolerance "$work/host/results.bin" "$work/qemu/results.bin" \
    | sed 's/^/  qemu vs host: /' || verdict=1

  echo "== fault: one bit of the linked weights flipped"
  "$tool" flip --elf "$elf" --model "$model" --out "$work/s3m-ecu-flipped" | sed 's/^/  /'
  mkdir -p "$work/flip"; status=0
  (cd "$work/flip" && cp "$work/frames/frames.txt" . && plugin=() && qemu "$work/s3m-ecu-flipped") || status=$?
  "$ecu_log" "$elf" "$work/flip/defmt.bin" | sed 's/^/  /'
  if [ $status = 2 ] && [ ! -s "$work/flip/results.bin" ]; then
    echo "  refused to boot (exit status 2): as it must"
  else
    echo "  FAULT NOT CAUGHT (exit status $status)"; verdict=1
  fi
fi

if [ $verdict = 0 ]; then echo "run.sh: all results identical (or within tolerance)"; else echo "run.sh: RESULTS DIFFER"; fi
exit $verdict
