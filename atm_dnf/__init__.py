"""atm-dnf: a study harness for decentralised air-traffic conflict resolution.

Pipeline: scenario -> simulation (surveillance -> DNF planner per aircraft ->
flight model) -> run folder -> analysis. See ``docs/architecture.md``.
"""

__version__ = "0.1.0"
