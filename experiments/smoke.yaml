# A quick batch (a few seconds): every algorithm on a coarse grid, 2 seeds.
configs:
  - ../configs/paper_random_bilinear.yaml
  - ../configs/paper_ga_multisegment.yaml
  - ../configs/paper_nsga2.yaml
seeds: [1, 2]
overrides:
  task.steps: [400]
  family.blend_bounds: [[0.5, 10.0]]   # 10 time steps of the coarse grid (the bilinear blend is searched too)
  algorithm.generations: [5]
  algorithm.evaluations: [200]
  plots: [false]
