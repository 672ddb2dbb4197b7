#!/usr/bin/env bash
# The exact command lines that produced the tables in docs/evaluation.md.
#
#   scripts/run_benchmark.sh [WORK_DIR]        (default /work/bench_eval)
#
# 1. simulate the quick benchmark sets (fixed seeds, see dreampcd.evaluation.sequences);
# 2. `dreampcd benchmark --quick` with the shipped RDM weights -> $WORK/report_quick;
# 3. RDM weights trained on the two simulated TRAINING sequences only (NCA input, no SAA input;
#    validation on their last frames) -> $WORK/rdm_sim/rdm_sim_train.pt;
# 4. `dreampcd benchmark --quick --weights` those -> $WORK/report_quick_simrdm (the baseline
#    models and results do not depend on the RDM weights and are copied from step 2);
# 5. the quick benchmark with rdm_simulated.pt and the current pipeline -> $WORK/report_quick_v2;
# 6. the full benchmark with rdm_simulated.pt -> $FULL/report (FULL default $WORK/../bench_full).
# Every step resumes: rerunning skips finished sequences, models and per-(method, sequence)
# results.
set -euo pipefail
WORK=${1:-/work/bench_eval}
DREAMPCD=${DREAMPCD:-.venv/bin/dreampcd}
SEQ=$WORK/sequences
SETS=(--train "$SEQ/train_room_101" --train "$SEQ/train_corridor_102"
      --test "$SEQ/test_room_201" --test "$SEQ/test_parking_301" --test "$SEQ/test_lab_401"
      --test "$SEQ/test_room_501_new-radar" --test "$SEQ/test_room_601_coloradar")

.venv/bin/python -c "
from dreampcd.evaluation.sequences import make_benchmark_sequences
make_benchmark_sequences('$SEQ', quick=True, workers=2)"

$DREAMPCD benchmark --quick --quiet --out "$WORK/report_quick" "${SETS[@]}"

mkdir -p "$WORK/rdm_sim"
if [ ! -f "$WORK/rdm_sim/rdm_sim_train.pt" ]; then
.venv/bin/python - "$SEQ" "$WORK/rdm_sim/rdm_sim_train.pt" <<'PY'
import sys
import torch
from dreampcd.nca.sequence import accumulate_sequence
from dreampcd.rdm.commands import train_from_folders
from dreampcd.rdm.labels import label_sequence

torch.set_num_threads(2)
seq, out = sys.argv[1], sys.argv[2]
train = [f"{seq}/train_room_101", f"{seq}/train_corridor_102"]
for path in train:
    accumulate_sequence(path, progress=False)
    print(path, label_sequence(path, progress=False), flush=True)
print(train_from_folders(train, train, out, val_frames=1, use_saa=False, progress=False,
                         n_points=512, batch_size=4, epochs=8, steps_per_epoch=8,
                         restart_epochs=8, patience=8, seed=0, threads=2), flush=True)
PY
fi

mkdir -p "$WORK/report_quick_simrdm/results"
cp -rn "$WORK/report_quick/models" "$WORK/report_quick_simrdm/"
for dir in "$WORK"/report_quick/results/*/; do
  name=$(basename "$dir")
  mkdir -p "$WORK/report_quick_simrdm/results/$name"
  for m in traditional music rpdnet millipcd radarhd dreampcd-without-rdm; do
    cp -n "$dir/$m.json" "$dir/$m.last.npy" "$WORK/report_quick_simrdm/results/$name/" || true
  done
done
$DREAMPCD benchmark --quick --quiet --out "$WORK/report_quick_simrdm" \
  --weights "$WORK/rdm_sim/rdm_sim_train.pt" "${SETS[@]}"

# 5. the shipped weights for simulated data (rdm_simulated.pt, scripts/train_default_weights.py
#    --simulated) with the current pipeline defaults -> $WORK/report_quick_v2 (baseline models
#    and results copied from step 2: they do not depend on the pipeline or the RDM weights).
V2=$WORK/report_quick_v2
mkdir -p "$V2/results"
cp -rn "$WORK/report_quick/models" "$V2/"
for dir in "$WORK"/report_quick/results/*/; do
  name=$(basename "$dir")
  mkdir -p "$V2/results/$name"
  for m in traditional music rpdnet millipcd radarhd; do
    cp -n "$dir/$m.json" "$dir/$m.last.npy" "$V2/results/$name/" || true
  done
done
$DREAMPCD benchmark --quick --quiet --out "$V2" \
  --weights src/dreampcd/rdm/weights/rdm_simulated.pt "${SETS[@]}"

# 6. the full benchmark (8 s sequences: 6 training, 9 test; 4 evenly spaced frames + the last
#    scored) with rdm_simulated.pt -> $WORK/../bench_full/report (about 40 min on an idle
#    2-core CPU, simulation included).
FULL=${FULL:-$WORK/../bench_full}
$DREAMPCD benchmark --simulate "$FULL/sequences" --out "$FULL/report" --quiet \
  --weights src/dreampcd/rdm/weights/rdm_simulated.pt
