"""windrow_centerline_params: print the parameter table as a params YAML or README markdown."""

from __future__ import annotations

import argparse
import sys

from windrow_centerline import params


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='windrow_centerline_params',
        description='Print the node parameters (defaults) as a ROS params file or a markdown table.')
    parser.add_argument('--format', choices=('yaml', 'markdown'), default='yaml')
    args = parser.parse_args(argv)
    sys.stdout.write(params.params_yaml() if args.format == 'yaml' else params.markdown_table())
    return 0


if __name__ == '__main__':
    sys.exit(main())
