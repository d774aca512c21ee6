#!/usr/bin/env bash
# What a GPU gives, measured and written to docs/PERFORMANCE.md (needs CUDA; run from anywhere):
#   bash bench/gpu_check.sh            (PYTHON=... picks the interpreter, default .venv's; not yet run on a GPU)
# Each step is a module of bench/perf/, run with `python -m` from the repository root (the script cds there).
# 1. env steps/s at N = 4096 / 65536 / 262144 (mixed and random, sensor; section env-throughput-cuda-eager);
# 2. host syncs per env step, per collector batch and per update (section gpu-host-syncs);
# 3. training on mixed with the defaults on cuda and on cpu, 3 seeds each: wall s and frames to 97.5 % and the
#    total wall s of 100k frames, i.e. end-to-end frames/s (section time-to-solve-mixed-gpu);
# 4. training throughput on cuda against SB3 and the bare-torch loops, compiled too (section throughput-mixed-gpu:
#    the #17 target of >= 3x SB3, out of reach on the 2-core CPU, measured where it may not be).
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ -z "${PYTHON:-}" && -x .venv/bin/python ]]; then PYTHON=.venv/bin/python; fi  # make install's env
PY=${PYTHON:-python}
"$PY" -c "import sys, torch; sys.exit(0 if torch.cuda.is_available() else 'error: bench/gpu_check.sh needs a CUDA GPU (torch.cuda.is_available() is False)')"
"$PY" -c "import torch; print('GPU:', torch.cuda.get_device_name(), '| torch', torch.__version__)"
"$PY" -m bench.perf.env_throughput --device cuda --sizes 4096 65536 262144 --maps mixed random --observations sensor --steps 100
"$PY" -m bench.perf.gpu_sync
"$PY" -m bench.perf.time_to_solve --algos ppo fdppo --env mixed --seeds 0 1 2 --variant cuda device=cuda \
    --variant cpu device=cpu --section time-to-solve-mixed-gpu
"$PY" -m bench.perf.throughput --device cuda --compiled --rounds 2 --section throughput-mixed-gpu
echo "wrote the docs sections (docs/PERFORMANCE.md unless moved): env-throughput-cuda-eager, gpu-host-syncs, time-to-solve-mixed-gpu, throughput-mixed-gpu"
