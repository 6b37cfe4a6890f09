"""windrow_centerline_map: a drive's windrow mapped from the vehicle's pose, and how well the frames
agree on it (accuracy without ground truth; see evaluation/mapping.py).

  windrow_centerline_map BAG [--pose-topic T] [--heading-topic T] [--results RESULTS_BAG] --out DIR

The pose comes from BAG (nav_msgs/Odometry, geometry_msgs/PoseStamped or PoseWithCovarianceStamped,
sensor_msgs/NavSatFix with a sensor_msgs/Imu or the track's heading, or /tf), found by type unless
--pose-topic names it. Each frame's centerline comes from RESULTS_BAG (the node's
~/<sensor>/centerline Paths) or is computed from BAG's clouds (on --cluster). Writes into DIR:
map.geojson (WGS84 when the pose is geodetic, else the pose's local frame), map.csv, map.json, map.png.
"""

from __future__ import annotations

import argparse
from dataclasses import asdict
import json
from pathlib import Path
import re
import sys
from typing import Any

import numpy as np
import pymap3d

from windrow_centerline import topics
from windrow_centerline.cli_support.arguments import values_from
from windrow_centerline.cli_support.cluster import CLUSTER_HELP, Progress, Runner
from windrow_centerline.cli_support.exits import refuse
from windrow_centerline.errors import WindrowError
from windrow_centerline.evaluation.bags import FrameLine
from windrow_centerline.evaluation.mapping import (
    MAX_POSE_GAP,
    DriveMap,
    StampedLine,
    map_drive,
    map_error,
    on_reference,
)
from windrow_centerline.evaluation.plots import map_figure
from windrow_centerline.evaluation.sweep import evaluate_chunk, plan_chunks
from windrow_centerline.io.bag_poses import PoseError, read_pose_track
from windrow_centerline.io.bagread import BagReadError, open_reader, read_paths
from windrow_centerline.io.files import write_atomically
from windrow_centerline.poses import PoseTrack
from windrow_centerline.sim.gnss import DATUM  # the simulator's datum: its truth is in that frame

PROG = 'windrow_centerline_map'
OUTPUTS = ('map.geojson', 'map.csv', 'map.json', 'map.png')


def _arguments(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split('\n')[0])
    parser.add_argument('bag', type=Path, help='the drive: its pose, and its clouds unless --results is given')
    parser.add_argument('--out', type=Path, required=True, metavar='DIR', help='folder for the map files')
    parser.add_argument('--pose-topic', metavar='TOPIC', help='the pose topic (default: found by type)')
    parser.add_argument('--heading-topic', metavar='TOPIC', help='with a NavSatFix pose: the sensor_msgs/Imu for heading')
    parser.add_argument('--results', type=Path, metavar='RESULTS_BAG', help="the node's lines, recorded (or written by "
                        'windrow_centerline_eval --out), instead of computing them from the clouds')
    parser.add_argument('--node-name', default=topics.NODE_NAME, help='whose ~/<sensor>/centerline the results are')
    parser.add_argument('--params', type=Path, help='node params file: the detector settings for the clouds')
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE', help='a detector setting')
    parser.add_argument('--urdf', type=Path, help="rig URDF (default: the bag's /robot_description, else packaged)")
    parser.add_argument('--max-pose-gap', type=float, default=MAX_POSE_GAP, metavar='SECONDS',
                        help=f'skip frames in a longer gap of the pose (default {MAX_POSE_GAP:g})')
    parser.add_argument('--forward-axis', choices=('x', 'y'), default='y', help="base_link's forward axis (default y)")
    parser.add_argument('--bin', type=float, metavar='METRES',
                        help='map points this far apart along the drive (default: from the rows, '
                             'the shortest holding rows enough for their scatter)')
    parser.add_argument('--cluster', help=CLUSTER_HELP)
    args = parser.parse_args(argv)
    if args.max_pose_gap <= 0:
        parser.error('--max-pose-gap must be positive')
    if args.bin is not None and not 0 < args.bin <= 100:
        parser.error(f'--bin must be above 0 and at most 100 m, got {args.bin:g}')
    return args


