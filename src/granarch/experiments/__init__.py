"""Experiments layer (above plots): runs, silos, ensembles, the demo, figure data, the
reproduction of the paper, photographs.

The names below are this layer's public API (loaded on first use)."""

from .._lazy import lazy_namespace

_NAMES = {
    "RunInterrupted": "runner", "gamma_schedule": "runner", "planned_taps": "runner",
    "resume": "runner", "run": "runner", "start_state": "runner",
    "resume_silo": "silo", "run_silo": "silo",
    "aggregate": "ensemble", "run_ensemble": "ensemble",
    "avalanche_study": "silo_study", "beverloo_study": "silo_study",
    "run_demo": "demo", "make_figures": "figdata", "make_silo_figures": "silo_figdata",
    "analyze_positions_file": "static_file", "analyze_images": "image_series",
    "format_duration": "estimate", "plan_seconds": "estimate",
}
__all__ = [
    "aggregate",
    "analyze_images",
    "analyze_positions_file",
    "avalanche_study",
    "beverloo_study",
    "format_duration",
    "gamma_schedule",
    "make_figures",
    "make_silo_figures",
    "plan_seconds",
    "planned_taps",
    "resume",
    "resume_silo",
    "run",
    "run_demo",
    "run_ensemble",
    "run_silo",
    "RunInterrupted",
    "start_state",
]
__getattr__, __dir__ = lazy_namespace(__name__, _NAMES)
