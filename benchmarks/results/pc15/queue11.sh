#!/bin/bash
# round 15, queue 11 (after queue 10): mix20 on resampled clouds (train:12), for the record (mix20 already lost on the contact pairs)
cd /work/wt/pc15
export CORRKIT_DATASETS=/work/shared/datasets OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 PYTHONPATH=/work/wt/pc15
R=benchmarks/results/pc15
while kill -0 $(cat $R/queue10.pid) 2>/dev/null; do sleep 5; done
python3 benchmarks/pc15_normal_variants.py mix20 --pairs train:12 --variants resampled --out $R/train12_resampled_mix20.jsonl
