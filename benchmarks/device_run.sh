#!/usr/bin/env bash
# Second of two device calls: assemble Warp from the carried parts, then run the CUDA checks, the benchmark and
# Nsight Compute. Usage on the device machine (repo root): bash benchmarks/device_run.sh
set -u
cp .devwhl/y/so_ab /tmp/
cat /tmp/so_aa /tmp/so_ab | xz -d > /tmp/warp.so
mkdir -p /tmp/site && tar xJf .devwhl/y/rest.tar.xz -C /tmp/site && mv /tmp/warp.so /tmp/site/warp/bin/warp.so
python3 -m pip install -q --no-index --no-deps --no-compile --target /tmp/site .devwhl/y/wheels/*.whl
mkdir -p /tmp/site/fleetins && ln -sf "$PWD/engine" "$PWD/kernels" "$PWD/reports" "$PWD/scenarios" /tmp/site/fleetins/
export PYTHONPATH=/tmp/site PYTHONUNBUFFERED=1 WARP_CACHE_PATH=/tmp/warpcache
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
nvidia-smi --query-gpu=name,memory.total,clocks.max.sm --format=csv | tee "$OUT/gpu.txt"
python3 benchmarks/gpu_check.py 2>&1 | tee "$OUT/gpu_check.log"
[ -n "${FAST:-}" ] && exit 0
timeout 90 ncu --kernel-name regex:fleet_advance --launch-count 2 --metrics \
sm__pipe_fp64_cycles_active.avg.pct_of_peak_sustained_active,launch__registers_per_thread,\
sm__warps_active.avg.pct_of_peak_sustained_active,gpu__time_duration.sum,launch__occupancy_limit_registers \
python3 benchmarks/ncu_target.py 2>&1 | tee "$OUT/ncu.log" | tail -40
python3 -m fleetins.engine.cli bench --device cuda:0 --json --sizes 131072,262144 --duration 10 2>&1 | tee "$OUT/bench.log"
python3 -m pytest -q -p no:cacheprovider tests/test_rng.py tests/test_engine.py -k "cuda" 2>&1 | tail -15 | tee "$OUT/pytest.log"
