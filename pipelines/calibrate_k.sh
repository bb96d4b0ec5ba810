#!/usr/bin/env bash
# Calibration check of the absorption peak k of the reference phosphor (physics §3).
#
# physics §3 asks for the peak of k(λ) of the particles in data/scenes/white-led.toml
# to be "calibrated so the d minimum falls near 12 %" (d = deviation from white of
# the central zone, `center.d` in metrics.json; finding 4). This script redoes the
# check: for each peak k it runs the reference sweep (pipelines/sweep.mk, `make
# sweep`) on a copy of the scene with that k, and prints the optimum that `stokes
# report` fits (weighted parabola through the 5 runs around the smallest d,
# optimum.json) with its standard error and d at the minimum.
#
# How the value was found (2026-12-14, stokes 0.1.0, 1 thread, seed 1). Optimum =
# the fitted x_opt of optimum.json, in % by volume, on three grids: "2 %" = 4 6 … 20
# (the reference sweep's spacing), "1 %" = 8 9 … 16, "0.5 %" = 10 10.5 … 14.
#   k        photons/run, mode        2 % grid   1 % grid   0.5 % grid   d_min (fit, per grid)
#   2e-4     (old value)              d falls monotonically to 0.96 at 20 %: no minimum
#   8e-4     30 k poly                16.7                               0.21
#   1.6e-3   30 k poly                12.8                               0.25
#   2.2e-3   30 k poly                11.7                               0.34
#   2.0e-3   30 k / 50 k poly         12.0/12.0  11.5                    0.28 / 0.26
#   2.0e-3   1 M mono                 12.06      11.53                   0.30 / 0.25
#   1.9e-3   50 k poly (seeds 1,2,3)  12.3 ×3    11.9                    0.24-0.27
#   1.9e-3   1 M mono                 12.25      11.85      11.68        0.28 / 0.25 / 0.23
#   1.8e-3   50 k poly                12.4       12.0                    0.25 / 0.23
#   1.8e-3   1 M mono                 12.39      12.04      11.94        0.27 / 0.24 / 0.23
#   1.8e-3   200 k poly                                     11.95        0.23
# The optimum moves roughly as k^-0.4. d has a near-V-shaped minimum, so the
# parabola through 5 runs depends on the grid (chi2/dof ~500 on the 2 % grid, ~0.05
# on the 0.5 % grid): the 0.5 % grid locates the minimum, the 2 % grid reads it
# ~0.45 % high. The quoted standard error (±0.01 %) is statistical only.
# Chosen: k = 1.8e-3 (minimum at 11.9 %; the reference 2 % sweep fits 12.4 %).
# The Kasha scene at the same k: minimum 12.2 % (0.5 % grid), d_min 0.148
# (2 % grid: 12.55 %), 1 M photons mono.
#
# Usage (from anywhere; the sweep runs from the repository root):
#   pipelines/calibrate_k.sh                  check the k that is in the scene
#   pipelines/calibrate_k.sh 1.6e-3 1.9e-3    one sweep per k (a search by hand)
# Environment:
#   SCENE=data/scenes/white-led.toml  (or white-led-kasha.toml; its CSVs are copied too)
#   CONCENTRATIONS="10 10.5 11 11.5 12 12.5 13 13.5 14"   (the reference grid: "4 6 8 … 20")
#   PHOTONS=1000000   THREADS=1   SEED=1
#   OUT=out/calibrate_k       results: $OUT/<scene name>-k<K>/{scene,sweep}/ (report in sweep/report)
#   MODE=poly|mono            transport mode [empty: the scene's run.mode / trace's default]
#   TARGET=0.12 TOL=0.01      exit status 1 if any fitted optimum is outside TARGET ± TOL
#   NO_BUILD=1                do not let make rebuild the workspace (use the built binary)
#   STOKES=…                  the stokes binary [target/release/stokes]
# Cost (2-core machine, 1 thread, 2026-12-14): ~40-50 s per k at 1 M photons/run in
# mono mode (trace's default), ~60 s at 50 k photons/run in poly mode.
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
SCENE=${SCENE:-data/scenes/white-led.toml}
CONCENTRATIONS=${CONCENTRATIONS:-10 10.5 11 11.5 12 12.5 13 13.5 14}
PHOTONS=${PHOTONS:-1000000}
THREADS=${THREADS:-1}
MODE=${MODE:-}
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
  echo "== k = $K: $name, concentrations $CONCENTRATIONS %, $PHOTONS photons/run, $THREADS thread(s), seed $SEED, mode ${MODE:-default}"
  start=$(date +%s)
  make "${MAKE_FLAGS[@]}" sweep STOKES="$STOKES" SCENE="$dir/scene/$name.toml" \
    CONCENTRATIONS="$CONCENTRATIONS" PHOTONS="$PHOTONS" THREADS="$THREADS" MODE="$MODE" \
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
