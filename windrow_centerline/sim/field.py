"""The field: ground with slope, roughness and stubble, and windrows with irregular sections."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class Wobble:
    """A smooth random function of one or two coordinates: a sum of a few sinusoids."""

    amplitudes: tuple[float, ...] = ()
    wavenumbers: tuple[tuple[float, float], ...] = ()  # (k_x, k_y) in rad/m
    phases: tuple[float, ...] = ()

    @classmethod
    def random(cls, rng: np.random.Generator, amplitude: float, wavelengths: tuple[float, float],
               terms: int = 4, two_d: bool = False) -> Wobble:
        """Terms of random direction (if two_d) and wavelength in the range; RMS ~ amplitude."""
        if amplitude <= 0:
            return cls()
        lengths = rng.uniform(*wavelengths, terms)
        angles = rng.uniform(0, 2 * np.pi, terms) if two_d else np.full(terms, np.pi / 2)
        k = 2 * np.pi / lengths
        return cls(tuple(np.full(terms, amplitude * math.sqrt(2.0 / terms))),
                   tuple(zip(k * np.cos(angles), k * np.sin(angles))),
                   tuple(rng.uniform(0, 2 * np.pi, terms)))

    @property
    def bound(self) -> float:
        return float(sum(abs(a) for a in self.amplitudes))

    @property
    def rms(self) -> float:
        """RMS over a long run (sinusoids of different wavelengths add in quadrature)."""
        return math.sqrt(sum(a * a for a in self.amplitudes) / 2)

    def with_rms(self, rms: float) -> Wobble:
        """The same shape (wavenumbers, phases) scaled to ``rms``."""
        if rms == 0:
            return Wobble()
        if not self.amplitudes:
            msg = 'a wobble without terms has no shape to scale'
            raise ValueError(msg)
        factor = rms / self.rms
        return replace(self, amplitudes=tuple(a * factor for a in self.amplitudes))

    def __call__(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        out = np.zeros(np.broadcast(x, y).shape)
        for a, (kx, ky), p in zip(self.amplitudes, self.wavenumbers, self.phases):
            out += a * np.cos(kx * x + ky * y + p)
        return out


@dataclass(frozen=True)
class Windrow:
    """One windrow along Y. Centre X = x0 + slope * Y + bend * (1 - cos(2 pi Y / bend_length)),
    plus a small irregular meander; a section of width and height that vary along it."""

    x0: float = 0.0
    slope: float = 0.0  # dX/dY of the straight part (tan of its heading)
    bend: float = 0.0  # amplitude [m] of the gentle curve
    bend_length: float = 80.0  # [m]
    width: float = 1.5  # base width [m], 1.0-2.0
    height: float = 0.4  # crest height [m], 0.2-0.6
    meander: Wobble = field(default_factory=Wobble)  # irregular centre offset [m] along Y
    width_wobble: Wobble = field(default_factory=Wobble)  # relative
    height_wobble: Wobble = field(default_factory=Wobble)  # relative
    start: float = -math.inf  # Y where it begins
    end: float = math.inf  # Y where it ends
    gaps: tuple[tuple[float, float], ...] = ()  # (Y from, Y to) without hay
    taper: float = 0.5  # [m] over which the ends and gaps fall to zero

    def course(self, y: np.ndarray | float) -> np.ndarray:
        """The row's smooth course X at Y (what a driver follows), without the meander."""
        y = np.asarray(y, dtype=np.float64)
        return self.x0 + self.slope * y + self.bend * (1 - np.cos(2 * np.pi * y / self.bend_length))

    def course_direction(self, y: np.ndarray | float) -> np.ndarray:
        """dX/dY of the course."""
        y = np.asarray(y, dtype=np.float64)
        return self.slope + self.bend * 2 * np.pi / self.bend_length * np.sin(2 * np.pi * y / self.bend_length)

    def centre(self, y: np.ndarray) -> np.ndarray:
        """True lateral centre X at Y (the centreline the detector should find): the course
        plus the meander of the hay."""
        y = np.asarray(y, dtype=np.float64)
        return self.course(y) + self.meander(np.zeros_like(y), y)

    def presence(self, y: np.ndarray) -> np.ndarray:
        """1 where there is hay along the row, 0 in gaps and beyond the ends, ramps between."""
        y = np.asarray(y, dtype=np.float64)
        ramp = np.clip((y - self.start) / self.taper, 0, 1) * np.clip((self.end - y) / self.taper, 0, 1)
        for low, high in self.gaps:
            inside = np.clip(np.minimum(y - low, high - y) / self.taper, 0, 1)
            ramp = ramp * (1 - inside)
        return ramp

    def section(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(width, height) at Y, irregularities and presence applied."""
        zero = np.zeros_like(np.asarray(y, dtype=np.float64))
        width = self.width * (1 + self.width_wobble(zero, y))
        height = self.height * (1 + self.height_wobble(zero, y)) * self.presence(y)
        return width, height

    def height_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Hay height above the ground: a rounded parabolic section across the row."""
        width, height = self.section(y)
        across = (x - self.centre(y)) / np.sqrt(1 + self.course_direction(y) ** 2)  # perpendicular distance
        return height * np.clip(1 - (2 * across / width) ** 2, 0, None) ** 0.8

    @property
    def max_height(self) -> float:
        return self.height * (1 + self.height_wobble.bound)


@dataclass(frozen=True)
class Field:
    """Ground plane Z = slope_x X + slope_y Y, roughness on it, stubble, and the windrows."""

    windrows: tuple[Windrow, ...] = ()
    slope_x: float = 0.0
    slope_y: float = 0.0
    roughness: Wobble = field(default_factory=Wobble)  # 2-D, [m]
    stubble: float = 0.03  # [m]: ground returns come from up to this high (cut stalks)

    def ground(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return self.slope_x * x + self.slope_y * y + self.roughness(x, y)

    def hay(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        out = np.zeros(np.broadcast(x, y).shape)
        for windrow in self.windrows:
            out = np.maximum(out, windrow.height_at(x, y))
        return out

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Surface height: ground plus hay (stubble is added per return, see sensors)."""
        return self.ground(x, y) + self.hay(x, y)

    @property
    def relief(self) -> tuple[float, float]:
        """Bounds of the surface above the ground plane: (lowest, highest)."""
        top = max((w.max_height for w in self.windrows), default=0.0)
        return -self.roughness.bound, top + self.roughness.bound


@dataclass(frozen=True)
class HeightRaster:
    """The field's surface above its ground plane, sampled on a grid for fast ray casting
    (bilinear in between: at 4 cm, the windrow section is reproduced to about a millimetre)."""

    x0: float
    y0: float
    cell: float
    relief: np.ndarray  # (ny, nx) float32: surface minus ground plane
    slope_x: float
    slope_y: float
    low: float
    high: float

    @classmethod
    def build(cls, surface: Field, x_range: tuple[float, float], y_range: tuple[float, float],
              cell: float = 0.04) -> HeightRaster:
        xs = np.arange(x_range[0], x_range[1] + cell, cell)
        ys = np.arange(y_range[0], y_range[1] + cell, cell)
        relief = np.empty((ys.size, xs.size), dtype=np.float32)
        for start in range(0, ys.size, 256):  # in bands, to keep memory flat
            band = ys[start:start + 256]
            gx, gy = np.meshgrid(xs, band)
            relief[start:start + band.size] = surface.height(gx, gy) - surface.slope_x * gx - surface.slope_y * gy
        low, high = surface.relief
        return cls(float(xs[0]), float(ys[0]), cell, relief, surface.slope_x, surface.slope_y, low, high)

    def _cells(self, x: np.ndarray, y: np.ndarray, offset: float) -> tuple[np.ndarray, ...]:
        fx = (x - self.x0) / self.cell + offset
        fy = (y - self.y0) / self.cell + offset
        ix = np.floor(fx).astype(np.int64)
        iy = np.floor(fy).astype(np.int64)
        ny, nx = self.relief.shape
        inside = (ix >= 0) & (iy >= 0) & (ix < nx - 1) & (iy < ny - 1)
        return fx, fy, np.where(inside, ix, 0), np.where(inside, iy, 0), inside

    def relief_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Bilinear lookup; outside the raster the relief is 0 (bare ground)."""
        fx, fy, ix, iy, inside = self._cells(x, y, 0.0)
        tx = (fx - ix).astype(np.float32)
        ty = (fy - iy).astype(np.float32)
        r = self.relief
        top = r[iy, ix] * (1 - tx) + r[iy, ix + 1] * tx
        bottom = r[iy + 1, ix] * (1 - tx) + r[iy + 1, ix + 1] * tx
        return np.where(inside, top * (1 - ty) + bottom * ty, 0.0)

    def nearest_relief(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Nearest-cell lookup: a quarter of the cost, for the coarse march."""
        _, _, ix, iy, inside = self._cells(x, y, 0.5)
        return np.where(inside, self.relief[iy, ix], 0.0)

    def cast(self, origin: np.ndarray, directions: np.ndarray, max_range: float, steps: int = 20,
             refine: int = 10) -> np.ndarray:
        """Distance along each unit direction (N, 3) from ``origin`` to the first surface hit;
        NaN where the ray misses within max_range.

        The ray can only meet the surface inside the slab between the lowest and highest
        relief above the ground plane: it is sampled there (nearest-cell heights), and the first
        crossing is then bisected on the bilinear surface.
        """
        normal_rate = directions[:, 2] - self.slope_x * directions[:, 0] - self.slope_y * directions[:, 1]
        height0 = origin[2] - self.slope_x * origin[0] - self.slope_y * origin[1]  # above the plane
        down = normal_rate < -1e-9
        margin = 0.01  # [m] around the slab, so a flat surface is inside it despite rounding
        with np.errstate(divide='ignore', invalid='ignore'):
            t_enter = np.where(down, (height0 - self.high - margin) / -normal_rate, np.inf)
            t_exit = np.where(down, (height0 - self.low + margin) / -normal_rate, np.inf)
        t_enter = np.maximum(t_enter, 0.0)
        active = np.flatnonzero(down & (t_enter < max_range))
        result = np.full(directions.shape[0], np.nan)
        if active.size == 0:
            return result
        d = directions[active]
        rate = normal_rate[active]
        lo = t_enter[active]
        hi = np.minimum(t_exit[active], max_range)

        def above(t: np.ndarray, rows: np.ndarray,
                  lookup: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> np.ndarray:
            x = origin[0] + t * d[rows, 0]
            y = origin[1] + t * d[rows, 1]
            return height0 + t * rate[rows] - lookup(x, y)

        step = (hi - lo) / steps
        rows = np.arange(active.size)
        bracket_low = lo.copy()
        bracket_high = np.full(active.size, np.nan)
        for k in range(1, steps + 1):
            if rows.size == 0:
                break
            t = lo[rows] + step[rows] * k
            under = above(t, rows, self.nearest_relief) <= 0
            bracket_high[rows[under]] = t[under]
            rows = rows[~under]
            bracket_low[rows] = t[~under]
        hit = np.flatnonzero(np.isfinite(bracket_high))
        a = np.maximum(bracket_low[hit] - step[hit], lo[hit])  # nearest-cell sign may be a cell off
        b = bracket_high[hit]
        for _ in range(refine):
            mid = 0.5 * (a + b)
            below = above(mid, hit, self.relief_at) <= 0
            b = np.where(below, mid, b)
            a = np.where(below, a, mid)
        found = np.full(active.size, np.nan)
        found[hit] = b
        result[active] = np.where(found <= max_range, found, np.nan)
        return result
