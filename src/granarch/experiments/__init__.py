"""Experiments layer (above plots): runs, ensembles, demo, figure data, reproduction."""
