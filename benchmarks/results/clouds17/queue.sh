#!/bin/sh
# clouds17's queue (one process at a time): the side-term variant on the baseline's shapes, then more
# shapes with the baseline (emulated: no side terms with a cloud) and the variant, alternately.
cd "$(dirname "$0")/../../.." || exit 1
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
export PYTHONPATH="$PWD" CORRKIT_DATASETS="${CORRKIT_DATASETS:-/work/shared/datasets}"
out=benchmarks/results/clouds17/mixed.jsonl
dirs='part->cloud,cloud->part'
python3 -W ignore benchmarks/clouds17_mixed.py --shapes 10,20,30 --directions "$dirs" --variant side --out $out
for s in 15 42 57 66 25 36; do
    python3 -W ignore benchmarks/clouds17_mixed.py --shapes $s --directions "$dirs" --variant main --out $out
    python3 -W ignore benchmarks/clouds17_mixed.py --shapes $s --directions "$dirs" --variant side --out $out
done
