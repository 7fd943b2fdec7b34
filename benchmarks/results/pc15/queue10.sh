#!/bin/bash
# round 15, queue 10 (after queue 9): the mesh-normals oracle on the control pairs and the rest of the contact pairs (do even true normals lose 53-64 and 3-37?)
cd /work/wt/pc15
export CORRKIT_DATASETS=/work/shared/datasets OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 PYTHONPATH=/work/wt/pc15
R=benchmarks/results/pc15
while kill -0 $(cat $R/queue9.pid) 2>/dev/null; do sleep 5; done
python3 benchmarks/pc15_normal_variants.py meshnormals --only 53-64,3-37,21-24,1-5,51-64,39-48,44-74,31-68,2-61,1-68,32-33,55-66,45-57,26-60,17-57,47-56,26-53,27-41,7-58,16-47 --variants vertices --partial off --out $R/meshnormals_contact6.jsonl
