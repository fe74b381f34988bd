# The throughput target of the sweep: paper.yaml's 2,000 scenarios x the four algorithms on point
# masses only (no 12-state or MAVLink subset), with the default generator (which paper.yaml writes
# out) and the same seed: scenario i and every point-mass row are paper.yaml's. Timed on a quiet
# machine:
#   time fcdapf-sweep run sweeps/scale.yaml --out runs/scale
# 2026-12-23, 2 cores (AMD EPYC): 8,000 runs, 0 errors, 1127.5 s on 2 workers (7.10 runs/s);
# docs/performance.md.
name: scale
seed: 1
scenarios: 2000
algorithms: [fcd, fcdapf, fcd_escape, fcdapf_geo]
