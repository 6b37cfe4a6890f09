"""windrow_centerline_accuracy: lateral error of detector settings on the simulated scenario set.

Renders each scenario's frames once per seed (both sensors) and scores every settings against
the ground truth over the rows 4-10 m ahead: RMSE, p95, p99, max per sensor and how many centerline
points 4-8 m ahead are more than the 6 cm bound off, the errors of all seeds pooled (each seed draws
another windrow, drive and sensor noise), per scenario and for the scenarios as one set, against
the targets (RMSE and p99 per sensor kind, the 6 cm bound; irregular_stress has none).
``--observation perfect`` gives the settings the true surface instead of the sensors' clouds:
the method's own error; ``exact_depth`` the ZED without its depth noise: what its view and
sampling alone cost. Settings of one's own (``--params``,
``--set``; ``--sweep`` for several) are scored next to the built-in ones on the same frames.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys

import numpy as np

from windrow_centerline.cli_support.arguments import (
    add_irregularity_arguments,
    irregularity_text,
    sweep_combinations,
    values_from,
)
from windrow_centerline.cli_support.cluster import CLUSTER_HELP, Runner
from windrow_centerline.cli_support.exits import refuse
from windrow_centerline.errors import WindrowError
from windrow_centerline.evaluation.metrics import (
    BOUND_BAND,
    DISTANCE_BANDS,
    MAX_ERROR_TARGET,
    P99_TARGETS,
    RMSE_TARGETS,
    SEED_SPREAD_LEVEL,
    target_verdict,
)
from windrow_centerline.evaluation.settings_accuracy import (
    CANDIDATES,
    DEFAULT_SET,
    OBSERVATIONS,
    UNTARGETED,
    against_default,
    changed_values,
    pooled,
    score_scenario,
    targeted,
)
from windrow_centerline.io.files import write_atomically
from windrow_centerline.settings import DetectorSettings
from windrow_centerline.sim.scenarios import NAMES, check_irregularity

BOUND_CM = f'{MAX_ERROR_TARGET * 100:g}'
BOUND_RANGE = f'{BOUND_BAND[0]:g}-{BOUND_BAND[1]:g} m'
LEVEL = f'{100 * SEED_SPREAD_LEVEL:g} %'


def _figures(summary: dict) -> str:
    """RMSE (to 0.1 mm: the targets are 2 and 3 cm, and settings differ by tenths of a millimetre),
    p95, p99, max cm and the points over the bound / all, within BOUND_BAND (a band's: all of its)."""
    near = summary.get('bound_band', summary)
    return (f"{summary['rmse'] * 100:5.2f} " + ' '.join(f'{summary[key] * 100:5.1f}' for key in ('p95', 'p99', 'max'))
            + f" {near['over_bound']:5d}/{near['points']:<5d}")


def _percent(share: float) -> str:
    return f'{share * 100:.1f}' if np.isfinite(share) else '-'


def print_figures(args: argparse.Namespace, candidates: dict, summaries: dict, whole: list, width: int) -> None:
    """The figures per scenario (and band) and settings, the set's, and how lumpy each windrow read."""
    seen = {'perfect': 'the true surface sampled densely (settings per sensor)',
            'raw_stereo': "the sensors (the ZED's raw cloud)",
            'exact_depth': 'the sensors (the ZED without depth noise)'}.get(args.observation, 'the sensors')
    print(f'seeds {" ".join(map(str, args.seeds))}, {args.frames} frames each over {args.seconds:g} s, seen by {seen}'
          f'{irregularity_text(args.meander, args.section)}')
    print(f'per sensor: RMSE, p95, p99, max cm (4-10 m ahead); centerline points {BOUND_RANGE} ahead over '
          f'{BOUND_CM} cm off / all there')
    print(f"{'scenario':16s} {'settings':{width}s} {'Ouster':>34s} {'ZED':>34s}")
    for name in args.scenarios:
        for label, summary in zip(candidates, summaries[name]):
            cells = [_figures(summary[s]) for s in ('ouster', 'zed')]
            print(f'{name:16s} {label:{width}s} {cells[0]:>34s} {cells[1]:>34s}'.rstrip())
            if args.bands:
                for band in summary['ouster']['bands']:
                    cells = [_figures(summary[s]['bands'][band]) for s in ('ouster', 'zed')]
                    print(f"{'':16s} {'  ' + band:{width}s} {cells[0]:>34s} {cells[1]:>34s}".rstrip())
    set_name = f'all {len(targeted(args.scenarios))}'
    for label, summary in zip(candidates, whole):
        cells = [_figures(summary[s]) for s in ('ouster', 'zed')]
        print(f"{set_name:16s} {label:{width}s} {cells[0]:>34s} {cells[1]:>34s}".rstrip())
    reading = 'default' if 'default' in candidates else next(iter(candidates))
    reading_index = list(candidates).index(reading)
    lumps = ', '.join(name + ' ' + ' / '.join(_percent(summaries[name][reading_index][s]['crest_variation'])
                                              for s in ('ouster', 'zed'))
                      for name in args.scenarios)
    print(f'windrow crest variation along the rows ({reading}; median of the frames, Ouster / ZED %; '
          f'windrow_centerline_eval reads a bag the same way): {lumps}')


def _spread_note(args: argparse.Namespace) -> str:
    return f'; in brackets the middle {LEVEL} over the seeds drawn again' if len(args.seeds) > 1 else ''


def print_targets(args: argparse.Namespace, verdicts: dict, candidates: dict, summaries: dict, whole: list,
                  width: int) -> None:
    """How many scenarios meet each target per settings, the stereo camera's RMSE against the
    LiDAR's per scenario, and the set's RMSE and points over the bound."""
    with_target = targeted(args.scenarios)
    untargeted = [name for name in args.scenarios if name in UNTARGETED]
    without = f" ({', '.join(untargeted)}: reported, no target)" if untargeted else ''
    print(f'targets (RMSE: LiDAR {100 * RMSE_TARGETS["lidar"]:g} cm, stereo {100 * RMSE_TARGETS["stereo"]:g} cm; '
          f'p99: {100 * P99_TARGETS["lidar"]:g} / {100 * P99_TARGETS["stereo"]:g} cm; no point over {BOUND_CM} cm '
          f'{BOUND_RANGE} ahead), scenarios met of {len(with_target)}{without}{_spread_note(args)}:')
    for label, per_sensor in verdicts.items():
        print(f'  {label:{width}s} ' + '; '.join(_verdict_text(sensor, v) for sensor, v in per_sensor.items()))
    print('ZED RMSE / Ouster RMSE, per scenario:')
    for index, label in enumerate(candidates):
        ratios = ', '.join(f"{name} {_ratio(summaries[name][index])}" for name in args.scenarios)
        print(f'  {label:{width}s} {ratios}')
    if whole:
        print(f'the {len(with_target)} scenarios with targets as one set (RMSE, points over {BOUND_CM} cm {BOUND_RANGE} ahead'
              f'{_spread_note(args)}):')
        for label, summary in zip(candidates, whole):
            print(f'  {label:{width}s} ' + '; '.join(_set_text(s, summary[s]) for s in ('ouster', 'zed')))


def _ratio(per_sensor: dict) -> str:
    ratio = per_sensor['zed']['rmse'] / per_sensor['ouster']['rmse'] if per_sensor['ouster']['rmse'] > 0 else np.nan
    return f'{ratio:.2f}' if np.isfinite(ratio) else '-'


def print_against_default(args: argparse.Namespace, compared: dict, width: int) -> None:
    print(f'RMSE against the defaults on the same frames, cm (in brackets the middle {LEVEL} over the '
          f'seeds drawn again{"" if len(args.seeds) > 1 else ": one seed, none"}):')
    for label, per_sensor in compared.items():
        print(f'  {label:{width}s} ' + '; '.join(
            f'{sensor} ' + ', '.join(f'{name} {_difference_text(d)}' for name, d in per_scenario.items())
            for sensor, per_scenario in per_sensor.items()))


def parser_of() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='windrow_centerline_accuracy', description=__doc__.split('\n')[0])
    parser.add_argument('--scenarios', nargs='+', choices=NAMES, default=list(DEFAULT_SET))
    parser.add_argument('--seconds', type=float, default=6.0)
    parser.add_argument('--frames', type=int, default=10, help='frames per scenario, seed and sensor')
    parser.add_argument('--seeds', type=int, nargs='+', default=[0, 1, 2, 3, 4],
                        help='one run per seed, errors pooled (default 0-4: a quick check on easier scenes than '
                             "average; the README's held-out figures: 30-59, 30-40 minutes here)")
    parser.add_argument('--observation', choices=OBSERVATIONS, default='sensors',
                        help="sensors: the simulated Ouster and ZED; raw_stereo: the ZED's raw cloud; exact_depth: "
                             "the ZED without depth noise (what its view and sampling alone cost); perfect: each "
                             "sensor's settings on the true surface sampled every 3 cm, no occlusion or noise (the "
                             "method's own error)")
    parser.add_argument('--params', type=Path,
                        help="node params file (YAML): its detector settings are scored as 'yours'")
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                        help="score the defaults (or --params) with this parameter changed, as 'yours' "
                             '(a string array: items joined by +)')
    parser.add_argument('--sweep', nargs='+', default=[], metavar='NAME=V1,V2',
                        help='score every combination of these values (on top of --params / --set), each by its values')
    parser.add_argument('--candidates', nargs='+', metavar='LABEL',
                        help=f"which built-in settings to score too (default all: {' '.join(CANDIDATES)}; "
                             "'none' for only your own)")
    bands = ', '.join(f'{low:g}-{high:g} m' for low, high in DISTANCE_BANDS)
    parser.add_argument('--bands', action='store_true',
                        help=f'also print the figures per distance band ({bands}; the JSON always has them)')
    add_irregularity_arguments(parser)
    parser.add_argument('--cluster', help=CLUSTER_HELP)
    parser.add_argument('--json', help='also write the figures here')
    return parser


