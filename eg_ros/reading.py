"""The default reading of the choices the paper leaves open.

Kept outside ``eg_ros.core`` on purpose: every run's cache key holds its full configuration, so a default
changed here changes the keys of exactly the runs that use it.
"""

#: What an unvisited (state, action) may lead to: ``all`` states, or the cell and its free ``neighbours``.
SUPPORT = "all"
#: What an executed step teaches the model: its one ``transition``, or the ``try_outs`` of its action.
UPDATE = "transition"
