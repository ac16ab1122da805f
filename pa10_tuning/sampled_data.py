"""Moved: the per-axis sampled-data checks now live in :mod:`pa10_tuning.certificates.per_axis`.

This module re-exports their public names, so that ``from pa10_tuning.sampled_data import ...``
keeps working; new code imports from :mod:`pa10_tuning.certificates.per_axis`.
"""

from .certificates.per_axis import (
    LoopCheck,
    MarginRequirement,
    SampledDataReport,
    assess_loops,
    check_loop,
    inner_closed_loop,
    margins,
    pi_loop,
    pi_ratio_interval,
    rmrc_gain_limit,
    rmrc_loop,
    slowest_inner_loop,
)

__all__ = [
    "LoopCheck",
    "MarginRequirement",
    "SampledDataReport",
    "assess_loops",
    "check_loop",
    "inner_closed_loop",
    "margins",
    "pi_loop",
    "pi_ratio_interval",
    "rmrc_gain_limit",
    "rmrc_loop",
    "slowest_inner_loop",
]
