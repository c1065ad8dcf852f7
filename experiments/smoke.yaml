# A quick batch (a few seconds): every algorithm on a coarse grid, 2 seeds.
configs:
  - ../configs/paper_random_bilinear.yaml
  - ../configs/paper_ga_multisegment.yaml
  - ../configs/paper_nsga2.yaml
seeds: [1, 2]
overrides:
  task.steps: [400]
  family.blend_fractions: [[0.005, 0.5]]   # of T, at least the coarse grid's 10 time steps (the
                                          # bilinear blend is searched too)
  algorithm.generations: [5]
  algorithm.evaluations: [200]
  plots: [false]
