"""One run: build it from a scenario, fly it, summarise it, write its folder.

:mod:`atm_dnf.run.factory` turns scenario settings into a flight model, surveillance and a
planner; :mod:`atm_dnf.run.simulation` is the loop; :mod:`atm_dnf.run.summary` the per-agent and
per-pair outcomes; :mod:`atm_dnf.run.folder` writes the run folder and :mod:`atm_dnf.run.reader`
reads it back (without loading the simulator); :mod:`atm_dnf.run.execute`
builds, runs and writes in one call; :mod:`atm_dnf.run.comparison` flies one scenario in both
flight models. This ``__init__`` imports nothing, so that reading a run folder does not load the
simulator.
"""
