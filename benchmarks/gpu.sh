#!/usr/bin/env bash
# GPU check for a lent device machine, in one go: installs from wheels into a fresh venv, then
# runs the LBM benchmark on CUDA, a smoke test of the solver (a static droplet: mass drift and
# spurious currents), the detect+track benchmark on CUDA (when runs/*/frames.h5 were carried
# along) and a two-point sweep on the GPU. Not yet run on a GPU (no device lent so far).
#
#   bash benchmarks/gpu.sh           GPU mode (writes results to $OUT, default ./gpu-results)
#   bash benchmarks/gpu.sh --cpu     CPU mode: the same steps, tiny sizes, arch cpu, with the
#                                    current python (PYTHON=...; no install): the test suite runs
#                                    it so the script cannot rot before a device is lent
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-gpu-results}
mkdir -p "$OUT"

if [ "${1:-}" = "--cpu" ]; then
  ARCH=cpu
  PY=${PYTHON:-python3}
  LBM_ARGS=(--steps 10 --repeats 1)
  SMOKE_N=64
  SMOKE_STEPS=100
  SWEEP_QUICK=true
  SWEEP_WORKERS=2
  echo "cpu mode" > "$OUT/gpu.txt"
else
  ARCH=cuda
  python3 -m venv /tmp/gpuvenv
  PY=/tmp/gpuvenv/bin/python
  /tmp/gpuvenv/bin/pip install -q torch onnx onnxruntime imageio-ffmpeg opencv-python-headless pillow
  /tmp/gpuvenv/bin/pip install -q -e .
  /tmp/gpuvenv/bin/pip install -q --no-deps trackeval==1.3.0
  LBM_ARGS=(--steps 500)
  SMOKE_N=128
  SMOKE_STEPS=2000
  SWEEP_QUICK=false
  SWEEP_WORKERS=1  # one point at a time on the one GPU
  nvidia-smi --query-gpu=name,memory.total --format=csv | tee "$OUT/gpu.txt"
fi

# 1. the solver benchmark (the three workloads, with the BGK peer and the copy bandwidth)
timeout 600 "$PY" -m benchmarks.lbm --arch "$ARCH" "${LBM_ARGS[@]}" --json | tee "$OUT/lbm_$ARCH.txt"

# 2. smoke test: one static droplet; mass of each colour and the largest velocity after the run
timeout 300 "$PY" - "$ARCH" "$SMOKE_N" "$SMOKE_STEPS" <<'PY' | tee "$OUT/smoke.txt"
import json, sys
from lbm.parameters import FluidParameters
from lbm.phase_field import tanh_disks
from lbm.solver import ColorGradientSolver
arch, n, steps = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
s = ColorGradientSolver((n, n), FluidParameters(A=0.01, A_h=0.02), arch=arch)
s.set_state(tanh_disks((n, n), [(n / 2, n / 2)], [n / 6], width=2.0))
m0 = s.colour_masses(); s.step(steps); m1 = s.colour_masses()
print(json.dumps({"arch": s.arch, "steps": steps, "mass_drift": [(b - a) / a for a, b in zip(m0, m1)],
                  "umax": s.check_stability()}))
PY

# 3. detect+track on the device from the frames on disk (carry runs/*/frames.h5 along)
if [ -f runs/simple_channel/frames.h5 ] && [ -f runs/tapered_channel/frames.h5 ]; then
  timeout 300 "$PY" -m benchmarks.pipeline --backend torch --arch "$ARCH" --json | tee "$OUT/pipeline_$ARCH.txt"
fi

# 4. a two-point sweep on the device: every stage of a point, the solver on $ARCH
cat > "$OUT/sweep.toml" <<TOML
[sweep]
pipeline = "simple_channel"
quick = $SWEEP_QUICK
[fixed]
frames = 12
[grid]
u_inlet = [0.03, 0.04]
TOML
timeout 600 "$PY" -m pipelines.sweep "$OUT/sweep.toml" --out "$OUT/sweep" --arch "$ARCH" --workers "$SWEEP_WORKERS" --no-progress \
  | tee "$OUT/sweep.txt"
cp "$OUT/sweep/sweep.csv" "$OUT/sweep.csv"