def check_output(out: Path, inputs: list[Path]) -> None:
    """Refuse an output folder that is, or is inside, or holds an input bag: nothing is written over an input."""
    target = out.resolve()
    for bag in inputs:
        source = bag.resolve()
        if target == source or source in target.parents or target in source.parents:
            msg = f'--out {out} would write into the input {bag}: give another folder'
            raise WindrowError(msg)
    if target.exists() and not target.is_dir():
        msg = f'--out {out} is a file'
        raise WindrowError(msg)


def results_lines(results: Path, node_name: str) -> tuple[list[StampedLine], list[StampedLine]]:
    """Each sensor's lines from a results bag (its ~/<sensor>/centerline topics), and its truth Paths if any."""
    pattern = re.compile(rf'^/{re.escape(node_name)}/([^/]+)/centerline$')
    with open_reader(results) as reader:
        found = {c.topic: pattern.match(c.topic) for c in reader.connections if c.msgtype == 'nav_msgs/msg/Path'}
        sensors = {topic: match.group(1) for topic, match in found.items()
                   if match and match.group(1) not in ('fused', 'tracked')}
        if not sensors:
            msg = (f"{results} has no centerlines: no /{node_name}/<sensor>/centerline Path (record the node's, or "
                   'leave out --results to compute them from the clouds)')
            raise BagReadError(msg)
        lines = [StampedLine(sensor, stamp, line) for topic, sensor in sensors.items()
                 for stamp, line in read_paths(reader, topic).items()]
        truth = [StampedLine('truth', stamp, line) for stamp, line in read_paths(reader, topics.TRUTH).items()]
    return sorted(lines, key=lambda f: f.stamp), truth


def chunked_lines(runner: Runner, bags: list[Path], combos: list[dict[str, Any]], urdf: str | None = None
                  ) -> dict[str, list[list[FrameLine]]]:
    """Per bag and setting, each cloud's line (with its truth), in recording order: the bags in
    chunks through the detector on ``runner`` (evaluation/sweep.py)."""
    chunks = [chunk for bag in bags for chunk in runner.submit(plan_chunks, str(bag), None, runner.workers).result()]
    jobs = {runner.submit(evaluate_chunk, chunk, combos, urdf, 'paper', True): chunk for chunk in chunks}
    lines: dict[str, list[list[FrameLine]]] = {str(bag): [[] for _ in combos] for bag in bags}
    progress = Progress(sum(chunk.clouds for chunk in chunks), 'clouds')
    for future in runner.as_completed(jobs):
        result = future.result()
        for index, setting_lines in enumerate(result.lines or []):
            lines[result.chunk.bag][index].extend(setting_lines)
        progress.advance(result.clouds)
    progress.finish()
    return {bag: [sorted(setting, key=lambda f: f.stamp) for setting in settings] for bag, settings in lines.items()}


def cloud_lines(args: argparse.Namespace) -> tuple[list[StampedLine], list[StampedLine]]:
    """Each cloud's line through the detector, in chunks on the runner; and the bag's truth per cloud."""
    with Runner(args.cluster) as runner:
        runner.announce()
        frames = chunked_lines(runner, [args.bag], [values_from(args.params, args.set)],
                               str(args.urdf) if args.urdf else None)[str(args.bag)][0]
    return ([StampedLine(f.sensor, f.stamp, f.line) for f in frames],
            [StampedLine('truth', f.stamp, f.truth) for f in frames if f.truth is not None])


def truth_track(bag: Path, track: PoseTrack) -> PoseTrack | None:
    """A simulated drive's true pose, in the frame of ``track`` (None: the bag has none)."""
    with open_reader(bag) as reader:
        if not any(c.topic == topics.TRUTH_POSE for c in reader.connections):
            return None
    truth = read_pose_track(bag, topics.TRUTH_POSE)
    if track.datum is None:
        return truth
    geodetic = pymap3d.enu2geodetic(*truth.position.T, DATUM.latitude, DATUM.longitude, DATUM.altitude)
    position = np.column_stack(pymap3d.geodetic2enu(*geodetic, track.datum.latitude, track.datum.longitude,
                                                    track.datum.altitude))
    return PoseTrack(truth.times, position, truth.yaw, track.frame, truth.source, track.datum)


