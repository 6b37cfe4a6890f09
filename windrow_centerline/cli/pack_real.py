"""windrow_centerline_pack_real: the real Ouster and ZED frames (PCD) packed into a bag slice."""

from __future__ import annotations

import argparse
from pathlib import Path
import sys

from windrow_centerline.cli_support.exits import refuse
from windrow_centerline.errors import WindrowError
from windrow_centerline.sim.slices import write_real_slice


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='windrow_centerline_pack_real',
        description='Pack the real Ouster and ZED frames (PCD) into a bag slice, each repeated at its rate.')
    parser.add_argument('real_dir', type=Path, help='folder with ouster_frame_000.pcd, zed2i_frame_000.pcd, URDFs')
    parser.add_argument('output', type=Path, help='bag folder to create (must not exist)')
    parser.add_argument('--seconds', type=float, default=2.0)
    parser.add_argument('--format', choices=('db3', 'mcap'), default='mcap')
    parser.add_argument('--urdf-name', default='vario700_sensorrig_msa.urdf')
    args = parser.parse_args(argv)
    try:
        summary = write_real_slice(args.output, args.real_dir, args.seconds, args.format, args.urdf_name)
    except (WindrowError, OSError) as err:
        return refuse('windrow_centerline_pack_real', err)
    print(f"wrote {summary['path']}: {summary['frames']['ouster']} Ouster and {summary['frames']['zed']} ZED clouds")
    return 0


if __name__ == '__main__':
    sys.exit(main())
