"""The default reading of the choices the paper leaves open, as the fidelity study settles them.

`scripts/study_fidelity.py` measures every claim of the paper under each reading; the one that reproduces
the most claims across room sizes and seeds is the default (reports/fidelity/REPORT.md). Kept outside
``eg_ros.core`` on purpose: every run's cache key holds its full configuration, so a default changed here
changes the keys of exactly the runs that use it.
"""

#: What an unvisited (state, action) may lead to: the cell and its free ``neighbours``, or ``all`` states.
SUPPORT = "neighbours"
#: What an executed step teaches the model: the ``try_outs`` of its action (Algorithm 1's m' of the chosen
#: action), or only its one ``transition``.
UPDATE = "try_outs"
