"""Which windrow is followed (no rclpy): the one ``follow`` asks for when one is found, and a move
to a neighbour on request (~/select)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from windrow_centerline.choices import Side
from windrow_centerline.detection.centerline import Centerline
from windrow_centerline.settings import GuidanceSettings

# A windrow whose centre lies within this [m] of the vehicle's forward axis is ahead: it counts as
# on either side (windrows are 1-2 m wide and lie 4-8 m apart).
AHEAD = 1.0


@dataclass(frozen=True)
class Move:
    """A move onto a neighbour: the track's lateral shift [m] (0: none) and its variance [m^2]."""

    shift: float
    variance: float


class WindrowSelector:
    """Reads the neighbours the detector saw beside the followed ridge (Centerline.neighbours) to
    say which windrow ``follow`` takes and where a move to a side goes. ``lateral_sign`` as the
    tracker's (+1: the lateral axis points right)."""

    def __init__(self, settings: GuidanceSettings, lateral_sign: float) -> None:
        self.settings, self.lateral_sign = settings, lateral_sign
        self.wanted: float | None = None  # while lost: the lateral of the windrow ``follow`` asks for

    def _left_of(self, lateral: np.ndarray) -> np.ndarray:
        """How far left of the vehicle's forward axis ``lateral`` lies."""
        return -self.lateral_sign * np.asarray(lateral, dtype=np.float64)

    def _side_column(self, side: str) -> int:
        """The column of Centerline.neighbours that lies on ``side`` (left or right): 0 holds the
        lower lateral, which is left where the lateral axis points right (Vario x)."""
        return 0 if (side == Side.LEFT) == (self.lateral_sign > 0) else 1

    def _neighbour_offsets(self, side: str, lines: Sequence[Centerline]) -> np.ndarray:
        """Per row of ``lines`` (the fresh sensors' latest): how far [m, lateral] the next ridge on
        ``side`` lies from the followed one (rows without one left out)."""
        column = self._side_column(side)
        offsets = [line.neighbours[:, column] - line.lateral_raw
                   for line in lines if line.neighbours is not None and len(line)]
        found = np.concatenate(offsets) if offsets else np.empty(0)
        return found[np.isfinite(found)]

    def refusal(self, side: str, following: bool, lines: Sequence[Centerline]) -> str | None:
        """Why a move to ``side`` would be refused (None: it would not), changing nothing: not a
        side, or following and no neighbour seen on that side."""
        if side not in tuple(Side):
            return f"'{side}' is not one of {', '.join(Side)}"
        if side == Side.NEAREST or not following:
            return None
        seen, needed = self._neighbour_offsets(side, lines).size, self.settings.min_rows
        if seen >= needed:
            return None
        return (f'{side}: refused, no windrow seen on the {side} of the followed one ({seen} rows, {needed} needed; '
                'a grid wider than the windrow spacing sees them): kept')

    def move(self, side: str, lines: Sequence[Centerline], lateral_ahead: float) -> Move:
        """The move to ``side``; nearest: onto whichever of the followed windrow (at
        ``lateral_ahead``, the track's lateral at the look-ahead) and its neighbours lies nearest
        the vehicle's axis."""
        if side != Side.NEAREST:
            return self._move_to(side, lines)
        candidates = [(abs(lateral_ahead), Move(0.0, 0.0))]
        for beside in (Side.LEFT, Side.RIGHT):
            if self._neighbour_offsets(beside, lines).size >= self.settings.min_rows:
                move = self._move_to(beside, lines)
                candidates.append((abs(lateral_ahead + move.shift), move))
        return min(candidates, key=lambda candidate: (candidate[0], candidate[1].shift, candidate[1].variance))[1]

    def _move_to(self, side: str, lines: Sequence[Centerline]) -> Move:
        """Onto the neighbour on ``side``: the median of the rows' offsets, their variance (0 with one row)."""
        offsets = self._neighbour_offsets(side, lines)
        return Move(float(np.median(offsets)), float(np.var(offsets)) if offsets.size > 1 else 0.0)

    def takes(self, line: Centerline) -> tuple[bool, str]:
        """While lost, whether ``line`` (a found windrow) is one ``follow`` takes: any with
        nearest; with left / right one ahead (within AHEAD of the axis) or on that side. If not
        and a neighbour lies on that side, the next clouds look for that one (``wanted``).
        Returns (taken, what was decided; empty when taken)."""
        side = self.settings.follow
        if side == Side.NEAREST or not len(line):
            return True, ''
        left = float(np.median(self._left_of(line.lateral_raw)))
        if abs(left) <= AHEAD or (left > 0) == (side == Side.LEFT):
            return True, ''
        beside = line.neighbours[:, self._side_column(side)] if line.neighbours is not None else np.empty(0)
        beside = beside[np.isfinite(beside)]
        self.wanted = float(np.median(beside)) if beside.size >= self.settings.min_rows else None
        found_on = Side.LEFT if left > 0 else Side.RIGHT
        return False, (f'follow {side}: the windrow found lies {abs(left):.2f} m to the {found_on}, '
                       + ('looking for the one beside it' if self.wanted is not None else 'not taken'))
