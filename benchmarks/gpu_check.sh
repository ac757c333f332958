#!/usr/bin/env bash
# The prepared GPU check of the MJX backend (issue 17): under 8 minutes on one GPU, installs nothing.
#
#   benchmarks/gpu_check.sh              # on a GPU machine with the [mjx] extra and jax's CUDA plugin
#   benchmarks/gpu_check.sh --cpu-smoke  # the same stages on JAX's CPU device with tiny sizes (a dry run)
#
# 1. equivalence: tests/test_sim_mjx.py (MJX vs MuJoCo CPU from the same states and controls) on the device;
# 2. throughput: benchmarks/mjx_throughput.py, MJX against CPU MuJoCo in the same run (env-steps/s);
# 3. training: a short `rpgkit train experts --sim mjx` and the same with `--sim cpu`, env-steps/s from
#    metrics.csv (median over the iterations after the first, which compiles).
# Compiled programs go to a JAX cache in the work folder, so stage 3 reuses stage 2's compile.
set -euo pipefail
cd "$(dirname "$0")/.."
export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}"  # this tree's rpgkit, whatever the venv points at
PY=${PY:-.venv/bin/python}
[ -x "$PY" ] || PY=python
SMOKE=0
[ "${1:-}" = "--cpu-smoke" ] && SMOKE=1

WORK=$(mktemp -d -t rpgkit-gpu-check.XXXXXX)
export JAX_COMPILATION_CACHE_DIR="$WORK/jax-cache" JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS=0
export RPGKIT_DATA=${RPGKIT_DATA:-$(cd .. && pwd)/shared/data} MUJOCO_GL=${MUJOCO_GL:-egl}
if [ $SMOKE = 1 ]; then
  export JAX_PLATFORMS=cpu XLA_FLAGS=${XLA_FLAGS:---xla_backend_optimization_level=0}
  DEVICE=cpu WORLDS="8" STEPS=3 REPEATS=1 TRAIN_ENVS=8 TRAIN_ITERS=3
  TRAIN_CFG="ppo: {actor_hidden_dims: [32, 32], critic_hidden_dims: [32, 32], num_steps_per_env: 4}"
else
  export XLA_FLAGS=${XLA_FLAGS:-}  # set (even empty): tests/conftest.py would pick the cheap CPU codegen
  DEVICE=cuda WORLDS="1024 4096" STEPS=50 REPEATS=3 TRAIN_ENVS=4096 TRAIN_ITERS=5
  TRAIN_CFG="ppo: {num_mini_batches: 4}"
fi
export RPGKIT_MJX_DEVICE=$DEVICE
START=$(date +%s)
stage() { echo; echo "== [$(( $(date +%s) - START )) s] $*"; }

stage "machine"
uptime
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader 2>/dev/null || echo "no nvidia-smi"
"$PY" -c "import jax, mujoco; print('jax', jax.__version__, jax.devices(), '| mujoco', mujoco.__version__)"

stage "1/3 equivalence: MJX vs MuJoCo CPU on $DEVICE"
timeout 240 "$PY" -m pytest -q -p no:cacheprovider tests/test_sim_mjx.py -k "matches_mujoco_cpu"

stage "2/3 throughput: MJX vs CPU MuJoCo, worlds $WORLDS"
timeout 240 "$PY" benchmarks/mjx_throughput.py --device $DEVICE --worlds $WORLDS --steps $STEPS --repeats $REPEATS \
  --out "$WORK/mjx_throughput.json"

stage "3/3 training: $TRAIN_ITERS iterations, $TRAIN_ENVS worlds, --sim mjx vs --sim cpu"
echo "$TRAIN_CFG" > "$WORK/train.yaml"
for SIM in mjx cpu; do
  ITERS=$TRAIN_ITERS; [ $SIM = cpu ] && ITERS=3
  timeout 200 "$PY" -m rpgkit train experts --motions datasets/samples/punch_keyframed.npz --out "$WORK/train_$SIM" \
    --sim $SIM --device $DEVICE --num-envs $TRAIN_ENVS --iterations $ITERS --config "$WORK/train.yaml" \
    > "$WORK/train_$SIM.log" 2>&1 || { tail -20 "$WORK/train_$SIM.log"; exit 1; }
  "$PY" - "$WORK/train_$SIM/metrics.csv" $SIM <<'EOF'
import csv, statistics, sys
rows = list(csv.DictReader(open(sys.argv[1])))
rates = [float(r["env_steps_per_s"]) for r in rows[1:]] or [float(rows[0]["env_steps_per_s"])]
print(f"training --sim {sys.argv[2]}: median {statistics.median(rates):.0f} env-steps/s over iterations 2..{len(rows)} "
      f"(first iteration {float(rows[0]['env_steps_per_s']):.0f}, includes compilation)")
EOF
done

stage "done (work folder $WORK)"
