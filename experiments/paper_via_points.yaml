# How many via points the paper's blended-segment family needs: K = 1, 3, 5 with the GA and
# CMA-ES, 5 seeds each.
configs:
  - ../configs/paper_ga_multisegment.yaml
  - ../configs/paper_cmaes_multisegment.yaml
seeds: [1, 2, 3, 4, 5]
overrides:
  family.via_points: [1, 3, 5]
  plots: [false]
