# Random search, GA and NSGA-II on the paper's task, 5 seeds each.
# search batch experiments/paper_algorithms.yaml --jobs 2
configs:
  - ../configs/paper_random_bilinear.yaml
  - ../configs/paper_ga_multisegment.yaml
  - ../configs/paper_nsga2.yaml
seeds: [1, 2, 3, 4, 5]
