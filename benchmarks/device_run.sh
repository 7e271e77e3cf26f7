#!/usr/bin/env bash
# Second (and later) of the device calls: assemble Warp from the carried parts, then run the CUDA checks, the
# benchmarks and Nsight Compute. On the device machine (repo root), after a first call that left /tmp/so_aa:
#   STAGE=check,lean,bench bash benchmarks/device_run.sh
# Stages, in this order: compile coldbuild aotload check lean bench ncu test cudatest million split variants full (STAGE=all runs every
# one). Put compile first in every first call of a machine: a cold CUDA compile of the kernels outlasts the other
# stages' time limits (2026-12-15 15:38 UTC: check, bench and cudatest each timed out compiling, nothing measured).
# A later call on the same warm machine needs no carry: /tmp/site and the kernel cache are still there.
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
    .devwhl/y/wheels/google_crc32c-*.whl .devwhl/y/wheels/msgspec-*.whl
fi
if [ -d .devwhl/z ] && ! python3 -c "import cvxpy" 2>/dev/null; then   # the report's solvers (a later warm call)
  python3 -m pip install -q --no-index --no-deps --no-compile --target /tmp/site .devwhl/z/*.whl
  # cvxpy 1.9 needs numpy 2: carried in z/numpy, installed only over an older image numpy
  python3 -c "import numpy, sys; sys.exit(int(numpy.__version__.split('.')[0]) < 2)" \
    || python3 -m pip install -q --no-index --no-deps --no-compile --target /tmp/site .devwhl/z/numpy/*.whl
  python3 -c "import numpy, cvxpy; print('numpy', numpy.__version__, 'cvxpy', cvxpy.__version__, cvxpy.installed_solvers())"
fi
mkdir -p /tmp/site/fleetins
for d in engine kernels reports scenarios; do rm -f /tmp/site/fleetins/$d; ln -s "$PWD/$d" /tmp/site/fleetins/$d; done
stamp setup done
nvidia-smi --query-gpu=name,memory.total,clocks.max.sm,driver_version --format=csv | tee -a "$OUT/gpu.txt"
python3 -c "import warp as wp; wp.init(); print('warp', wp.__version__, wp.get_cuda_devices())" | tee -a "$OUT/gpu.txt"
run_stage() { [ "$STAGE" = all ] || [[ ",$STAGE," == *",$1,"* ]]; }
if run_stage compile; then   # every kernel module into the cache, 8 at a time (benchmarks/gpu_precompile.py)
  timeout ${T_COMPILE:-420} python3 benchmarks/gpu_precompile.py --jobs ${COMPILE_JOBS:-8} 2>&1 \
    | grep -v "^Module\|^Warp\|^   " | tee "$OUT/compile.log"; stamp compile done
fi
if run_stage coldbuild; then   # where a cold build spends its time, per module (benchmarks/cuda_build.py)
  timeout ${T_COLDBUILD:-540} python3 benchmarks/cuda_build.py stages --device cuda:0 --jobs ${COMPILE_JOBS:-16} \
    ${COLDBUILD_ARGS:-} 2>&1 | grep -v "^Module\|^Warp\|^   " | tee "$OUT/coldbuild.log"; stamp coldbuild done
fi
if run_stage aotload; then   # the CUBINs built without a GPU (cuda_build.py aot --cache .warp-aot), loaded
  timeout ${T_AOTLOAD:-120} python3 benchmarks/cuda_build.py load --device cuda:0 --cache .warp-aot --jobs 4 \
    2>&1 | grep -v "^Module\|^Warp\|^   " | tee "$OUT/aotload.log"; stamp aotload done
fi
if run_stage check; then   # CPU vs CUDA, chunking invariance on CUDA, kernel-only rates
  timeout ${T_CHECK:-150} python3 benchmarks/gpu_check.py 2>&1 | tee "$OUT/gpu_check.log"; stamp check done
fi
if run_stage lean; then
  timeout ${T_LEAN:-45} python3 benchmarks/lean_reference.py --device cuda:0 --ships 131072,262144,1048576 --steps 2000 2>&1 \
    | grep -v "^Module\|^Warp\|^   " | tee "$OUT/lean.log"; stamp lean done
fi
if run_stage bench; then   # full pipeline: kernels, transfers, store writes
  for truth in shared per-ship; do
    timeout ${T_BENCH:-80} python3 -m fleetins.engine.cli bench --device cuda:0 --json --truth $truth \
      --sizes ${BENCH_SIZES:-16384,131072,262144,1048576} --duration ${BENCH_DURATION:-10} 2>&1 | tee -a "$OUT/bench.log"
  done
  stamp bench done
fi
if run_stage ncu; then   # the goal's counters first (cheap), the full sections at the end
  timeout ${T_NCU:-120} ncu --kernel-name regex:fleet_advance --launch-count 2 --section SpeedOfLight --section Occupancy \
    --section LaunchStats --metrics sm__pipe_fp64_cycles_active.avg.pct_of_peak_sustained_active,smsp__inst_executed.sum \
    python3 benchmarks/ncu_target.py > "$OUT/ncu.log" 2>&1
  grep -v "^==PROF==" "$OUT/ncu.log" | grep -E "fleet_advance|fp64|Registers|Occupancy|Throughput|Local|Block Size|Waves" | head -40
  # the instruction mix that bounds the FP64 pipe: one FP64 warp instruction per 2 cycles per SMSP is 100% active,
  # so pipe active ~ 2 x (fp64 share of issued instructions) x (issue active); separate call: a metric this ncu
  # does not know fails only this one
  timeout ${T_NCU_MIX:-90} ncu --kernel-name regex:fleet_advance --launch-count 2 --metrics \
smsp__inst_executed.sum,smsp__inst_executed_pipe_fp64.sum,smsp__inst_executed_pipe_alu.sum,\
smsp__inst_executed_pipe_fma.sum,smsp__inst_executed_pipe_lsu.sum,smsp__inst_executed_pipe_xu.sum,\
smsp__issue_active.avg.pct_of_peak_sustained_active,sm__pipe_fp64_cycles_active.avg.pct_of_peak_sustained_active \
    python3 benchmarks/ncu_target.py > "$OUT/ncu_mix.log" 2>&1
  grep -v "^==PROF==" "$OUT/ncu_mix.log" | grep -E "fleet_advance|smsp__|sm__|ERR" | head -30
  stamp ncu done
fi
if run_stage test; then
  timeout ${T_TEST:-90} python3 -m pytest -q -p no:cacheprovider tests -k "cuda and not shipped_scenario" 2>&1 | tail -25 | tee "$OUT/pytest.log"
  stamp test done
fi
if run_stage cudatest; then   # every shipped scenario on CUDA against the CPU, with the measured differences
  timeout ${T_CUDATEST:-300} python3 -m pytest -q -s -p no:cacheprovider tests/test_cuda_scenarios.py 2>&1 \
    | grep -E "largest|passed|failed|Error|assert" | tail -40 | tee "$OUT/cudatest.log"
  stamp cudatest done
fi
if run_stage million; then   # a 1,000,000-ship seed-scenario run with its report, on one GPU
  ( while sleep 2; do nvidia-smi --query-gpu=memory.used --format=csv,noheader,nounits; done ) > "$OUT/gpumem.txt" &
  mon=$!
  # the seed case over its whole 1450 s; output every 10 s (at 1 s the store would be 348 GB before compression,
  # beyond the machine's 64 GiB disk)
  sed 's/^output_interval = "1 s"/output_interval = "10 s"/' scenarios/seed-paper.toml > /tmp/seed-paper-10s.toml
  grep -q '^output_interval = "10 s"' /tmp/seed-paper-10s.toml || { echo "million: could not set the output interval"; exit 1; }
  timeout ${T_MILLION:-540} python3 - <<'EOF' 2>&1 | tee "$OUT/million.log"
import resource, subprocess, sys, time
cmd = [sys.executable, "-m", "fleetins.engine.cli", "run", "/tmp/seed-paper-10s.toml", "--ships", "1000000",
       "--device", "cuda:0", "--out", "/tmp/million", "--quiet"]
t = time.perf_counter(); subprocess.run(cmd, check=False); run_s = time.perf_counter() - t
rss_run = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
t = time.perf_counter()
subprocess.run([sys.executable, "-m", "fleetins.engine.cli", "report", "/tmp/million"], check=False)
rep_s = time.perf_counter() - t
print(f"million: run {run_s:.1f} s, report {rep_s:.1f} s, peak host RSS of the children {resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024:.0f} MiB (run alone {rss_run:.0f} MiB)")
EOF
  kill $mon
  echo "peak GPU memory used (MiB): $(sort -n "$OUT/gpumem.txt" | tail -1)"
  du -sh /tmp/million /tmp/million/data.zarr 2>/dev/null
  ls -la /tmp/million/report 2>/dev/null; head -c 1500 /tmp/million/report/summary.txt 2>/dev/null
  stamp million done
fi
if run_stage split; then   # per-ship truth split from the navigation (two launches per time block) vs the fused kernel
  timeout ${T_SPLIT:-150} python3 benchmarks/gpu_split.py --ships ${SPLIT_SHIPS:-131072} --blocks 50,100,250 2>&1 \
    | grep -v "^Module\|^Warp\|^   " | tee "$OUT/split.log"; stamp split done
fi
if run_stage variants; then
  timeout 200 python3 benchmarks/gpu_variants.py 2>&1 | tee "$OUT/variants.log"; stamp variants done
fi
if run_stage full; then
  timeout 200 ncu --kernel-name regex:fleet_advance --launch-count 2 --set full --import-source no \
    -f -o "$OUT/fleet" python3 benchmarks/ncu_target.py > "$OUT/ncu_run.log" 2>&1
  ncu --import "$OUT/fleet.ncu-rep" --page details > "$OUT/ncu_full.txt" 2>&1
  stamp full done
fi