def main(argv: list[str] | None = None) -> int:
    args = parser_of().parse_args(argv)
    irregularity = {'meander': args.meander, 'section': args.section}
    try:
        check_irregularity(**irregularity)
        candidates = chosen_candidates(args)
    except (ValueError, WindrowError) as err:
        return refuse('windrow_centerline_accuracy', err)
    settings = tuple(candidates.values())
    jobs = [(name, args.seconds, seed, args.frames, args.observation, settings, irregularity)
            for seed in args.seeds for name in args.scenarios]
    try:
        with Runner(args.cluster) as runner:
            runner.announce()
            results = dict(runner.map(score_scenario, [(job,) for job in jobs], 'scenario runs'))
    except WindrowError as err:
        return refuse('windrow_centerline_accuracy', err)
    summaries = {name: pooled(results, [name], args.seeds) for name in args.scenarios}
    # the targets are set on the scenario set: its frames as one sample, too (those with a target)
    with_target = targeted(args.scenarios)
    whole = pooled(results, with_target, args.seeds) if len(with_target) > 1 else []
    width = max(10, *map(len, candidates))
    print_figures(args, candidates, summaries, whole, width)
    verdicts = {label: {sensor: target_verdict({name: summaries[name][index][sensor] for name in with_target},
                                               sensor in settings[index].stereo_sensors)
                        for sensor in ('ouster', 'zed')}
                for index, label in enumerate(candidates)}
    print_targets(args, verdicts, candidates, summaries, whole, width)
    compared = {}
    if 'default' in candidates and len(candidates) > 1:
        compared = against_default(results, args.scenarios, args.seeds, list(candidates))
        print_against_default(args, compared, width)
    if args.json:
        write_atomically(Path(args.json), json.dumps(figures_document(args, irregularity, candidates, summaries,
                                                                      whole, verdicts, compared), indent=2) + '\n')
    return 0


