"""The reference node's C++ core (reference_core.cpp beside this file), built -O2 with the
machine's C++ compiler and timed on the same points as the numpy core, for the benchmark's
side-by-side figures. Nothing here is needed to run the node.
"""

from __future__ import annotations

from dataclasses import dataclass
import hashlib
import os
from pathlib import Path
import shutil
import struct
import subprocess
import tempfile

import numpy as np

from windrow_centerline.geometry import RigidTransform
from windrow_centerline.settings import DetectorSettings

SOURCE = Path(__file__).with_name('reference_core.cpp')
# What the reference takes of a params file: the grid and its own parameters (the rest is ours).
GRID_VALUES = ('x_min', 'x_max', 'y_min', 'y_max', 'x_grid_resolution', 'y_grid_resolution', 'ridge_keep_percent',
               'use_median', 'min_points_per_cell', 'smoothing_window', 'height_threshold_percentile',
               'forward_axis')


@dataclass(frozen=True)
class ReferenceRun:
    times_ms: list[float]  # one per repeat, timed inside the process
    line: np.ndarray  # (K, 3) the centerline, target frame
    ridge_point_count: int


def compiler() -> str | None:
    """The C++ compiler to build with: $CXX, else c++ or g++ on the PATH."""
    named = os.environ.get('CXX')
    if named:
        return shutil.which(named)
    return shutil.which('c++') or shutil.which('g++')


def build(cache: Path | None = None) -> tuple[Path | None, str]:
    """(the built program, '') or (None, why not). Built once per source version into ``cache``
    (default: the user's cache folder)."""
    cxx = compiler()
    if cxx is None:
        return None, 'no C++ compiler (set CXX or install g++)'
    try:
        source = SOURCE.read_bytes()
    except OSError as err:
        return None, f'cannot read {SOURCE}: {err.strerror or err}'
    digest = hashlib.sha256(source + cxx.encode()).hexdigest()[:16]
    folder = cache or Path(os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache') / 'windrow_centerline'
    program = folder / f'reference_core-{digest}'
    if program.exists():
        return program, ''
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=folder) as scratch:  # built aside, then moved in whole
            built = Path(scratch) / program.name
            result = subprocess.run([cxx, '-O2', '-std=c++14', '-o', str(built), str(SOURCE)],
                                    capture_output=True, text=True, timeout=300, check=False)
            if result.returncode != 0:
                return None, f'{cxx} failed on {SOURCE.name}: {result.stderr.strip()[:500]}'
            built.replace(program)
    except (OSError, subprocess.TimeoutExpired) as err:
        return None, f'cannot build {SOURCE.name}: {err}'
    return program, ''


def paper_values(settings: DetectorSettings) -> list[float]:
    """The reference's parameters, in the order reference_core.cpp reads them."""
    return [settings.x_min, settings.x_max, settings.y_min, settings.y_max, settings.x_grid_resolution,
            settings.y_grid_resolution, settings.ridge_keep_percent, float(settings.use_median),
            float(settings.min_points_per_cell), float(settings.smoothing_window), settings.height_threshold_percentile]


def run(program: Path, points: np.ndarray, transform: RigidTransform, settings: DetectorSettings,
        repeats: int) -> ReferenceRun:
    """``repeats`` runs of the reference core on ``points`` ((..., 3) sensor frame) moved by
    ``transform``, with ``settings``' grid and paper parameters."""
    xyz = np.ascontiguousarray(points.reshape(-1, 3), dtype=np.float32)
    header = struct.pack('=ii', xyz.shape[0], repeats)
    matrix = np.asarray(transform.matrix(), dtype=np.float64).tobytes()
    values = np.asarray(paper_values(settings), dtype=np.float64).tobytes()
    with tempfile.NamedTemporaryFile(suffix='.bin') as handle:
        handle.write(header + matrix + values + xyz.tobytes())
        handle.flush()
        result = subprocess.run([str(program), handle.name], capture_output=True, text=True, check=False,
                                timeout=600)
    if result.returncode != 0:
        msg = f'{program.name} failed: {result.stderr.strip()[:500]}'
        raise RuntimeError(msg)
    lines = {line.split(' ', 1)[0]: line.split()[1:] for line in result.stdout.splitlines() if line}
    return ReferenceRun([float(v) for v in lines['ms']], np.array([float(v) for v in lines['line']]).reshape(-1, 3),
                        int(lines['ridge'][0]))
