"""The frozen-configuration sampled-data certificate (``pa10-tune verify``), docs/theory.md §15.

Proposition 1 speaks of the continuous-time nonlinear loop and, on the PA10, certifies only absurd gains. This
certificate is the one engineers use for the gains that run: the coupled, multi-input loop *as implemented* —
the controller at its period with its one-frame computation delay, the drives at their tick with their PI
(velocity mode) or torque hold (torque mode) and current-loop lag, the ZOH between them — linearised at frozen
configurations q* and discretised exactly.

The stages, one module each:

* :mod:`.configurations`: the sampled configurations (D_q and the task's path), once per robot and task;
* :mod:`.plant`: a :class:`FrozenPlant` per arm and configuration (what does not depend on the gains), built
  once and kept in a :class:`PlantCache`, or in :mod:`.chunks` of configurations on the workers of a cluster;
  with the inner loop's model terms (:mod:`.model_terms`: the architecture's law linearised with the
  controller's nominal model, docs/theory.md §16, A3);
* :mod:`.loop`: ``FrozenPlant.close(gains)``, the closed loop per RMRC period and its breaking points;
* :mod:`.frequency` and :mod:`.margins`: the exact loop-at-a-time and disk margins of every breaking point at
  every configuration (:mod:`.scan`, the eigenvalue scan, is their oracle);
* :mod:`.lyapunov`: one quadratic Lyapunov function over the path, cheapest route first;
* :mod:`.prediction`: the predicted peak error;
* :mod:`.verify`, :mod:`.verdict`, :mod:`.text`: the checks on one arm or every arm, what was checked where,
  in words.

What it does not cover: large errors and the velocity-dependent terms (Coriolis, ∂M/∂q) the linearisation
drops, configurations between the samples, saturation, Coulomb friction, the wire's count quantisation, the
drives' real gains. What it covers that Proposition 1 does not: sampling, the computation delay, the drives'
dynamics, the coupling through M(q) and J(q), the gravity stiffness.
"""

from ...architecture import loop_architecture
from .chunks import CHUNK_CONFIGURATIONS, ChunkedPlants, PlantChunk, build_chunk, chunk_bounds
from .configurations import ConfigurationSet, configuration_set, domain_configurations, task_path_configurations
from .frequency import LoopEigen, Sensitivity, sensitivity
from .loop import BreakingPoint, FrozenLoop, close, close_many
from .lyapunov import LyapunovHints, LyapunovResult, common_lyapunov, lyapunov_rates, screen_lyapunov, solve_lyapunov
from .margins import Margins, disk_margins, loop_margins, uniform_gain_margin
from .model_terms import ModelTerms, controller_model_id, model_terms
from .options import Case, Integration, VerifyOptions
from .plant import FrozenPlant, PlantCache, PlantKey, build_plants, frozen_loop
from .prediction import SETTLING_S, peak_error_bounds, predict, start_state, start_transient_peak
from .scan import gain_interval, phase_margin_deg, scan_point, spectral_radius
from .text import COVERS, DOES_NOT_COVER, format_linear_certificate, inner_loop_terms
from .verdict import ArmVerdicts, Check, Extreme, LinearCertificate
from .verify import (
    Screening,
    finish,
    fixed_margins,
    screen,
    screen_chunks,
    screen_plants,
    slowest_mode,
    verify,
    verify_arms,
    with_lyapunov,
)

__all__ = [
    "CHUNK_CONFIGURATIONS",
    "COVERS",
    "DOES_NOT_COVER",
    "SETTLING_S",
    "ArmVerdicts",
    "BreakingPoint",
    "Case",
    "Check",
    "ChunkedPlants",
    "ConfigurationSet",
    "Extreme",
    "FrozenLoop",
    "FrozenPlant",
    "Integration",
    "LinearCertificate",
    "LoopEigen",
    "LyapunovHints",
    "LyapunovResult",
    "Margins",
    "ModelTerms",
    "PlantCache",
    "PlantChunk",
    "PlantKey",
    "Screening",
    "Sensitivity",
    "VerifyOptions",
    "build_chunk",
    "build_plants",
    "chunk_bounds",
    "close",
    "close_many",
    "common_lyapunov",
    "configuration_set",
    "controller_model_id",
    "disk_margins",
    "domain_configurations",
    "finish",
    "fixed_margins",
    "format_linear_certificate",
    "frozen_loop",
    "gain_interval",
    "inner_loop_terms",
    "loop_architecture",
    "loop_margins",
    "lyapunov_rates",
    "model_terms",
    "peak_error_bounds",
    "phase_margin_deg",
    "predict",
    "scan_point",
    "screen",
    "screen_chunks",
    "screen_lyapunov",
    "screen_plants",
    "sensitivity",
    "slowest_mode",
    "solve_lyapunov",
    "spectral_radius",
    "start_state",
    "start_transient_peak",
    "task_path_configurations",
    "uniform_gain_margin",
    "verify",
    "verify_arms",
    "with_lyapunov",
]
