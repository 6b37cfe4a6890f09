"""Named scenarios: a field and a drive along it, irregularities drawn from a seed."""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import Any

import numpy as np

from windrow_centerline.sim.field import Field, HeightRaster, Windrow, Wobble
from windrow_centerline.sim.motion import Drive, Oscillation, SteeredDrive

DESCRIPTIONS = {
    'straight': 'a straight windrow, the tractor wandering +-10 cm and +-1.5 degrees about it',
    'curve': 'a gently curving windrow (2 m over 60 m, radius down to about 45 m)',
    's_curves': 'S-curves: the windrow bends 3 m one way and back over every 60 m, radius down to 30 m',
    'offset': 'the tractor 0.5 m right of the windrow and turned 4 degrees to it',
    'end': 'the windrow ends halfway through the slice',
    'gaps': 'the windrow has gaps of 2-3 m',
    'two-windrows': 'a neighbouring windrow 3.5 m to the left',
    'slope': 'ground sloping 6 % across and 3 % along the drive',
    'yawed': 'the tractor turned 10 degrees to the windrow (crossing it over the slice)',
    'irregular': 'a lumpy windrow as a real one measured: centre meander 6 cm, width and height +-10 %',
    'irregular_stress': 'a lumpier windrow than measured: centre meander 6 cm, width and height +-25 %',
    'headland': 'halfway through, the tractor turns left off the windrow (90 degrees in 4 s) as at a headland',
    'empty': 'a mown field with stubble and no windrow (the tractor drives straight across it)',
    'next_windrow': ('windrows 4-8 m apart; past the end of the first the tractor turns round to the left on the '
                     'headland and comes back between the second and the third'),
}
NAMES = tuple(DESCRIPTIONS)
# The S-curves' smallest radius [m] and the length of one bend and back [m].
S_CURVE_RADIUS, S_CURVE_LENGTH = 30.0, 60.0
# The lumpy windrows' section variation (RMS share of width and height): a real windrow's, and a stress.
IRREGULAR_SECTION = {'irregular': 0.10, 'irregular_stress': 0.25}


@dataclass(frozen=True)
class Scenario:
    name: str
    surface: Field
    drive: Drive | SteeredDrive  # steered: a closed-loop drive (evaluation.drive_matrix)
    seconds: float

    @property
    def followed(self) -> Windrow:
        return self.drive.windrow

    def distance(self) -> float:
        return self.drive.speed * self.seconds

    def raster(self, margin: float = 30.0) -> HeightRaster:
        """The field rasterized over the whole drive, ``margin`` to the sides and behind, and
        ``margin`` plus 10 m ahead of the end (what the sensors can see of it)."""
        ends = self.followed.course(np.array([self.drive.start_y, self.drive.start_y + self.distance()]))
        x_range = [float(ends.min()) - margin, float(ends.max()) + margin]
        y_range = [self.drive.start_y - margin / 2, self.drive.start_y + self.distance() + margin + 10.0]
        if math.isfinite(self.drive.turn_start):  # a drive turning round: wherever it goes, as far around
            path = np.array([self.drive.vehicle_to_world(t, self.surface).translation[:2]
                             for t in np.linspace(0.0, self.seconds, 64)])
            x_range = [min(x_range[0], path[:, 0].min() - margin), max(x_range[1], path[:, 0].max() + margin)]
            y_range = [min(y_range[0], path[:, 1].min() - margin), max(y_range[1], path[:, 1].max() + margin)]
        return HeightRaster.build(self.surface, (x_range[0], x_range[1]), (y_range[0], y_range[1]))


