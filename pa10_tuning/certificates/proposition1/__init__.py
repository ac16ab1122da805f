"""Stage 2: what Proposition 1 certifies for given model bounds, task and gains (docs/theory.md §3-§6, §8, §10).

Two modes:

* ``paper``: the chapter as printed: P1 of (31) (so Eq. (33) is required), γ >= ρ(σ)/ε of Eq. (48),
  ς variant A (a constant k_dJp), no null-space term (Proposition 1 excludes it, docs/theory.md E17).
* ``rigorous`` (default): the improved bound P1* of (D2) (Eq. (33) reported, not required), the
  factor 4 of (D6), ς variant B (k'_dJp |q̇|, D11) and the null-space extension E1 when the task
  has a secondary task.

Diagonal gains with a per-joint α_j = K_i,jj / K_p,jj follow docs/theory.md §8.1; the actual gains are
split into a nominal part and an excess γ_j by strategy S1 (common nominal gain) or S2 (common
margin), searched over. Scalar gains are the special case, computed by the same code.

A certificate is conditional (q(t) in D_q, continuous time, no friction or saturation, the model
constants really bound the model) and semi-global (|z(t0)| <= r0). "Not certified" never means
"unstable": the bounds are very conservative.

The code, one concept per module: :mod:`.settings` (the two modes), :mod:`.constants` (the model and
task constants), :mod:`.conditions`, :mod:`.lyapunov` (λ1, λ2, λ3 and their conditions),
:mod:`.disturbance` (ς0-ς2), :mod:`.theta` (the θ parametrisation), :mod:`.analysis` (the
θ-independent analysis of one split), :mod:`.split` (the split and its search), :mod:`.task_terms` (the
bounds as task errors against the workspace, and when they are vacuous), :mod:`.certificate` (the result),
:mod:`.certify` (the procedure and the files) and :mod:`.text` (the verdict table).
"""

from .analysis import Analysis, analyse
from .certificate import Certificate
from .certify import (
    CertificateOptions,
    certify,
    certify_files,
    check_same_robot,
    drive_requirement,
    robot_of_bounds,
    variant_a_premise,
)
from .conditions import Condition
from .constants import ModelConstants, TaskConstants, nominal_initial_error, task_constants
from .disturbance import disturbance_coefficients
from .lyapunov import condition_33, lyapunov_bounds, nominal_decay
from .settings import MODES, AnalysisSettings, Mode
from .split import SPLIT_FRACTIONS, Split, SplitOutcome, evaluate_split, search_split
from .task_terms import TaskTerms, workspace_reach
from .text import format_certificate
from .theta import ThetaPoint

__all__ = [
    "MODES",
    "SPLIT_FRACTIONS",
    "Analysis",
    "AnalysisSettings",
    "Certificate",
    "CertificateOptions",
    "Condition",
    "Mode",
    "ModelConstants",
    "Split",
    "SplitOutcome",
    "TaskConstants",
    "TaskTerms",
    "ThetaPoint",
    "analyse",
    "certify",
    "certify_files",
    "check_same_robot",
    "condition_33",
    "disturbance_coefficients",
    "drive_requirement",
    "evaluate_split",
    "format_certificate",
    "lyapunov_bounds",
    "nominal_decay",
    "nominal_initial_error",
    "robot_of_bounds",
    "search_split",
    "task_constants",
    "variant_a_premise",
    "workspace_reach",
]