def geodetic(track: PoseTrack, points: np.ndarray) -> np.ndarray | None:
    """(N, 3) longitude, latitude, altitude of local points, when the track has a datum."""
    if track.datum is None or points.size == 0:
        return None
    latitude, longitude, altitude = pymap3d.enu2geodetic(points[:, 0], points[:, 1], points[:, 2], track.datum.latitude,
                                                         track.datum.longitude, track.datum.altitude)
    return np.column_stack([longitude, latitude, altitude])


def geojson(track: PoseTrack, mapped: DriveMap, summary: dict) -> dict:
    """The map and the vehicle's path as GeoJSON LineStrings (the map a MultiLineString where it has
    gaps, each point's row count beside it): WGS84 (RFC 7946) from a geodetic pose, else the pose's
    local frame in metres (named in the properties)."""
    def coordinates(points: np.ndarray) -> list:
        wgs84 = geodetic(track, points)
        return (np.column_stack([np.round(wgs84[:, :2], 9), np.round(wgs84[:, 2], 3)]) if wgs84 is not None
                else np.round(points, 4)).tolist()

    windrow = mapped.windrow
    known = np.isfinite(windrow.offset)
    # the map's stretches: a gap longer than the map interpolates over (too few rows there) ends one
    runs = np.split(np.arange(int(known.sum())), np.flatnonzero(np.diff(windrow.station[known]) >
                                                                 windrow.binning.max_gap_m + 1e-9) + 1)
    points, rows = coordinates(windrow.world()), windrow.rows[known].tolist()
    if len(runs) > 1:
        geometry = {'type': 'MultiLineString', 'coordinates': [[points[i] for i in run] for run in runs]}
        rows = [[rows[i] for i in run] for run in runs]
    else:
        geometry = {'type': 'LineString', 'coordinates': points}
    features = [{'type': 'Feature', 'geometry': geometry,
                 'properties': {'name': 'windrow map', 'rows': rows, 'bin_m': windrow.binning.bin_m}},
                {'type': 'Feature', 'geometry': {'type': 'LineString', 'coordinates': coordinates(track.position)},
                 'properties': {'name': 'vehicle path'}}]
    collection: dict[str, Any] = {'pose': summary['pose']['source'], 'consistency': summary['consistency']}
    if track.datum is None:
        collection['coordinates'] = f'local frame {track.frame!r}, metres east, north, up (not WGS84)'
    return {'type': 'FeatureCollection', 'properties': collection, 'features': features}


def csv_text(track: PoseTrack, mapped: DriveMap) -> str:
    windrow = mapped.windrow
    valid = np.isfinite(windrow.offset)
    world = windrow.world()
    wgs84 = geodetic(track, world)
    header = 'station_m,offset_m,east_m,north_m,up_m,rows' + (',longitude,latitude,altitude_m' if wgs84 is not None else '')
    lines = [header]
    for index, (station, offset, rows) in enumerate(zip(windrow.station[valid], windrow.offset[valid], windrow.rows[valid])):
        row = f'{station:.2f},{offset:.4f},{world[index, 0]:.4f},{world[index, 1]:.4f},{world[index, 2]:.4f},{rows}'
        if wgs84 is not None:
            row += f',{wgs84[index, 0]:.9f},{wgs84[index, 1]:.9f},{wgs84[index, 2]:.3f}'
        lines.append(row)
    return '\n'.join(lines) + '\n'


def no_map_reason(mapped: DriveMap) -> str:
    """Why no map point came of the drive, with what to change."""
    rows = mapped.projected.rows
    placed = sum(rows.frames.values())
    skipped = '; '.join(f'{count} skipped {why}' for why, count in rows.skipped.items())
    if not placed:
        return f'no frame could be placed ({skipped or "the drive has no lines"})'
    return mapped.windrow.binning.too_thin(placed) + (f' ({skipped})' if skipped else '')