def next_windrow_field(rng: np.random.Generator, first: Windrow, seconds: float, speed: float
                       ) -> tuple[Windrow, tuple[Windrow, ...], dict]:
    """The next_windrow scenario's field and turn: the followed windrow and two more to its left
    (-X) 4-8 m apart, all ending 4 m before the tractor, a third of the way into the drive, turns
    round to the left on a half circle; it lands between the second and the third, a third of
    their spacing from one of them (the drive's turn fields)."""
    spacings = rng.uniform(4.0, 8.0, 2)
    turn_start = seconds / 3
    end = speed * turn_start - 4.0  # the headland: 4 m of stubble before the turn
    followed = replace(first, end=end)
    others = tuple(irregular_windrow(rng, x0=-float(x0), end=end) for x0 in np.cumsum(spacings))
    # a third (or two thirds) of the way from the second windrow to the third: nearer one of them
    landing = float(spacings[0] + spacings[1] * (1 / 3 if rng.random() < 0.5 else 2 / 3))
    return followed, others, {'turn_start': turn_start, 'turn_rate': speed / (landing / 2), 'turn_angle': math.pi}


def irregular_windrow(rng: np.random.Generator, **fields) -> Windrow:
    """A windrow with hay-like irregularity: centre meander ~2 cm, width and height +-10 %."""
    base = Windrow(
        width=float(rng.uniform(1.3, 1.8)),
        height=float(rng.uniform(0.3, 0.5)),
        meander=Wobble.random(rng, 0.02, (3.0, 12.0)),
        width_wobble=Wobble.random(rng, 0.08, (2.0, 10.0)),
        height_wobble=Wobble.random(rng, 0.08, (1.5, 8.0)),
    )
    return replace(base, **fields)


# How far the followed windrow's irregularity may be set (RMS): beyond these the crest of a
# +-section windrow falls to the ground (its 4 terms can add to 2.8 x the RMS) or the meander
# leaves the grid's width.
MAX_MEANDER = 0.2  # [m]
MAX_SECTION = 0.35  # share of the width and height


def check_irregularity(meander: float | None, section: float | None) -> None:
    """ValueError naming what is out of range (see build)."""
    if meander is not None and not 0.0 <= meander <= MAX_MEANDER:
        msg = f'meander {meander} m is outside 0-{MAX_MEANDER:g} m (RMS of the windrow centre\'s wander)'
        raise ValueError(msg)
    if section is not None and not 0.0 <= section <= MAX_SECTION:
        msg = f'section variation {section} is outside 0-{MAX_SECTION:g} (RMS share of the width and height)'
        raise ValueError(msg)


def build(name: str, seconds: float = 10.0, seed: int = 0, speed_kmh: float | None = None,
          meander: float | None = None, section: float | None = None) -> Scenario:
    """The scenario ``name`` (one of NAMES) lasting ``seconds``; ``speed_kmh`` overrides its speed,
    ``meander`` [m] and ``section`` (a share) the RMS of the followed windrow's centre meander and
    of its width and height variation, with the shapes the seed drew kept."""
    if name not in DESCRIPTIONS:
        msg = f"unknown scenario '{name}' (choose from {', '.join(NAMES)})"
        raise ValueError(msg)
    if speed_kmh is not None and not 1.0 <= speed_kmh <= 30.0:
        msg = f'speed {speed_kmh} km/h is outside 1-30 km/h'
        raise ValueError(msg)
    check_irregularity(meander, section)
    rng = np.random.default_rng(seed)
    windrow = irregular_windrow(rng)
    drive, surface = _base_drive(rng)
    windrow, others = _shaped(name, rng, windrow, drive, surface, seconds)
    if speed_kmh is not None:
        drive['speed'] = speed_kmh / 3.6
    if meander is not None:
        windrow = replace(windrow, meander=windrow.meander.with_rms(meander))
    if section is not None:
        windrow = replace(windrow, width_wobble=windrow.width_wobble.with_rms(section),
                          height_wobble=windrow.height_wobble.with_rms(section))
    return Scenario(name, Field((windrow, *others), **surface), Drive(windrow, **drive), seconds)


