#!/usr/bin/env bash
# The paper-sized GHC scene (8,000 frames per split) with ResNet50 on one GPU; prints metrics.json's timings.
# Run on a GPU machine from the repository root after `make setup`:  bash bench/gpu_paper_scene.sh
set -euo pipefail
PY=${PY:-.venv/bin/python}
out=$(mktemp -d)
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader || true
start=$(date +%s)
$PY -m terrain.train experiment=ours scene=GHC scene_size=paper trainer=gpu \
    data.num_workers=8 data.batch_size=128 data.frame_stride.representation=1 data.frame_stride.classifier=1 \
    stages.representation.max_epochs=30 stages.classifier.max_epochs=10 \
    paths.log_dir="$out" trainer.enable_progress_bar=false "$@"
echo "wall: $(( $(date +%s) - start )) s"
$PY - "$out" <<'PY'
import json, pathlib, sys
m = json.loads(next(pathlib.Path(sys.argv[1]).rglob("metrics.json")).read_text())
print(json.dumps({"timings": m["timings"], "nmi": m["cluster"]["nmi"], "test_accuracy": m["test"]["accuracy"],
                  "test_frames_per_s": m["test"]["frames_per_s"]}, indent=2))
PY