def print_summary(summary: dict) -> None:
    print(f"pose: {summary['pose']['source']}, {summary['pose']['samples']} samples"
          + ''.join(f"; skipped {count} {why}" for why, count in summary['pose']['skipped'].items()))
    frames = summary['frames']
    print(f"frames placed: {', '.join(f'{s} {n}' for s, n in frames['placed'].items()) or 'none'}"
          + ''.join(f"; skipped {count} {why}" for why, count in frames['skipped'].items()))
    binned = summary['map']
    print(f"map: {binned['length_m']:.1f} m, {binned['points']} points {binned['bin_m']:g} m apart, each the median "
          f"of {binned['min_rows']}+ rows (rows {binned['rows_per_m']:.1f} a metre, scattered "
          f"{binned['scatter_m'] * 100:.1f} cm)")
    print(f"\n{'sensor':8s} {'band':>8s} {'RMSE cm':>8s} {'p95 cm':>7s} {'max cm':>7s} {'rows':>7s}   (lateral distance to the map)")
    for sensor, bands in summary['consistency'].items():
        for band, figures in bands.items():
            print(f"{sensor:8s} {band:>8s} {figures['rmse_m'] * 100:8.2f} {figures['p95_m'] * 100:7.2f} "
                  f"{figures['max_m'] * 100:7.2f} {figures['rows']:7d}")
    vehicle = summary['vehicle']
    print(f"\nvehicle against the map: lateral offset RMSE {vehicle['rmse_m'] * 100:.1f} cm, max {vehicle['max_m'] * 100:.1f} cm "
          f"over {vehicle['poses']} poses")
    if 'map_against_truth' in summary:
        truth = summary['map_against_truth']
        print(f"map against the true centreline (simulated drive): RMSE {truth['rmse_m'] * 100:.2f} cm, "
              f"p95 {truth['p95_m'] * 100:.2f} cm, max {truth['max_m'] * 100:.2f} cm")


def main(argv: list[str] | None = None) -> int:
    args = _arguments(argv)
    try:
        inputs = [args.bag] + ([args.results] if args.results else [])
        check_output(args.out, inputs)
        track = read_pose_track(args.bag, args.pose_topic, args.heading_topic, args.forward_axis)
        lines, truth = results_lines(args.results, args.node_name) if args.results else cloud_lines(args)
        true_pose = truth_track(args.bag, track) if truth else None
    except (WindrowError, PoseError) as err:
        return refuse(PROG, err)
    mapped = map_drive(track, lines, args.forward_axis, args.max_pose_gap, args.bin)
    if not np.isfinite(mapped.windrow.offset).any():
        return refuse(PROG, f'no map: {no_map_reason(mapped)}')
    summary: dict[str, Any] = {
        'bag': str(args.bag), 'results': str(args.results) if args.results else None,
        'pose': {'source': track.source, 'frame': track.frame, 'samples': int(track.times.size), 'skipped': track.skipped,
                 'datum': None if track.datum is None else vars(track.datum)},
        'frames': {'placed': mapped.projected.rows.frames, 'skipped': mapped.projected.rows.skipped},
        'map': {'length_m': float(np.ptp(mapped.windrow.station[np.isfinite(mapped.windrow.offset)])),
                'points': int(np.isfinite(mapped.windrow.offset).sum()), **asdict(mapped.windrow.binning)},
        'consistency': mapped.consistency, 'vehicle': mapped.vehicle,
    }
    if true_pose is not None:
        summary['map_against_truth'] = map_error(mapped.windrow, true_pose, truth, args.max_pose_gap, args.forward_axis)
    print_summary(summary)
    args.out.mkdir(parents=True, exist_ok=True)
    write_atomically(args.out / 'map.geojson', json.dumps(geojson(track, mapped, summary)) + '\n')
    write_atomically(args.out / 'map.csv', csv_text(track, mapped))
    write_atomically(args.out / 'map.json', json.dumps(summary, indent=2, default=float) + '\n')
    windrow = mapped.windrow
    known = np.isfinite(windrow.offset)
    stations, offsets = on_reference(track, windrow.reference)
    along = {'windrow map': (windrow.station[known], windrow.offset[known]), 'vehicle path': (stations, offsets)}
    map_figure(args.out / 'map.png', windrow.world(), track.position, along, mapped.consistency, track.frame)
    print(f"\nwrote {', '.join(OUTPUTS)} in {args.out}")
    return 0


if __name__ == '__main__':
    sys.exit(main())
