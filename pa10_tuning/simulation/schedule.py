"""The random streams of a sampled run and, drawn from them ahead of time, its frame schedule.

A run of :func:`~pa10_tuning.simulation.simulate` seeded with ``noise_seed`` has three streams, spawned from
``numpy.random.SeedSequence(noise_seed)`` in this order: the speed noise, the period jitter, the lost 'C'
frames (:func:`random_streams`). The Python path draws from them as the session goes; the compiled twin
(:mod:`.compiled`) gets the same draws as arrays (:func:`frame_schedule`). numpy's generators give the same
numbers drawn one at a time or as one array, so both paths see identical runs.

The drive ticks the cabinet runs after frame k follow from the frames' send instants exactly as
:meth:`~pa10_tuning.emulator.Cabinet.advance` counts them: the requested time accumulates in whole nanoseconds
(``round(duration_s x 1e9)``, ties to even), and the ticks due are ``requested_ns // tick_ns``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_NS_PER_S = 1_000_000_000
#: The jitter of a frame's send instant is truncated at this share of a period, so that frames keep their order.
JITTER_LIMIT_SHARE = 0.45


def random_streams(noise_seed: int) -> tuple[np.random.Generator, np.random.Generator, np.random.Generator]:
    """The generators of a run's speed noise, period jitter and lost frames, spawned from ``noise_seed``."""
    noise, jitter, loss = np.random.SeedSequence(noise_seed).spawn(3)
    return np.random.default_rng(noise), np.random.default_rng(jitter), np.random.default_rng(loss)


@dataclass(frozen=True, eq=False)
class FrameSchedule:
    """What a run's randomness and timing make of its frames, k = 0..K.

    Attributes:
        ticks_after: Drive ticks the cabinet runs after frame k (between its 'C' and the next), (K + 1,) int64.
        loss_draws: The uniform draw of frame k's 'C' on its way to the cabinet (lost when below the
            probability), (K + 1,); empty without losses.
        noise_draws: The speed noise of the r-th measured reply [rad/s], (K + 1, n); empty without noise.
    """

    ticks_after: np.ndarray
    loss_draws: np.ndarray
    noise_draws: np.ndarray


def frame_schedule(
    *,
    frames: int,
    period_s: float,
    tick_s: float,
    jitter_s: float,
    lost_frame_probability: float,
    velocity_noise_rad_s: float,
    n: int,
    noise_seed: int,
) -> FrameSchedule:
    """The schedule of ``frames`` frames of period ``period_s`` [s] on a cabinet ticking every ``tick_s`` [s].

    Frame k + 1 leaves at ``(k + 1) T + e_{k+1}`` with ``e ~ N(0, jitter_s²)`` truncated at
    ±:data:`JITTER_LIMIT_SHARE` T (none without jitter); the cabinet advances by the time between two frames.
    """
    noise_rng, jitter_rng, loss_rng = random_streams(noise_seed)
    if jitter_s > 0:
        limit = JITTER_LIMIT_SHARE * period_s
        following = np.clip(jitter_rng.normal(0.0, jitter_s, frames), -limit, limit)
        previous = np.concatenate([[0.0], following[:-1]])
        durations = period_s + following - previous
    else:
        durations = np.full(frames, period_s)
    requested = np.cumsum(np.rint(durations * _NS_PER_S).astype(np.int64))
    due = requested // round(tick_s * _NS_PER_S)
    loss = loss_rng.random(frames) if lost_frame_probability > 0 else np.zeros(0)
    noise = noise_rng.normal(0.0, velocity_noise_rad_s, (frames, n)) if velocity_noise_rad_s > 0 else np.zeros((0, n))
    return FrameSchedule(np.diff(due, prepend=0).astype(np.int64), loss, noise)
