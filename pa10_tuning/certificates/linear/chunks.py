"""Frozen plants in fixed chunks of configurations, built where an executor runs its pieces and kept there
(docs/theory.md §15.1): what lets the certificate's checks spread over a Dask cluster
(:mod:`pa10_tuning.cluster`) without shipping plants back and forth.

A chunk is at most :data:`CHUNK_CONFIGURATIONS` configurations of one arm, in the order given; which chunk a
configuration falls in depends only on the configurations, never on the number of workers, so every result
computed chunk by chunk is the same on one worker as on many. :class:`ChunkedPlants` remembers the chunks it had
built (by arm, plant key and configurations) and where each configuration lies in them. With an inner loop that
uses the controller's nominal model (``pi+gravity``, ``scheduled``) every chunk of every arm is built with the one
model the plant key names (:attr:`ChunkedPlants.model`, placed on the executor once).
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...robot import Robot
from .plant import FrozenPlant, PlantKey, build_plants

#: Configurations per chunk: about 50–100 ms of checks per chunk and candidate, far above a Dask task's
#: millisecond, while the 600 configurations of a verification still make 12 chunks per arm.
CHUNK_CONFIGURATIONS = 50


@dataclass(eq=False)
class PlantChunk:
    """The frozen plants of one arm at a few configurations, and the results kept for them that depend on the plant
    alone (the drive-torque margins: :func:`~.verify.fixed_margins`). It lives where it was built; the results it
    keeps are the same wherever they are computed.

    Attributes:
        plants: The plants, in the order of the configurations.
    """

    plants: tuple[FrozenPlant, ...]
    _fixed: dict[tuple[int, str], Any] = field(default_factory=dict, repr=False)

    def fixed(self, plant: FrozenPlant, what: str) -> Any:
        """A result kept for ``plant`` under ``what`` (None if none)."""
        return self._fixed.get((id(plant), what))

    def keep(self, plant: FrozenPlant, what: str, result: Any) -> None:
        """Keep a result that depends on ``plant`` alone."""
        self._fixed[(id(plant), what)] = result

    def __len__(self) -> int:
        return len(self.plants)


def build_chunk(robot: Robot, configurations: np.ndarray, key: PlantKey, model: Robot | None = None) -> PlantChunk:
    """The plants of ``robot`` at ``configurations`` [rad] (K, n), as one chunk (a piece of work for an executor);
    ``model``: the controller's nominal model (default: ``robot`` itself, :func:`~.plant.build_plants`)."""
    return PlantChunk(tuple(build_plants(robot, configurations, key, model=model)))


def chunk_bounds(count: int, size: int = CHUNK_CONFIGURATIONS) -> list[range]:
    """The rows of each chunk of ``count`` configurations: consecutive runs of ``size``, the last shorter."""
    return [range(start, min(count, start + size)) for start in range(0, count, size)]


def _digest(configurations: np.ndarray) -> str:
    return hashlib.sha1(np.ascontiguousarray(configurations, dtype=float).tobytes()).hexdigest()


@dataclass(eq=False)
class ChunkedPlants:
    """The frozen plants of several arms, in chunks built on an executor (:mod:`pa10_tuning.cluster`) and kept
    there, for one plant key. Shared by every gain set checked at those configurations: the candidates and rounds
    of a synthesis, the verifications of the chapter's sets.

    Attributes:
        executor: Where the chunks are built and kept.
        key: The plant key of every chunk.
        model: The controller's nominal model every arm's plants are built with, the one ``key`` names (None: each
            arm is its own, or the architecture uses none).
    """

    executor: Any
    key: PlantKey
    model: Robot | None = None
    _robots: dict[int, tuple[Robot, Any]] = field(default_factory=dict, repr=False)
    _chunks: dict[tuple[int, str], Any] = field(default_factory=dict, repr=False)
    _where: dict[tuple[int, bytes], tuple[Any, int]] = field(default_factory=dict, repr=False)

    def robot(self, robot: Robot) -> Any:
        """The executor's handle to ``robot`` (placed once)."""
        if id(robot) not in self._robots:
            self._robots[id(robot)] = (robot, self.executor.scatter(robot))
        return self._robots[id(robot)][1]

    def chunks(self, robot: Robot, configurations: np.ndarray) -> list[Any]:
        """Handles to the chunks of ``robot``'s plants at ``configurations`` [rad] (K, n), in order (those already
        built for these very configurations are reused, the others are submitted)."""
        configurations = np.atleast_2d(np.asarray(configurations, dtype=float))
        handles = []
        for rows in chunk_bounds(len(configurations)):
            part = configurations[rows.start : rows.stop]
            name = (id(robot), _digest(part))
            if name not in self._chunks:
                model = None if self.model is None else self.robot(self.model)
                self._chunks[name] = self.executor.submit(build_chunk, self.robot(robot), part, self.key, model)
                for row, q in enumerate(part):
                    self._where.setdefault((id(robot), np.ascontiguousarray(q).tobytes()), (self._chunks[name], row))
            handles.append(self._chunks[name])
        return handles

    def locate(self, robot: Robot, q: np.ndarray) -> tuple[Any, int] | None:
        """The chunk holding ``robot``'s plant at ``q`` [rad] and its row there (None: not built)."""
        return self._where.get((id(robot), np.ascontiguousarray(np.asarray(q, dtype=float)).tobytes()))

    def plants(self, robot: Robot, configurations: np.ndarray) -> list[FrozenPlant]:
        """The plants themselves (gathered from the executor), in order."""
        chunks: Sequence[PlantChunk] = self.executor.gather(self.chunks(robot, configurations))
        return [plant for chunk in chunks for plant in chunk.plants]
