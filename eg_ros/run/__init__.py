"""The run script's path, in the order a run takes it: ``plan`` (the options parsed once into a
frozen RunPlan), ``session`` (the graph started as processes by ``supervisor``, followed through
``graph_client``, stopped), ``results`` (the folder written from the records, the run's own results
before any optional measure) and ``summary`` (summary.json, typed). Nothing here is imported by
the nodes or by the studies' runs: they meet only in the shared modules below (settings, worlds,
measures)."""
