"""windrow_centerline_params: print the parameter table as a params YAML or README markdown."""

from __future__ import annotations

import argparse
from pathlib import Path
import sys

from windrow_centerline import params


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='windrow_centerline_params',
        description='Print the node parameters (defaults) as a ROS params file or a markdown table.')
    parser.add_argument('--format', choices=('yaml', 'markdown'), default='yaml')
    parser.add_argument('--paper', action='store_true',
                        help="the paper's method exactly (the values where our defaults differ from it)")
    parser.add_argument('--update-readme', type=Path, metavar='README',
                        help='replace the parameter table in this markdown file instead of printing')
    args = parser.parse_args(argv)
    if args.update_readme:
        text = args.update_readme.read_text()
        header = params.markdown_table().splitlines()[0]
        if header not in text:
            print(f'{args.update_readme} has no parameter table to replace', file=sys.stderr)
            return 2
        start = text.index(header)
        end = text.find('\n\n', start)
        end = len(text) if end < 0 else end
        args.update_readme.write_text(text[:start] + params.markdown_table().rstrip('\n') + text[end:])
        return 0
    values = params.PAPER_VALUES if args.paper else None
    sys.stdout.write(params.params_yaml(values) if args.format == 'yaml' else params.markdown_table())
    return 0


if __name__ == '__main__':
    sys.exit(main())
