#!/bin/bash
# round 15, queue 12 (after queue 11): PCA of 6 with the mesh's signs (an oracle) on pc12's six contact pairs
cd /work/wt/pc15
export CORRKIT_DATASETS=/work/shared/datasets OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 PYTHONPATH=/work/wt/pc15
R=benchmarks/results/pc15
while kill -0 $(cat $R/queue11.pid) 2>/dev/null; do sleep 5; done
python3 benchmarks/pc15_normal_variants.py signoracle6 --only 50-67,50-57,14-66,54-76,6-23,30-36 --variants vertices --partial off --out $R/signoracle6_contact6.jsonl
