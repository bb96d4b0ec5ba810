#!/usr/bin/env bash
# Calibration check of the absorption peak k of the reference phosphor (SPEC §3).
#
# SPEC §3 asks for the peak of k(λ) of the particles in data/scenes/white-led.toml
# to be "calibrated so the d minimum falls near 12 %" (d = deviation from white of
# the central zone, `center.d` in metrics.json; finding 4). This script redoes the
# check: for each peak k it runs the reference sweep (pipelines/sweep.mk, `make
# sweep`) on a copy of the scene with that k, and prints the optimum that `stokes
# report` fits (weighted parabola through the 5 runs around the smallest d,
# optimum.json) with its standard error and d at the minimum.
#
# How the value was found (2026-12-14, stokes 0.1.0, poly mode, 1 thread, seed 1,
# 4 6 … 20 % unless noted; "fine" = 8 9 … 16 %):
#   k = 2e-4 (old value): d falls monotonically to 0.96 at 20 %, minimum beyond the sweep
#   k = 8e-4    30 k photons/run: optimum 16.7 %,  d_min 0.21
#   k = 1.6e-3  30 k:             optimum 12.8 %,  d_min 0.25
#   k = 2.2e-3  30 k:             optimum 11.7 %,  d_min 0.34
#   k = 2.0e-3  30 k / 50 k:      12.0 % / 12.0 %;  fine 50 k: 11.5 %
#   k = 1.9e-3  30 k / 50 k:      12.3 % / 12.3 %;  seeds 2, 3 (50 k): 12.3 %, 12.3 %;
#                                 fine 50 k: 11.9 %;  d_min 0.24–0.27
#   k = 1.8e-3  50 k:             12.4 %;          fine 50 k: 12.0 %
# (the optimum moves roughly as k^-0.4.) Chosen: k = 1.9e-3, centred between the
# 2 %-grid fit (12.3 %) and the 1 %-grid fit (11.9 %). The fit's quoted standard
# error (±0.02–0.05 %) is statistical only: d has a near-V-shaped minimum, so the
# parabola's optimum depends on the grid by ~0.4 %, more than the photon noise.
#
# Usage (from anywhere; the sweep runs from the repository root):
#   pipelines/calibrate_k.sh                  check the k that is in the scene
#   pipelines/calibrate_k.sh 1.6e-3 1.9e-3    one sweep per k (a search by hand)
# Environment:
#   SCENE=data/scenes/white-led.toml  (or white-led-kasha.toml; its CSVs are copied too)
#   CONCENTRATIONS="4 6 8 10 12 14 16 18 20"   PHOTONS=50000   THREADS=1   SEED=1
#   OUT=out/calibrate_k       results: $OUT/<scene name>-k<K>/{scene,sweep}/ (report in sweep/report)
#   TARGET=0.12 TOL=0.01      exit status 1 if any fitted optimum is outside TARGET ± TOL
#   NO_BUILD=1                do not let make rebuild the workspace (use the built binary)
#   STOKES=…                  the stokes binary [target/release/stokes]
# Cost on the 2-core machine (1 thread, 2026-12-14): ~55–60 s per k at 50 k photons/run.
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
SCENE=${SCENE:-data/scenes/white-led.toml}
CONCENTRATIONS=${CONCENTRATIONS:-4 6 8 10 12 14 16 18 20}
PHOTONS=${PHOTONS:-50000}
THREADS=${THREADS:-1}
SEED=${SEED:-1}
OUT=${OUT:-out/calibrate_k}
TARGET=${TARGET:-0.12}
TOL=${TOL:-0.01}
STOKES=${STOKES:-$ROOT/target/release/stokes}

[ -f "$SCENE" ] || { echo "calibrate_k.sh: scene $SCENE not found (set SCENE=…)" >&2; exit 2; }
# The particles' k line of the scene: `k = { gaussian = { …, peak = <K>, … } }`.
scene_k() { awk 'match($0, /^k = .*peak = [0-9.eE+-]+/) { s = substr($0, RSTART, RLENGTH); sub(/.*peak = /, "", s); print s; exit }' "$1"; }
if [ $# -eq 0 ]; then
  K0=$(scene_k "$SCENE")
  [ -n "$K0" ] || { echo "calibrate_k.sh: no 'k = { gaussian = { … peak = … } }' line in $SCENE" >&2; exit 2; }
  set -- "$K0"
fi

MAKE_FLAGS=(--no-print-directory)
[ -n "${NO_BUILD:-}" ] && MAKE_FLAGS+=(-o build)
name=$(basename "$SCENE" .toml)
summary=()
status=0
for K in "$@"; do
  dir="$OUT/$name-k$K"
  mkdir -p "$dir/scene"
  cp "$(dirname "$SCENE")"/*.csv "$dir/scene/" 2>/dev/null || true
  # Write the copy with peak = K (temp + rename, so an interrupted run leaves no half file).
  awk -v k="$K" '/^k = .*peak = / { sub(/peak = [0-9.eE+-]+/, "peak = " k) } { print }' "$SCENE" > "$dir/scene/$name.toml.tmp"
  mv "$dir/scene/$name.toml.tmp" "$dir/scene/$name.toml"
  [ "$(scene_k "$dir/scene/$name.toml")" = "$K" ] || { echo "calibrate_k.sh: could not set peak = $K in the copy of $SCENE" >&2; exit 2; }
  echo "== k = $K: $name, concentrations $CONCENTRATIONS %, $PHOTONS photons/run, $THREADS thread(s), seed $SEED"
  start=$(date +%s)
  make "${MAKE_FLAGS[@]}" sweep STOKES="$STOKES" SCENE="$dir/scene/$name.toml" \
    CONCENTRATIONS="$CONCENTRATIONS" PHOTONS="$PHOTONS" THREADS="$THREADS" \
    TRACE_FLAGS="--seed $SEED" OUT="$dir/sweep"
  wall=$(( $(date +%s) - start ))
  line=$(python3 - "$dir/sweep/report/optimum.json" "$K" "$wall" "$TARGET" "$TOL" <<'EOF'
import json, sys
path, k, wall, target, tol = sys.argv[1:6]
doc = json.load(open(path))
fit = doc.get("fit")
if not fit:
    print(f"k = {k}: no fitted optimum ({doc.get('error')})  [{wall} s]")
    sys.exit(1)
x, se, y, yse = fit["x_opt"], fit["x_opt_stderr"], fit["y_opt"], fit["y_opt_stderr"]
ok = fit.get("inside", True) and abs(x - float(target)) <= float(tol)
print(f"k = {k}: optimum {100*x:.2f} ± {100*se:.2f} % by volume, d_min = {y:.3f} ± {yse:.3f}"
      f"  (fit through {', '.join(f'{100*v:g}' for v in fit['fit_x'])} %)  [{wall} s]"
      f"  {'within' if ok else 'OUTSIDE'} {100*float(target):g} ± {100*float(tol):g} %")
sys.exit(0 if ok else 1)
EOF
) || status=1
  summary+=("$line")
done
echo
echo "== calibration of the peak k of $name (reports: $OUT/$name-k<K>/sweep/report/optimum.json)"
printf '%s\n' "${summary[@]}"
exit $status
