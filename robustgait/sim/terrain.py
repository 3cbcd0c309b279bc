"""Seeded rough terrain of randomly placed box blocks.

The rough-terrain scene of the validation stage (DESIGN §2 "validate") is a flat floor with
axis-aligned box blocks scattered over a strip in front of the robot. Everything is drawn from
one ``numpy.random.Generator`` seeded by :attr:`BlockTerrain.seed`, so the same record always
gives the same blocks (DESIGN convention "determinism").

The module knows nothing about the robot; :mod:`robustgait.sim.a1` places the blocks in a scene.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robustgait.errors import UserError

__all__ = ["BlockTerrain", "Blocks", "TerrainConfigError", "blocks_mjcf", "generate_blocks"]


class TerrainConfigError(UserError, ValueError):
    """A terrain record has a field outside its valid range (the message names field and fix)."""


@dataclass(frozen=True)
class BlockTerrain:
    """Parameters of a block terrain (all lengths in metres).

    Blocks are axis-aligned boxes resting on the floor. Their footprint centres are uniform over
    the strip ``x in [start_x_m, start_x_m + length_m]``, ``|y| <= width_m / 2`` (a block may
    stick out of the strip by half its footprint); footprint side lengths are uniform in
    ``[min_block_size_m, max_block_size_m]``, heights uniform in
    ``[block_height_m * (1 - height_spread), block_height_m]``. The number of blocks is chosen
    so that the summed footprint area is ``coverage`` times the strip area (overlaps allowed).

    Attributes
    ----------
    length_m : float
        Length of the strip along +x (default 30 m).
    width_m : float
        Lateral width of the strip, centred on y = 0.
    start_x_m : float
        Where the strip starts; keep it clear of the robot's standing footprint (the front feet
        stand at x = 0.183 m, the robot is placed at x = 0).
    block_height_m : float
        Largest block height (default 5 cm).
    height_spread : float
        Fraction in [0, 1); 0 makes every block exactly ``block_height_m`` high.
    min_block_size_m, max_block_size_m : float
        Range of the footprint side lengths (full lengths, not half-sizes).
    coverage : float
        Summed footprint area over strip area, in (0, 1].
    seed : int
        Seed of the generator.
    """

    length_m: float = 30.0
    width_m: float = 1.5
    start_x_m: float = 0.6
    block_height_m: float = 0.05
    height_spread: float = 0.0
    min_block_size_m: float = 0.10
    max_block_size_m: float = 0.30
    coverage: float = 0.35
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.length_m > 0:
            raise TerrainConfigError(
                f"length_m must be > 0 (got {self.length_m}); give the strip length in metres, "
                "e.g. 30"
            )
        if not self.width_m > 0:
            raise TerrainConfigError(
                f"width_m must be > 0 (got {self.width_m}); give the strip width in metres, "
                "e.g. 1.5"
            )
        if not self.block_height_m > 0:
            raise TerrainConfigError(
                f"block_height_m must be > 0 (got {self.block_height_m}); use the flat scene "
                "(terrain=None) for no blocks"
            )
        if not 0.0 <= self.height_spread < 1.0:
            raise TerrainConfigError(
                f"height_spread must be in [0, 1) (got {self.height_spread}); 0 gives equal heights"
            )
        if not 0 < self.min_block_size_m <= self.max_block_size_m:
            raise TerrainConfigError(
                "min_block_size_m must satisfy 0 < min_block_size_m <= max_block_size_m "
                f"(got {self.min_block_size_m}, {self.max_block_size_m}); swap or fix the sizes"
            )
        if not 0 < self.coverage <= 1.0:
            raise TerrainConfigError(
                f"coverage must be in (0, 1] (got {self.coverage}); e.g. 0.35 covers 35 % "
                "of the strip"
            )
        if self.seed < 0:
            raise TerrainConfigError(
                f"seed must be >= 0 (got {self.seed}); use any non-negative int"
            )

    @property
    def n_blocks(self) -> int:
        """Number of blocks implied by ``coverage`` and the mean footprint area."""
        lo, hi = self.min_block_size_m, self.max_block_size_m
        mean_side_sq = (lo * lo + lo * hi + hi * hi) / 3.0  # E[s^2] for s ~ U(lo, hi)
        return max(1, math.ceil(self.coverage * self.length_m * self.width_m / mean_side_sq))


@dataclass(frozen=True)
class Blocks:
    """Generated blocks: ``centre_m`` (n, 3) world box centres, ``half_size_m`` (n, 3)."""

    centre_m: np.ndarray
    half_size_m: np.ndarray

    def __len__(self) -> int:
        return int(self.centre_m.shape[0])

    def height_at(self, x_m: float, y_m: float) -> float:
        """Terrain height (m) at a world point: the top of the highest block covering it, else 0."""
        inside = np.all(
            np.abs(self.centre_m[:, :2] - np.array([x_m, y_m])) <= self.half_size_m[:, :2], axis=1
        )
        if not np.any(inside):
            return 0.0
        return float(np.max(self.centre_m[inside, 2] + self.half_size_m[inside, 2]))


def generate_blocks(terrain: BlockTerrain) -> Blocks:
    """Draw the blocks of ``terrain`` from its seeded generator (same record, same blocks)."""
    rng = np.random.default_rng(terrain.seed)
    n = terrain.n_blocks
    x = terrain.start_x_m + rng.uniform(0.0, terrain.length_m, n)
    y = rng.uniform(-0.5 * terrain.width_m, 0.5 * terrain.width_m, n)
    sides = rng.uniform(terrain.min_block_size_m, terrain.max_block_size_m, (n, 2))
    heights = terrain.block_height_m * (1.0 - terrain.height_spread * rng.uniform(0.0, 1.0, n))
    order = np.argsort(x, kind="stable")  # sorted along the strip: readable MJCF, same set
    half = np.column_stack([0.5 * sides, 0.5 * heights])[order]
    centre = np.column_stack([x, y, 0.5 * heights])[order]
    return Blocks(centre_m=centre, half_size_m=half)


def blocks_mjcf(blocks: Blocks, *, rgba: str = "0.55 0.5 0.45 1", indent: str = "    ") -> str:
    """MJCF ``<geom>`` lines (static world boxes named ``block_0000`` ...) for ``blocks``.

    The geoms collide with the robot only (``contype=0 conaffinity=1``, as the floor), so blocks
    never generate contacts among themselves.
    """
    lines = []
    for i, (c, h) in enumerate(zip(blocks.centre_m, blocks.half_size_m, strict=True)):
        lines.append(
            f'{indent}<geom name="block_{i:04d}" type="box" '
            f'pos="{c[0]:.6g} {c[1]:.6g} {c[2]:.6g}" size="{h[0]:.6g} {h[1]:.6g} {h[2]:.6g}" '
            f'contype="0" conaffinity="1" rgba="{rgba}"/>'
        )
    return "\n".join(lines)
