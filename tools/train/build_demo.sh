#!/usr/bin/env bash
# Rebuilds models/demo.m2dw end to end (docs/demo.md):
#   analysis (m2d-analyze) -> pre-training of E with D1/D2/D3 (pretrain.py) -> .m2dw (convert.py)
#   -> rule-based labels + embeddings (rule_labels.py sets) -> u at unit spread (scale_embedding.py)
#   -> supervised-only and co-ascent P
#   (m2d-coascent) -> agreement on held-out songs (rule_labels.py agree) -> models/demo.m2dw.
# Usage: tools/train/build_demo.sh [BUILD_DIR]   (needs m2d-analyze, m2d-infer, m2d-coascent built)
# Environment: PRETRAIN_STEPS (10: what the committed model used), PRETRAIN_BATCH (8), SEED (1),
#   CORPUS (../shared/corpus), INSTALL=0 to leave models/demo.m2dw alone.
# Regenerable data goes to BUILD_DIR/demo-data (git-ignored with the build folder).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
cd "$root"
build=${1:-build}
bin=$build/bin
py=/usr/bin/python3
corpus=${CORPUS:-$root/../shared/corpus}
steps=${PRETRAIN_STEPS:-10}
batch=${PRETRAIN_BATCH:-8}
seed=${SEED:-1}
data=$build/demo-data
mkdir -p "$data/analysis"
for t in m2d-analyze m2d-infer m2d-coascent; do
  [ -x "$bin/$t" ] || { echo "build_demo.sh: $bin/$t is missing; build it first (cmake --build $build --target $t)" >&2; exit 1; }
done

echo "== analysis"
for f in "$corpus"/*.flac "$corpus"/*.ogg; do
  n=$(basename "${f%.*}")
  case $n in edge_*) continue ;; esac
  [ -f "$data/analysis/$n.json" ] && continue
  "$bin/m2d-analyze" "$f" --json "$data/analysis/$n.json" --mel-db "$data/analysis/$n.meldb.npy" \
    --onset "$data/analysis/$n.onset.npy" --threads 2
done

echo "== pre-training ($steps steps x $batch)"
nice $py tools/train/pretrain.py --analysis "$data/analysis" --library models/demo_library \
  --out "$data/pretrained.pt" --steps "$steps" --batch "$batch" --lr 3e-3 --seed "$seed" \
  --log "$data/pretrain_losses.jsonl" --log-every 2
$py tools/convert.py "$data/pretrained.pt" "$data/pretrained.m2dw" --model-id m2d-demo-small

echo "== rule-based labels and embeddings"
nice $py tools/train/rule_labels.py sets --analysis "$data/analysis" --library models/demo_library \
  --model "$data/pretrained.m2dw" --infer "$bin/m2d-infer" --out "$data/sets" --seed "$seed"

$py tools/train/scale_embedding.py --ckpt "$data/pretrained.pt" --sets "$data/sets" --out "$data/pretrained_scaled.pt"
$py tools/convert.py "$data/pretrained_scaled.pt" "$data/pretrained_scaled.m2dw" --model-id m2d-demo-small

echo "== predictor: supervised only, then co-ascent"
common=(--model "$data/pretrained_scaled.m2dw" --labelled "$data/sets/labelled.jsonl" --unlabelled "$data/sets/unlabelled.jsonl"
        --init random --epochs 100 --batch 32 --lr 3e-3 --weight-decay 1e-2 --tau 0.9 --seed "$seed" --threads 2)
nice "$bin/m2d-coascent" "${common[@]}" --rounds 0 --out "$data/supervised.m2dw" | tee "$data/supervised.log"
nice "$bin/m2d-coascent" "${common[@]}" --rounds 5 --out "$data/coascent.m2dw" | tee "$data/coascent.log"

echo "== agreement with the rule on held-out songs"
for m in supervised coascent; do
  $py tools/train/rule_labels.py agree --model "$data/$m.m2dw" --infer "$bin/m2d-infer" --sets "$data/sets" \
    --json "$data/agree_$m.json"
done
if [ "${INSTALL:-1}" = 1 ]; then
  cp "$data/coascent.m2dw" models/demo.m2dw.tmp && mv models/demo.m2dw.tmp models/demo.m2dw
  echo "build_demo.sh: wrote models/demo.m2dw ($(stat -c %s models/demo.m2dw) bytes)"
fi