def figures_document(args: argparse.Namespace, irregularity: dict, candidates: dict, summaries: dict, whole: list,
                     verdicts: dict, compared: dict) -> dict:
    """What --json writes: the run, each candidate's settings and figures, the verdicts."""
    return {'observation': args.observation, 'seeds': args.seeds, 'frames': args.frames, 'seconds': args.seconds,
            'irregularity': irregularity,
            'settings': {label: changed_values(value) for label, value in candidates.items()},
            'scenarios': {name: dict(zip(candidates, rows)) for name, rows in summaries.items()},
            'set': dict(zip(candidates, whole)), 'targets': verdicts, 'against_default': compared}


def _set_text(sensor: str, summary: dict) -> str:
    """'ouster 1.34 cm [1.27, 1.41], 29 of 7185 (0.40 %)': a whole set's RMSE and points over the
    bound within BOUND_BAND."""
    near = summary['bound_band']
    share = 100 * near['over_bound'] / near['points'] if near['points'] else float('nan')
    over = f"{near['over_bound']} of {near['points']} ({share:.2f} %)"
    return f"{sensor} {100 * summary['rmse']:.2f} cm{_bracket(summary['rmse_spread'])}, {over}"


def _bracket(spread: list[float], signed: bool = False) -> str:
    """' [2.08, 2.36]' (cm, from [low, high] m), or '' where there is no spread (one seed)."""
    low, high = spread
    if np.isnan(low):
        return ''
    sign = '+' if signed else ''
    return f' [{100 * low:{sign}.2f}, {100 * high:{sign}.2f}]'


