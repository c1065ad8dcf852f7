"""search: low-energy, actuator-friendly trajectories for planar manipulators.

Public API::

    from search import Robot, Task, evaluate
    result = evaluate(q, dt, Robot.paper())   # q: (P, N + 1, 3) rad; dt in s
    result.work, result.total_work, result.peak_torque   # (P, 3) J, (P,) J, (P, 3) Nm
"""
from .dynamics import Evaluation, evaluate
from .robot import Robot
from .task import Task

__all__ = ["Evaluation", "Robot", "Task", "evaluate"]
__version__ = "0.1.0"
