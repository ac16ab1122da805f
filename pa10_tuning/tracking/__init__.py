"""Tracking-driven gain synthesis (``tune --objective tracking``, the default): the best tracking of the task
among the gain sets that the frozen-configuration certificate accepts, on the nominal and perturbed arms.

**What is searched.** Few, physical parameters:

* Case A (torque mode, PI in the controller): the inner loop's bandwidths ω_arm (joints 1–4) and ω_wrist
  (the others) [rad/s], with ``K_p,j = ω M_ref,j`` where ``M_ref,j`` is the geometric mean of the sampled range
  of M_jj(q) (the bounds file); the integral ratio α [1/s] with ``K_i = α K_p``; the outer gains K_pos and K_ori
  [1/s] on the position and orientation coordinates. With ``parametrisation="per-joint"`` each joint has its
  own ω_j and α_j (16 parameters with K), the same first point;
* Case B (velocity mode, the drives' own PI as given): K_pos and K_ori.

**Objective.** The simulated tracking of the whole task (by default the compiled twin of the loop, with the
emulated cabinet; the chapter's Table 3 measure): ``RMS(p̃) + w RMS(φ̃)`` with ``w`` [m/rad] (default 0.1 m/rad:
an orientation error weighs as the position error it makes 10 cm from the flange).

**Constraints** (a candidate that fails one is not simulated, and scores a penalty that says how far it is):

* the frozen-configuration certificate's spectral radius below 1 at check configurations along the task's
  path and across the domain, on the nominal arm and on the perturbed ones (all link masses and inertias
  ×0.8 and ×1.2, and a 2 kg payload at the flange);
* the required loop-at-a-time gain and phase margins at every breaking point, at every check configuration of
  the nominal arm and at the configurations constraint generation added for each arm (the exact margins of
  :mod:`~pa10_tuning.certificates.linear.margins`, from the arms' cached frozen plants);
* the simulated run a success: no torque at a drive's limit in more than 1 % of frames, no speed beyond its
  limit, no limit cycle.

**Optimiser.** Nelder–Mead (scipy) on the logarithms of the parameters, by default; CMA-ES (the ``cma``
package, ``optimizer="cma"``) as the alternative. Why: the constraints are spectral radii and margins of lifted
multirate loops, maxima over configurations and channels: nonsmooth, with kinks where the worst configuration or
eigenvalue changes, and the objective comes out of a simulation with count quantisation and saturation, not a
formula. casadi/Ipopt would need smooth surrogates of both and their derivatives; a derivative-free method needs
neither. With two to five parameters the simplex converges in a few dozen evaluations (``bench/bench_tune.py``
measures it against a random search scored by the same checks). With sixteen (per-joint), CMA-ES is the usual
choice for a nonsmooth, rugged function, so both are offered and ``bench/bench_tune.py`` measures them on one
budget: on the PA10's default task the simplex, restarted by every constraint-generation round from the best
candidate still passing, certifies a better set than CMA-ES's generations of twelve (the README gives the
numbers). The penalty that steers both through infeasible regions is the same: 1 + 100 × the constraints'
violation.

**Constraint generation on the complete certificate.** The simplex's check configurations are few (they are
evaluated for every candidate); the certificate samples hundreds. So the best candidate is then screened at
every configuration of the full verification (the same 600 on the nominal arm and the three perturbed ones: ρ
and the exact margins of every breaking point at every one of them): where it is unstable or short of its
margins, the worst of those configurations (the worst of each binding constraint first, up to
``refinement_configurations`` per arm) join that arm's checks, margins included, the other candidates are
re-judged there (their simulations stand), and the simplex searches again from the best that still passes, for
up to ``refinement_rounds`` rounds (:mod:`.refinement` says why the worst and not all). A candidate that passes
the screen everywhere is verified in full (:func:`~pa10_tuning.certificates.linear.verify_arms`: the disk
margins and the margins confirmed by the eigenvalues too) and gets the Lyapunov function (the ones found before
first, the semidefinite program only if they fail); the first certified on all four is recommended. The README
gives the measured outcome on the PA10's default task.

**Evidence.** The recommended set's tightest loops (arm, breaking point, joint, gain and phase margins) and
the same set with every loop 25 % faster, simulated and checked (:func:`why_not_better`): what it would gain
and which constraint it breaks. Every evaluated candidate that met the constraints, with its uniform gain
margin in K along the task, forms the trade-off (the Pareto front of RMS(p̃) against the margin), with the
chapter's set of the same case on it.
"""

from .options import Case, TrackingOptions
from .problem import Candidate, Problem, every_arm, pareto_front, perturbed_arms
from .refinement import _short_of
from .result import (
    TrackingResult,
    binding_margins,
    format_ranking,
    format_tracking,
    ranking,
    refinement_text,
    why_not_better,
)
from .synthesis import synthesize_tracking

__all__ = [
    "Candidate",
    "Case",
    "Problem",
    "TrackingOptions",
    "TrackingResult",
    "_short_of",
    "binding_margins",
    "every_arm",
    "format_ranking",
    "format_tracking",
    "pareto_front",
    "perturbed_arms",
    "ranking",
    "refinement_text",
    "synthesize_tracking",
    "why_not_better",
]
