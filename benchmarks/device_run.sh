#!/usr/bin/env bash
# Second of two device calls: assemble Warp from the carried parts, then run the CUDA checks, the benchmark and
# Nsight Compute. Usage on the device machine (repo root), after a first call that left /tmp/so_aa:
#   bash benchmarks/device_run.sh            (STAGE=check,ncu,... runs only those of: check ncu variants test bench full)
set -u
export PYTHONPATH=/tmp/site PYTHONUNBUFFERED=1 WARP_CACHE_PATH=/tmp/warpcache
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
STAGE=${STAGE:-all}
t0=$(date +%s)
stamp() { echo "[device_run +$(( $(date +%s) - t0 ))s] $*"; }
if [ ! -f /tmp/site/warp/bin/warp.so ]; then
  cp .devwhl/y/so_ab /tmp/
  cat /tmp/so_aa /tmp/so_ab | xz -d > /tmp/warp.so
  mkdir -p /tmp/site && tar xJf .devwhl/y/rest.tar.xz -C /tmp/site && mv /tmp/warp.so /tmp/site/warp/bin/warp.so
  # the image has pytest, pyyaml, packaging, typing_extensions: carry only the Zarr stack
  python3 -m pip install -q --no-index --no-deps --no-compile --target /tmp/site \
    .devwhl/y/wheels/zarr-*.whl .devwhl/y/wheels/numcodecs-*.whl .devwhl/y/wheels/donfig-*.whl \
    .devwhl/y/wheels/google_crc32c-*.whl
fi
mkdir -p /tmp/site/fleetins
for d in engine kernels reports scenarios; do rm -f /tmp/site/fleetins/$d; ln -s "$PWD/$d" /tmp/site/fleetins/$d; done
stamp setup done
nvidia-smi --query-gpu=name,memory.total,clocks.max.sm,driver_version --format=csv | tee "$OUT/gpu.txt"
python3 -c "import warp as wp; wp.init(); print('warp', wp.__version__, wp.get_cuda_devices())" | tee -a "$OUT/gpu.txt"
run_stage() { [ "$STAGE" = all ] || [[ ",$STAGE," == *",$1,"* ]]; }
if run_stage check; then
  FAST=1 python3 benchmarks/gpu_check.py 2>&1 | tee "$OUT/gpu_check.log"; stamp check done
fi
if run_stage ncu; then   # the goal's counters first (cheap), the full sections at the end
  timeout 150 ncu --kernel-name regex:fleet_advance --launch-count 2 --section SpeedOfLight --section Occupancy \
    --section LaunchStats --metrics sm__pipe_fp64_cycles_active.avg.pct_of_peak_sustained_active,smsp__inst_executed.sum \
    python3 benchmarks/ncu_target.py 2>&1 | tee "$OUT/ncu.log" | grep -v "^==PROF==" | tail -40
  stamp ncu done
fi
if run_stage variants; then
  timeout 200 python3 benchmarks/gpu_variants.py 2>&1 | tee "$OUT/variants.log"; stamp variants done
fi
if run_stage test; then
  timeout 200 python3 -m pytest -q -p no:cacheprovider tests/test_rng.py tests/test_engine.py -k "cuda" 2>&1 \
    | tail -15 | tee "$OUT/pytest.log"
  stamp test done
fi
if run_stage bench; then
  timeout 200 python3 -m fleetins.engine.cli bench --device cuda:0 --json --sizes 131072,262144 --duration 10 2>&1 \
    | tee "$OUT/bench.log"
  stamp bench done
fi
if run_stage full; then
  timeout 200 ncu --kernel-name regex:fleet_advance --launch-count 2 --set full --import-source no \
    -f -o "$OUT/fleet" python3 benchmarks/ncu_target.py > "$OUT/ncu_run.log" 2>&1
  ncu --import "$OUT/fleet.ncu-rep" --page details > "$OUT/ncu_full.txt" 2>&1
  stamp full done
fi