def _base_drive(rng: np.random.Generator) -> tuple[dict[str, Any], dict[str, Any]]:
    """Every scenario's drive (10 km/h, wandering about the windrow) and surface, as Drive's and Field's fields."""
    speed = 10 / 3.6
    drive: dict[str, Any] = dict(
        speed=speed,
        offset=Oscillation(0.0, 0.10, float(rng.uniform(6, 10)), float(rng.uniform(0, 6))),
        yaw=Oscillation(0.0, math.radians(1.5), float(rng.uniform(5, 9)), float(rng.uniform(0, 6))),
        roll=Oscillation(0.0, math.radians(1.0), float(rng.uniform(2, 4)), float(rng.uniform(0, 6))),
        pitch=Oscillation(0.0, math.radians(0.5), float(rng.uniform(1.5, 3)), float(rng.uniform(0, 6))),
    )
    surface: dict[str, Any] = dict(slope_x=0.01, slope_y=0.005, roughness=Wobble.random(rng, 0.015, (1.5, 8.0), two_d=True),
                   stubble=0.04)
    return drive, surface


def _shaped(name: str, rng: np.random.Generator, windrow: Windrow, drive: dict[str, Any], surface: dict[str, Any],
            seconds: float) -> tuple[Windrow, tuple[Windrow, ...]]:
    """The scenario's own changes to the windrow, the drive and the surface (those two in place);
    returns the followed windrow and the others."""
    others: tuple[Windrow, ...] = ()
    travel = drive['speed'] * seconds
    if name == 'curve':
        windrow = replace(windrow, bend=2.0, bend_length=60.0)
        drive['speed'] = 8 / 3.6
    elif name == 's_curves':
        # the course bends as bend * (1 - cos(2 pi Y / length)): its curvature peaks at bend (2 pi / length)^2
        bend = S_CURVE_LENGTH**2 / (4 * math.pi**2 * S_CURVE_RADIUS)
        windrow = replace(windrow, bend=bend, bend_length=S_CURVE_LENGTH)
    elif name == 'offset':
        drive['offset'] = Oscillation(0.5, 0.05, 8.0)
        drive['yaw'] = Oscillation(math.radians(4.0), math.radians(0.5), 7.0)
    elif name == 'end':
        windrow = replace(windrow, end=travel / 2 + 6.0)  # the hay in view runs out halfway
    elif name == 'gaps':
        starts = np.arange(8.0, travel + 20.0, 10.0) + rng.uniform(-1, 1, int(np.ceil((travel + 12) / 10)))
        windrow = replace(windrow, gaps=tuple((float(s), float(s + rng.uniform(2, 3))) for s in starts))
    elif name == 'two-windrows':
        others = (irregular_windrow(rng, x0=-3.5),)
    elif name == 'slope':
        surface.update(slope_x=0.06, slope_y=0.03)
    elif name == 'yawed':
        drive['yaw'] = Oscillation(math.radians(10.0), math.radians(0.5), 7.0)
        drive['offset'] = Oscillation(1.2, 0.05, 8.0)  # it crosses the row about 7 m ahead
    elif name == 'headland':
        drive.update(turn_start=seconds / 2, turn_rate=math.radians(90.0) / 4.0)
    elif name == 'empty':
        windrow = replace(windrow, end=-1e9)  # the course the tractor drives, without hay on it
    elif name == 'next_windrow':
        drive['speed'] = 8 / 3.6
        windrow, others, turn = next_windrow_field(rng, windrow, seconds, drive['speed'])
        drive.update(turn)
    elif name in IRREGULAR_SECTION:
        windrow = replace(windrow, meander=Wobble.random(rng, 0.06, (2.0, 8.0)),
                          width_wobble=Wobble.random(rng, IRREGULAR_SECTION[name], (1.5, 6.0)),
                          height_wobble=Wobble.random(rng, IRREGULAR_SECTION[name], (1.0, 5.0)))
    return windrow, others
