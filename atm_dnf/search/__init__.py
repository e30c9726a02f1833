"""Worst-case encounter search: the encounters that break a resolver (``atm-dnf search``).

Modules: :mod:`~atm_dnf.search.spec` (the spec file and its checks),
:mod:`~atm_dnf.search.space` (a point of the box -> scenarios),
:mod:`~atm_dnf.search.objective` (the value of a run folder),
:mod:`~atm_dnf.search.evaluate` (populations as batches on the study engine),
:mod:`~atm_dnf.search.history` (``search_history.csv``),
:mod:`~atm_dnf.search.optimiser` (differential evolution or uniform sampling),
:mod:`~atm_dnf.search.folder` (claiming ``--out``),
:mod:`~atm_dnf.search.outputs` (summary, worst cases, convergence figure),
:mod:`~atm_dnf.search.driver` (all of it, behind the command line).
Nothing is imported here, so that reading a spec (``atm-dnf validate``) loads
no optimiser or plotting library.
"""
