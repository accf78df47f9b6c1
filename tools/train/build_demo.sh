#!/usr/bin/env bash
# Rebuilds models/demo.m2dw end to end (docs/demo.md):
#   analysis (m2d-analyze) -> pre-training of E with D1/D2/D3 (pretrain.py) -> .m2dw (convert.py)
#   -> rule-based labels + embeddings (rule_labels.py sets) -> u at unit spread (scale_embedding.py)
#   -> supervised-only and co-ascent P
#   (m2d-coascent) -> agreement on held-out songs (rule_labels.py agree) -> beat hit rate of the
#   held-out songs' dances against m2d-eval's random baseline (eval_corpus.py) -> models/demo.m2dw
#   (the predictor with the higher held-out top-1 agreement; co-ascent on a tie).
# Usage: tools/train/build_demo.sh CORPUS_DIR [BUILD_DIR]
#   CORPUS_DIR: the audio corpus folder (its music clips are the training and held-out songs;
#   tests/data/README.md); needs m2d-analyze, m2d-infer, m2d-coascent, m2d-eval built in BUILD_DIR)
# Environment: PRETRAIN_STEPS (length of the cosine schedule), PRETRAIN_STOP (stop after this
#   many of them); the defaults are what the committed model used. PRETRAIN_BATCH (8), SEED (1),
#   P_EPOCHS, P_WEIGHT_DECAY (the predictor's training, chosen by sweep_p.py; see docs/demo.md),
#   DATA (BUILD_DIR/demo-data), INSTALL=0 to leave models/demo.m2dw alone.
# A DATA/pretrained.pt whose metadata says it is this pre-training (same steps, stop, batch, seed)
# is reused, so a run stopped after the pre-training picks up from there.
# Everything runs on one thread, niced: where other jobs compete for the cores, two OpenMP/torch
# threads spin-wait on each other and cost 10-30x the CPU time (docs/decisions/008-demo-model-training.md).
# Regenerable data goes to BUILD_DIR/demo-data (git-ignored with the build folder).
set -euo pipefail
if [ $# -lt 1 ] || [ ! -d "$1" ]; then
  echo "usage: tools/train/build_demo.sh CORPUS_DIR [BUILD_DIR]   (CORPUS_DIR: the audio corpus folder)" >&2
  exit 2
fi
corpus=$(cd "$1" && pwd)
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
build=${2:-build}
bin=$build/bin
py=/usr/bin/python3
steps=${PRETRAIN_STEPS:-10000}
stop=${PRETRAIN_STOP:-$steps}
batch=${PRETRAIN_BATCH:-8}
seed=${SEED:-1}
p_epochs=${P_EPOCHS:-100}
p_wd=${P_WEIGHT_DECAY:-1e-2}
data=${DATA:-$build/demo-data}
mkdir -p "$data/analysis"
for t in m2d-analyze m2d-infer m2d-coascent m2d-eval; do
  [ -x "$bin/$t" ] || { echo "build_demo.sh: $bin/$t is missing; build it first (cmake --build $build --target $t)" >&2; exit 1; }
done

echo "== analysis"
for f in "$corpus"/*.flac "$corpus"/*.ogg; do
  n=$(basename "${f%.*}")
  case $n in edge_*) continue ;; esac
  [ -f "$data/analysis/$n.json" ] && continue
  "$bin/m2d-analyze" "$f" --json "$data/analysis/$n.json" --mel-db "$data/analysis/$n.meldb.npy" \
    --onset "$data/analysis/$n.onset.npy" --threads 1
done

echo "== pre-training ($stop of $steps steps x $batch)"
want="tools/train/pretrain.py seed $seed, $stop of $steps steps (cosine lr 0.003) x $batch, 1 thread(s)"
have=$([ -f "$data/pretrained.pt" ] && $py -c "import sys, torch; print(torch.load(sys.argv[1], map_location='cpu')['metadata']['m2d.train.pretrain'])" "$data/pretrained.pt" 2>/dev/null || true)
if [ "${have%%, songs *}" = "$want" ]; then
  echo "build_demo.sh: reusing $data/pretrained.pt ($want)"
else
nice -n 10 $py tools/train/pretrain.py --analysis "$data/analysis" --library models/demo_library \
  --out "$data/pretrained.pt" --steps "$steps" --stop-after "$stop" --batch "$batch" --lr 3e-3 --seed "$seed" \
  --threads 1 --log "$data/pretrain_losses.jsonl" --log-every 10 --checkpoint-every 200
fi
$py tools/convert.py "$data/pretrained.pt" "$data/pretrained.m2dw" --model-id m2d-demo-small

echo "== rule-based labels and embeddings"
nice -n 10 $py tools/train/rule_labels.py sets --analysis "$data/analysis" --library models/demo_library \
  --model "$data/pretrained.m2dw" --infer "$bin/m2d-infer" --out "$data/sets" --seed "$seed"

$py tools/train/scale_embedding.py --ckpt "$data/pretrained.pt" --sets "$data/sets" --out "$data/pretrained_scaled.pt"
$py tools/convert.py "$data/pretrained_scaled.pt" "$data/pretrained_scaled.m2dw" --model-id m2d-demo-small

echo "== predictor: supervised only, then co-ascent"
common=(--model "$data/pretrained_scaled.m2dw" --labelled "$data/sets/labelled.jsonl" --unlabelled "$data/sets/unlabelled.jsonl"
        --init random --epochs "$p_epochs" --batch 32 --lr 3e-3 --weight-decay "$p_wd" --tau 0.9 --seed "$seed" --threads 1)
nice -n 10 "$bin/m2d-coascent" "${common[@]}" --rounds 0 --out "$data/supervised.m2dw" | tee "$data/supervised.log"
nice -n 10 "$bin/m2d-coascent" "${common[@]}" --rounds 5 --out "$data/coascent.m2dw" | tee "$data/coascent.log"

echo "== agreement with the rule on held-out songs"
for m in supervised coascent; do
  $py tools/train/rule_labels.py agree --model "$data/$m.m2dw" --infer "$bin/m2d-infer" --sets "$data/sets" \
    --json "$data/agree_$m.json"
done
best=$($py - "$data/agree_supervised.json" "$data/agree_coascent.json" <<'PY'
import json, sys
s, c = (json.load(open(p)) for p in sys.argv[1:])
print("supervised" if (s["top1"], s["top5"]) > (c["top1"], c["top5"]) else "coascent")
PY
)
echo "build_demo.sh: the $best predictor agrees more with the rule on the held-out songs"

echo "== beat hit rate on the held-out songs vs m2d-eval's random baseline"
held=()
for n in $($py -c "import sys; sys.path.insert(0, 'tools/train'); import demo_data; print(' '.join(demo_data.HELD_OUT))"); do
  for f in "$corpus/$n.ogg" "$corpus/$n.flac" "$corpus/$n.wav"; do [ -f "$f" ] && held+=("$f"); done
done
for m in supervised coascent; do
  nice -n 10 $py tools/dance/eval_corpus.py --model "$data/$m.m2dw" --bin "$bin" --out "$data/eval_$m" --threads 1 \
    --random-trials 50 "${held[@]}" | tee "$data/eval_$m.md"
done
echo "== the rule itself as the choreographer (same phrases)"
$py tools/train/rule_labels.py eval --analysis "$data/analysis" --library models/demo_library \
  --choreographies "$data/eval_supervised" --eval "$bin/m2d-eval" --out "$data/eval_rule" | tee "$data/eval_rule.md"
if [ "${INSTALL:-1}" = 1 ]; then
  cp "$data/$best.m2dw" models/demo.m2dw.tmp && mv models/demo.m2dw.tmp models/demo.m2dw
  echo "build_demo.sh: wrote models/demo.m2dw ($best, $(stat -c %s models/demo.m2dw) bytes)"
fi