def _difference_text(difference: dict) -> str:
    """'+0.12 [+0.05, +0.20]' cm; without a spread (one seed) the difference alone."""
    return f"{100 * difference['difference']:+.2f}{_bracket(difference['spread'], signed=True)}"


def _verdict_text(sensor: str, verdict: dict) -> str:
    """'ouster RMSE 5 (irregular 2.23 cm [2.08, 2.36]) p99 6 max 3 (yawed 1 point, ...)': how many
    scenarios met each target, and by how much the others missed (in brackets: rmse_spread)."""
    rmse = ', '.join(f"{n} {100 * v:.2f} cm{_bracket(verdict['rmse_spread'].get(n, [float('nan')] * 2))}"
                     for n, v in verdict['rmse_missed'].items())
    p99 = ', '.join(f'{n} {100 * v:.1f} cm' for n, v in verdict['p99_missed'].items())
    over = ', '.join(f"{n} {v} point{'s' if v != 1 else ''}" for n, v in verdict['max_missed'].items())
    return (f"{sensor} RMSE {len(verdict['rmse_met'])}" + (f' ({rmse})' if rmse else '')
            + f" p99 {len(verdict['p99_met'])}" + (f' ({p99})' if p99 else '')
            + f" max {len(verdict['max_met'])}" + (f' ({over})' if over else ''))


def chosen_candidates(args: argparse.Namespace) -> dict[str, DetectorSettings]:
    """Label -> settings: the built-in ones asked for, then 'yours' (--params / --set) or one per
    --sweep combination (labelled by the swept values)."""
    wanted = list(CANDIDATES) if args.candidates is None else [c for c in args.candidates if c != 'none']
    unknown = [c for c in wanted if c not in CANDIDATES]
    if unknown:
        msg = f"unknown candidate {', '.join(unknown)} (one of: {', '.join(CANDIDATES)}, none)"
        raise WindrowError(msg)
    out = {label: CANDIDATES[label] for label in wanted}
    base = values_from(args.params, args.set)
    swept, combos = sweep_combinations(base, args.sweep)
    if swept:
        for values in combos:
            out[' '.join(f'{k}={values[k]}' for k in swept)] = DetectorSettings.from_values(values)
    elif base:
        out['yours'] = DetectorSettings.from_values(base)
    if not out:
        msg = "nothing to score: --candidates none needs --params, --set or --sweep"
        raise WindrowError(msg)
    return out


if __name__ == '__main__':
    sys.exit(main())
