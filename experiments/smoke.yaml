# A quick batch (a few seconds): every algorithm on a coarse grid, 2 seeds.
configs:
  - ../configs/paper_random_bilinear.yaml
  - ../configs/paper_ga_multisegment.yaml
  - ../configs/paper_nsga2.yaml
seeds: [1, 2]
overrides:
  task.steps: [400]
  algorithm.generations: [5]
  algorithm.evaluations: [200]
  plots: [false]
