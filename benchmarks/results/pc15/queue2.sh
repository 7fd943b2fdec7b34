#!/bin/bash
# round 15, queue 2 (after queue 1): oracles on pc12's six contact pairs: mesh normals through the estimated path; true shortcuts cut before the one rings
cd /work/wt/pc15
export CORRKIT_DATASETS=/work/shared/datasets OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 PYTHONPATH=/work/wt/pc15
R=benchmarks/results/pc15
while kill -0 $(cat $R/queue1.pid) 2>/dev/null; do sleep 10; done
C6=50-67,50-57,14-66,54-76,6-23,30-36
python3 benchmarks/pc15_normal_variants.py meshnormals --only $C6 --variants vertices --partial off --out $R/meshnormals_contact6.jsonl
python3 benchmarks/pc15_cut_variants.py oracle --only $C6 --variants vertices --partial off --out $R/cut_oracle_contact6.jsonl
