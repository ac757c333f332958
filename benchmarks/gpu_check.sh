#!/usr/bin/env bash
# The prepared GPU check of the MJX backend (issue 17): one script, under 8 minutes on one GPU, installs
# nothing (it needs a venv with the [mjx] extra and jax's CUDA plugin of the pinned jax already in it).
#
#   benchmarks/gpu_check.sh              # on a GPU machine
#   benchmarks/gpu_check.sh --cpu-smoke  # the same stages on JAX's CPU device with tiny sizes (a dry run)
#   PY=/path/to/python benchmarks/gpu_check.sh   # another interpreter (default .venv/bin/python, else python)
#
# 1. equivalence: tests/test_sim_mjx.py (MJX vs MuJoCo CPU from the same states and controls) on the device;
# 2. throughput: benchmarks/mjx_throughput.py, MJX against CPU MuJoCo in the same run (env-steps/s);
# 3. training: a short `rpgkit train experts --sim mjx` and the same with `--sim cpu`, env-steps/s from
#    metrics.csv (median over the iterations after the first, which compiles).
# Every stage has its own time limit (they add up to 7.5 minutes) and a failing stage does not stop the
# next; the last lines summarize. Compiled programs go to a JAX cache in the work folder, so stage 3
# reuses stage 2's compile.
set -uo pipefail
cd "$(dirname "$0")/.."
export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}"  # this tree's rpgkit, whatever the venv points at
PY=${PY:-.venv/bin/python}
[ -x "$PY" ] || PY=python
SMOKE=0
[ "${1:-}" = "--cpu-smoke" ] && SMOKE=1

WORK=$(mktemp -d -t rpgkit-gpu-check.XXXXXX)
export JAX_COMPILATION_CACHE_DIR="$WORK/jax-cache" JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS=0
export RPGKIT_DATA=${RPGKIT_DATA:-$(cd .. && pwd)/shared/data} MUJOCO_GL=${MUJOCO_GL:-egl}
export PIP_NO_INDEX=1  # nothing below installs; make sure nothing could
if [ $SMOKE = 1 ]; then
  export JAX_PLATFORMS=cpu XLA_FLAGS=${XLA_FLAGS:---xla_backend_optimization_level=0}
  DEVICE=cpu WORLDS="8" STEPS=3 REPEATS=1 TRAIN_ENVS=8 TRAIN_ITERS=3 CPU_ITERS=3
  TRAIN_CFG="ppo: {actor_hidden_dims: [32, 32], critic_hidden_dims: [32, 32], num_steps_per_env: 4}"
  T_EQ=1800 T_TP=1200 T_MJX=900 T_CPU=600  # a shared 2-core CPU compiles for many minutes
else
  export XLA_FLAGS=${XLA_FLAGS:-}  # set (even empty): tests/conftest.py would pick the cheap CPU codegen
  DEVICE=cuda WORLDS="1024 4096" STEPS=50 REPEATS=3 TRAIN_ENVS=4096 TRAIN_ITERS=5 CPU_ITERS=3
  TRAIN_CFG="ppo: {num_mini_batches: 4}"
  T_EQ=140 T_TP=170 T_MJX=90 T_CPU=50
fi
export RPGKIT_MJX_DEVICE=$DEVICE
START=$(date +%s)
FAILED=()
stage() { echo; echo "== [$(( $(date +%s) - START )) s] $*"; }
check() {  # check NAME STATUS: remember a failed stage (124: its time limit)
  if [ "$2" != 0 ]; then
    FAILED+=("$1 (exit $2$([ "$2" = 124 ] && echo ', time limit'))"); echo "-- $1 FAILED (exit $2)"
  fi
}

stage "machine"
uptime
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader 2>/dev/null || echo "no nvidia-smi"
"$PY" - "$DEVICE" <<'EOF'
import sys
import jax, mujoco, torch
print("jax", jax.__version__, jax.devices(), "| mujoco", mujoco.__version__, "| torch", torch.__version__,
      "cuda" if torch.cuda.is_available() else "cpu-only")
if sys.argv[1] == "cuda":
    try:
        jax.devices("gpu")
    except RuntimeError as e:
        sys.exit(f"JAX sees no GPU ({e}); the venv needs jax's CUDA plugin: pip install 'jax[cuda12]==0.10.2'")
    if not torch.cuda.is_available():
        sys.exit("torch sees no GPU; a CUDA build of torch is needed for --device cuda")
EOF
check "machine: JAX/torch on $DEVICE" $?

stage "1/3 equivalence: MJX vs MuJoCo CPU on $DEVICE (limit $T_EQ s)"
timeout $T_EQ "$PY" -m pytest -q -s -p no:cacheprovider tests/test_sim_mjx.py -k "matches_mujoco_cpu" 2>&1 \
  | grep -v "^$"
check "equivalence" "${PIPESTATUS[0]}"

stage "2/3 throughput: MJX vs CPU MuJoCo, worlds $WORLDS (limit $T_TP s)"
timeout $T_TP "$PY" benchmarks/mjx_throughput.py --device $DEVICE --worlds $WORLDS --steps $STEPS \
  --repeats $REPEATS --out "$WORK/mjx_throughput.json"
check "throughput" $?

stage "3/3 training: $TRAIN_ENVS worlds, --sim mjx ($TRAIN_ITERS iterations) vs --sim cpu ($CPU_ITERS)"
echo "$TRAIN_CFG" > "$WORK/train.yaml"
for SIM in mjx cpu; do
  if [ $SIM = mjx ]; then ITERS=$TRAIN_ITERS LIMIT=$T_MJX; else ITERS=$CPU_ITERS LIMIT=$T_CPU; fi
  timeout $LIMIT "$PY" -m rpgkit train experts --motions datasets/samples/punch_keyframed.npz \
    --out "$WORK/train_$SIM" --sim $SIM --device $DEVICE --num-envs $TRAIN_ENVS --iterations $ITERS \
    --config "$WORK/train.yaml" > "$WORK/train_$SIM.log" 2>&1
  status=$?
  [ -f "$WORK/train_$SIM/metrics.csv" ] && "$PY" - "$WORK/train_$SIM/metrics.csv" $SIM <<'EOF'
import csv, statistics, sys
rows = list(csv.DictReader(open(sys.argv[1])))
rates = [float(r["env_steps_per_s"]) for r in rows[1:]] or [float(rows[0]["env_steps_per_s"])]
print(f"training --sim {sys.argv[2]}: median {statistics.median(rates):.0f} env-steps/s over iterations 2..{len(rows)} "
      f"(first iteration {float(rows[0]['env_steps_per_s']):.0f}, includes compilation)")
EOF
  [ $status = 0 ] || tail -15 "$WORK/train_$SIM.log"
  check "training --sim $SIM" $status
done

stage "done in $(( $(date +%s) - START )) s (work folder $WORK)"
uptime
if [ ${#FAILED[@]} -gt 0 ]; then
  printf 'FAILED: %s\n' "${FAILED[@]}"
  exit 1
fi
echo "all stages passed"
