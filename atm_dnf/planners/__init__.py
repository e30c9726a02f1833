"""Planners: what one aircraft decides from what it observes.

:mod:`atm_dnf.planners.observation` defines the input (an :class:`Observation` per agent), the
output (:class:`PlanOutput`) and the :class:`Planner` protocol; :mod:`atm_dnf.planners.dnf` is the
Dipolar Navigation Function of the paper, :mod:`atm_dnf.planners.baselines` the straight-to-goal
and Modified Voltage Potential resolvers flown against it.
"""
