"""Reproduction of "Exploration via Empowerment Gain": experiment definitions, cached parallel
runs, report."""
