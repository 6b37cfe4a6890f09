"""windrow_centerline_calibrate: correct a stereo camera's mount against the LiDAR from a drive.

  windrow_centerline_calibrate BAG [--urdf RIG] [--sensor zed --reference ouster] [--out URDF]
                               [--params YAML] [--set NAME=VALUE ...] [--json F]

Reads the bag directly (no DDS), pairs the two sensors' clouds by recording time (at most 50 ms
apart) and estimates, per pair, the correction that puts the stereo camera's ground on the
LiDAR's (height, pitch, roll) and its windrow centerline on the LiDAR's (yaw, lateral); the
median over the pairs is applied and estimated again. Prints the correction with its standard
error, and the agreement score and the ground offset before and after. With --out it writes the
rig URDF with only the stereo camera's joint origin changed; without, the origin to paste.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
import sys

from windrow_centerline import params
from windrow_centerline.cli_support.arguments import values_from
from windrow_centerline.cli_support.exits import refuse
from windrow_centerline.detection.mount_correction import COMPONENTS
from windrow_centerline.errors import CalibrationError, WindrowError
from windrow_centerline.evaluation.calibration import Calibration, calibrate
from windrow_centerline.geometry import RigidTransform
from windrow_centerline.io.bagread import BagClouds
from windrow_centerline.io.files import write_atomically
from windrow_centerline.io.urdf import UrdfTree, origin_element, parse_urdf, with_joint_origin
from windrow_centerline.settings import DetectorSettings

ANGLES = ('roll', 'pitch', 'yaw')
WHAT = {'roll': 'about the forward axis', 'pitch': 'about the lateral axis', 'yaw': 'about the up axis',
        'lateral': 'at the camera', 'height': 'at the camera'}


def joint_origin(tree: UrdfTree, frame: str, mount: RigidTransform, target: str) -> tuple[str, RigidTransform]:
    """The joint whose child is ``frame`` and the origin (its parent <- ``frame``) that gives
    ``mount`` (``target`` <- ``frame``)."""
    joint = tree.parent_joint.get(frame)
    if joint is None or frame in tree.ambiguous:
        why = tree.ambiguous.get(frame, 'no joint has it as its child')
        msg = f"the stereo camera's frame '{frame}' has no one joint to correct in {tree.source}: {why}"
        raise CalibrationError(msg)
    return joint.name, tree.transform(target, joint.parent).inverse() @ mount


def report(result: Calibration, stereo: str, reference: str) -> dict:
    values = dict(zip(COMPONENTS, result.correction.vector()))
    sigma = dict(zip(COMPONENTS, result.uncertainty))
    return {
        'correction': values, 'standard_error': sigma, 'pairs_used': result.pairs_used, 'pairs_refused': result.pairs_refused,
        'before': vars(result.before), 'after': vars(result.after), 'stereo': stereo, 'reference': reference,
    }


def print_report(result: Calibration, stereo: str, reference: str) -> None:
    refused = ', '.join(f'{n} {why}' for why, n in result.pairs_refused.items())
    print(f'{result.before.pairs} frame pairs, {result.pairs_used} used' + (f' (left out: {refused})' if refused else ''))
    print(f'correction of the {stereo} mount against the {reference}, about the camera in the target frame:')
    for name, value, sigma in zip(COMPONENTS, result.correction.vector(), result.uncertainty):
        if name in ANGLES:
            print(f'  {name:8s}{math.degrees(value):+8.3f} +- {math.degrees(sigma):.3f} deg  {WHAT[name]}')
        else:
            print(f'  {name:8s}{value * 100:+8.2f} +- {sigma * 100:.2f} cm   {WHAT[name]}')
    for label, figures in (('before', result.before), ('after', result.after)):
        print(f'{label:6s}: agreement {figures.agreement:.4f} (paper score, median over pairs), {stereo} ground '
              f'{figures.ground_offset * 100:+.1f} cm from the {reference} ground, line {figures.lateral_offset * 100:+.1f} cm')


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='windrow_centerline_calibrate', description=__doc__.split('\n')[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    parser.add_argument('bag', type=Path)
    parser.add_argument('--urdf', type=Path, help="rig URDF to correct (default: the bag's /robot_description, "
                                                  'else the packaged rig)')
    parser.add_argument('--sensor', default='zed', help='the stereo camera to correct (default zed)')
    parser.add_argument('--reference', default='ouster', help='the LiDAR it is corrected against (default ouster)')
    parser.add_argument('--out', type=Path, metavar='URDF', help='write the corrected URDF here (not over its input)')
    parser.add_argument('--params', type=Path, help='node params file (YAML) to take the detector settings from')
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE', help='override one parameter')
    parser.add_argument('--json', type=Path, help='also write the figures here')
    args = parser.parse_args(argv)
    name = parser.prog
    try:
        if not args.bag.exists():
            raise CalibrationError(f'bag {args.bag} does not exist')
        if args.out is not None and args.urdf is not None and args.out.resolve() == args.urdf.resolve():
            raise CalibrationError(f'--out {args.out} is the URDF it reads: give another path (nothing is written over its input)')
        values = values_from(args.params, args.set)
        settings = DetectorSettings.from_values(values)
        target_frame = values.get('target_frame', params.SPECS['target_frame'].default)
        clouds = BagClouds(args.bag, args.urdf, target_frame)
        result = calibrate(lambda: clouds, settings, args.reference, args.sensor)
        # the rig as read: a given file byte for byte (newlines as they are), else the bag's text
        text = args.urdf.read_bytes().decode('utf-8') if args.urdf is not None else clouds.urdf_text
        source = str(args.urdf) if args.urdf is not None or clouds.tree is None else clouds.tree.source
        tree = parse_urdf(text, source)
        frame = result.frame_id
        joint, origin = joint_origin(tree, frame, result.corrected_mount, target_frame)
        corrected = with_joint_origin(text, joint, origin, tree.source)
    except (WindrowError, OSError, UnicodeDecodeError) as err:
        return refuse(name, err)
    print_report(result, args.sensor, args.reference)
    if args.out is not None:
        write_atomically(args.out, corrected)
        print(f"wrote {args.out}: {tree.source} with joint '{joint}' given the corrected origin, nothing else changed")
    else:
        print(f"joint '{joint}' ({frame} in {tree.source}), the corrected origin to paste:\n  {origin_element(origin)}")
    if args.json is not None:
        figures = {**report(result, args.sensor, args.reference), 'joint': joint, 'origin': origin_element(origin)}
        write_atomically(args.json, json.dumps(figures, indent=2, default=float) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
