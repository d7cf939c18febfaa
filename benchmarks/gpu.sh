#!/usr/bin/env bash
# GPU check for a lent device machine: installs from wheels, then runs the
# LBM benchmark on CUDA, a GPU smoke test of the solver and the detect+track
# benchmark on CUDA, in one go. Not yet run on a GPU (no device lent so far).
#   bash benchmarks/gpu.sh            (writes results to $OUT or ./gpu-results)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-gpu-results}
mkdir -p "$OUT"
python3 -m venv /tmp/gpuvenv
/tmp/gpuvenv/bin/pip install -q taichi numpy scipy h5py tqdm matplotlib pytest
/tmp/gpuvenv/bin/pip install -q --no-deps -e .
nvidia-smi --query-gpu=name,memory.total --format=csv | tee "$OUT/gpu.txt"
# benchmark, then a smoke test (static droplet: mass drift and spurious currents on CUDA)
timeout 240 /tmp/gpuvenv/bin/python -m benchmarks.lbm --arch cuda --steps 500 --json \
  | tee "$OUT/lbm_cuda.txt"
timeout 120 /tmp/gpuvenv/bin/python - <<'PY' | tee "$OUT/smoke.txt"
import numpy as np
from lbm.parameters import FluidParameters
from lbm.phase_field import tanh_disks
from lbm.solver import ColorGradientSolver
s = ColorGradientSolver((128, 128), FluidParameters(A=0.01, A_h=0.02), arch="cuda")
s.set_state(tanh_disks((128, 128), [(64, 64)], [20], width=2.0))
m0 = s.colour_masses(); s.step(2000); m1 = s.colour_masses()
print("arch", s.arch, "mass drift", [(b - a) / a for a, b in zip(m0, m1)], "umax", s.check_stability())
PY
# detect+track on the GPU from the frames on disk (carry runs/*/frames.h5 to the device machine);
# batched torch inference on CUDA, the embedder on CUDA too
/tmp/gpuvenv/bin/pip install -q torch onnx onnxruntime imageio-ffmpeg opencv-python-headless pillow
/tmp/gpuvenv/bin/pip install -q --no-deps trackeval==1.3.0
if [ -f runs/simple_channel/frames.h5 ] && [ -f runs/tapered_channel/frames.h5 ]; then
  timeout 240 /tmp/gpuvenv/bin/python -m benchmarks.pipeline --backend torch --arch cuda --json \
    | tee "$OUT/pipeline_cuda.txt"
fi
