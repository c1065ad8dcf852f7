# Random search, GA and NSGA-II on the paper's task, 5 seeds each: the batch behind
# results/paper/ (`search reproduce`). Run it yourself with
#   search batch experiments/paper_algorithms.yaml --jobs 2
# Per-run figures are off (the batch draws its own); `search plot DIR --runs` adds them.
configs:
  - ../configs/paper_random_bilinear.yaml
  - ../configs/paper_ga_multisegment.yaml
  - ../configs/paper_nsga2.yaml
seeds: [1, 2, 3, 4, 5]
overrides:
  plots: [false]
