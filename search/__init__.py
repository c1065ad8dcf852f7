"""search: low-energy, actuator-friendly trajectories for planar manipulators.

Public API::

    import search
    result = search.run("configs/paper_ga_multisegment.yaml", "results/ga")   # a results.reader.Run
    result.best_genome, result.front_objectives, result.convergence["best_work"]
    result.motion("knee").history["torque"]      # what the figures and the explorer draw

    from search import Arm, Task, evaluate
    evaluation = evaluate(q, dt, Arm.paper())   # q: (P, N + 1, 3) rad; dt in s
    evaluation.work, evaluation.total_work, evaluation.peak_torque   # (P, 3) J, (P,) J, (P, 3) Nm
"""
from search.dynamics.inverse import evaluate
from search.dynamics.evaluation import Evaluation
from search.dynamics.arm import Arm
from search.runs.runner import RunResult, run
from search.dynamics.task import Task

__all__ = ["Evaluation", "Arm", "RunResult", "Task", "evaluate", "run"]
__version__ = "0.1.0"
