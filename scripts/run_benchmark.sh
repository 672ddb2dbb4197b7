#!/usr/bin/env bash
# The exact command lines behind the results in docs/evaluation.md.
#
#   scripts/run_benchmark.sh [WORK_DIR]        (default /work/bench_full)
#
# 1. the full benchmark: simulate the full sets (fixed seeds, 8 s sequences, 6 training and 9
#    test; dreampcd.evaluation.sequences), train the baselines and the RDM network on the
#    training sequences, run every method and ablation -> $WORK/report (132 min on a 2-core
#    CPU on 2026-12-17, the sweep beside it for 70 of them; about 90 alone);
# 2. the decision-setting sweep on the training sequences only (docs/evaluation.md,
#    "Decision settings": the table of the network with SAA dropout; add --pfa 1e-3,1e-2,3e-2
#    for a detector sweep) -> printed table (over 45 min per CFAR setting since it runs the
#    benchmark's pipeline on the held-out sequences; not yet timed to the end).
# Every step resumes: rerunning skips finished sequences, models and per-(method, sequence)
# results. `dreampcd benchmark --quick --simulate DIR --out DIR2` is the smoke version
# (4 min 35 s on this 2-core machine, idle, 2026-12-14).
set -euo pipefail
WORK=${1:-/work/bench_full}
DREAMPCD=${DREAMPCD:-.venv/bin/dreampcd}

$DREAMPCD benchmark --simulate "$WORK/sequences" --out "$WORK/report" --quiet

.venv/bin/python scripts/sweep_decisions.py "$WORK/sequences" --saa 0.01 --work "$WORK/sweep"
