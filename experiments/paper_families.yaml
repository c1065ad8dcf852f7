# Families against algorithms on the paper's task, 5 seeds each: the via-point family of the
# paper (GA, NSGA-II, CMA-ES), the via-point spline with per-joint timing and the dense spline
# (CMA-ES), and the dense spline's constraint-sweep front. Every W is the family's objective;
# best.json of each run also gives it on a 10x finer grid.
#   search batch experiments/paper_families.yaml --jobs 2
configs:
  - ../configs/paper_ga_multisegment.yaml
  - ../configs/paper_nsga2.yaml
  - ../configs/paper_cmaes_multisegment.yaml
  - ../configs/paper_cmaes_spline.yaml
  - ../configs/paper_spline_cmaes.yaml
  - ../configs/paper_spline_front.yaml
seeds: [1, 2, 3, 4, 5]
overrides:
  plots: [false]
