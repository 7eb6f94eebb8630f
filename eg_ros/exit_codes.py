"""Exit codes that nodes and their supervisor agree on."""

#: A node that ends because the graph does not discover it (sysexits' EX_TEMPFAIL: a temporary
#: failure that a retry may cure). Its supervisor starts it again on its budget of restarts, not
#: of deaths: it is not a crash to stop repeating.
UNDISCOVERED = 75
