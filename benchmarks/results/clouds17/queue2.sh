#!/bin/sh
# clouds17's second queue (after queue.sh was cut at shape 42's baseline): shape 42 with the side terms,
# the variant "nomirror" (the product: side terms, no mirror hypothesis with a cloud; a copy of "side"
# wherever side's start was not the mirror image), the mesh control of 15 -> 16, then shape 57.
cd "$(dirname "$0")/../../.." || exit 1
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
export PYTHONPATH="$PWD" CORRKIT_DATASETS="${CORRKIT_DATASETS:-/work/shared/datasets}"
out=benchmarks/results/clouds17/mixed.jsonl
dirs='part->cloud,cloud->part'
[ -n "$1" ] && while kill -0 "$1" 2>/dev/null; do sleep 5; done   # the baseline run still going
python3 -W ignore benchmarks/clouds17_mixed.py --shapes 42 --directions "$dirs" --variant side --out $out
python3 -W ignore benchmarks/clouds17_mixed.py --shapes 10,20,30,15,42 --directions "$dirs" --variant nomirror --out $out
python3 -W ignore benchmarks/clouds17_mixed.py --shapes 15 --directions 'part->mesh,mesh->part' --variant main --out $out
for v in main side nomirror; do
    python3 -W ignore benchmarks/clouds17_mixed.py --shapes 57 --directions "$dirs" --variant $v --out $out
done
