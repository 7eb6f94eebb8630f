"""Measures of a run that both a single run (eg_ros.run) and the studies (eg_ros.reproduction)
make: the learning curve against a world's known table, and a run's figures. Below both, so that
neither imports the other."""
