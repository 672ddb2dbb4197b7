#!/usr/bin/env bash
# The exact command lines behind the results in docs/evaluation.md.
#
#   scripts/run_benchmark.sh [WORK_DIR]        (default /work/bench_full)
#
# 1. the full benchmark: simulate the full sets (fixed seeds, 8 s sequences, 6 training and 9
#    test; dreampcd.evaluation.sequences), train the baselines and the RDM network on the
#    training sequences, run every method and ablation -> $WORK/report (132 min on a 2-core
#    CPU on 2026-12-17 with the SAA reach of 4 m then, the sweep beside it for 70 of them;
#    the later reports of that day reused its models and results where their settings allowed,
#    `dreampcd benchmark --reuse`, docs/evaluation.md);
# 2. the decision-setting sweep on the training sequences only (docs/evaluation.md,
#    "Decision settings": SAA reach and clean threshold; add --pfa 1e-3,1e-2,3e-2 for a
#    detector sweep) -> printed table (about 45 min per setting beside other jobs on
#    2026-12-17: 25-27 min of inputs and training, the rest the benchmark's pipeline on the two
#    held-out sequences).
# Every step resumes: rerunning skips finished sequences, models and per-(method, sequence)
# results. `dreampcd benchmark --quick --simulate DIR --out DIR2` is the smoke version
# (4 min 35 s on this 2-core machine, idle, 2026-12-14).
set -euo pipefail
WORK=${1:-/work/bench_full}
DREAMPCD=${DREAMPCD:-.venv/bin/dreampcd}

$DREAMPCD benchmark --simulate "$WORK/sequences" --out "$WORK/report" --quiet

.venv/bin/python scripts/sweep_decisions.py "$WORK/sequences" --saa 0.01 --saa-range 4,8 \
    --thresholds 0.25,0.3,0.35,0.4,0.45 --work "$WORK/sweep"
