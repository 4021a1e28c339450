"""The coupled vehicle–bridge solve: batched RK4 kernels, crossings, summaries."""

from __future__ import annotations

from .crossing import Crossing
from .solver import (
    LIFT_OFF_WARN_FRACTION,
    GroupResult,
    PreparedBatch,
    SolverOptions,
    check_history_memory,
    clear_kernel_interrupt,
    default_dt,
    interrupt_kernels,
    prepare_batch,
    run_group,
    simulate,
    simulate_batch,
    static_stress_history,
)
from .summaries import DETAIL_COLUMNS, SUMMARY_COLUMNS, simulate_summaries

__all__ = [
    "Crossing",
    "SolverOptions",
    "simulate",
    "simulate_batch",
    "default_dt",
    "static_stress_history",
    "PreparedBatch",
    "prepare_batch",
    "check_history_memory",
    "run_group",
    "GroupResult",
    "LIFT_OFF_WARN_FRACTION",
    "interrupt_kernels",
    "clear_kernel_interrupt",
    "simulate_summaries",
    "DETAIL_COLUMNS",
    "SUMMARY_COLUMNS",
]
