"""``gear-twin rig``: run the ROS 2 twin graph for a scenario and record it.

    gear-twin rig --scenario lte-experiment [--out bags/lte] [--config FILE]
    gear-twin rig --scenario sweep --loads 100:400:50 --schemes scheme1,scheme4
    gear-twin rig --scenario optimize --population 10 --generations 4
    gear-twin rig --scenario run-up [--speeds-rpm 8000] [--loads 250] [--duration 10]

The graph (motor_torque, gear_dynamics, lte_estimator, optimizer, recorder) runs in this
process with real DDS on the loopback interface (:mod:`gear_twin.nodes.rig`); the bag is
a rosbag2 directory with MCAP storage. Refuses to start unless
``ROS_AUTOMATIC_DISCOVERY_RANGE`` is unset or ``LOCALHOST`` and ``ROS_DOMAIN_ID`` is unset
or an integer 0..232. Each run claims its own ROS domain (two runs on one host never see
each other: ``gear_twin.runtime.domain``) and says which. SIGINT, SIGTERM and ``--timeout``
stop the graph within 2 s; the bag is then closed with what was recorded. Exit status 0
when every row was measured and nothing was lost, 1 otherwise.
"""
from __future__ import annotations

import argparse
import math
import os
import sys

from gear_twin.cli.main import emit
from gear_twin.cli.options import parse_list
from gear_twin.limits import GENERATIONS_RANGE, POPULATION_RANGE, SCENARIOS
from gear_twin.errors import GearTwinError
from gear_twin.runtime.domain import DOMAIN_VAR, parse_domain_id

#: bounds of the size options: the nodes' parameter ranges (gear_dynamics steps_per_mesh,
#: optimizer collect_periods / settle_periods) and the config's optimizer.population /
#: generations, checked before the graph starts
RIG_SIZE_RANGES = {'steps_per_mesh': (8, 1024), 'collect_periods': (1, 100_000_000),
                   'settle_periods': (0, 1_000_000),
                   'population': POPULATION_RANGE, 'generations': GENERATIONS_RANGE}
#: most gear revolutions of the LTE experiment (the optimizer's lte_revolutions bound)
MAX_REVOLUTIONS = 1e6

HELP = "run the ROS 2 twin graph for a scenario and record it (rosbag2 / MCAP)"
#: the scenario's quantity names -> this command's options (used by the dispatcher,
#: :func:`gear_twin.cli.options.as_option_error`, over the shared ones)
QUANTITY_OPTIONS = {'load': '--loads', 'speed': '--speeds-rpm', 'population': '--population',
                    'generations': '--generations'}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--scenario', choices=SCENARIOS, required=True,
                        help='lte-experiment (Section 3.1), sweep (Table 4 on the twin), '
                             'optimize (GA, then its optimum on the twin), run-up (drive '
                             'line, speed ramp 0 -> --speeds-rpm at --loads, '
                             'docs/drive-line.md)')
    parser.add_argument('--duration', type=float, default=None, metavar='S',
                        help='run-up: simulated seconds of the ramp '
                             '(default drive_line.runup_duration_s)')
    parser.add_argument('--out', metavar='DIR', default=None,
                        help='bag directory to create (default bags/<scenario>-<time>)')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace an existing bag at --out')
    parser.add_argument('--loads', metavar='LIST', default=None,
                        help='pinion torques N m: start:stop:step or a,b,c '
                             '(default: operating.loads_Nm of the config)')
    parser.add_argument('--speeds-rpm', metavar='LIST', default=None,
                        help='pinion speeds rpm (default: operating.speeds_rpm)')
    parser.add_argument('--schemes', metavar='NAMES', default=None,
                        help='comma-separated config schemes of the sweep '
                             '(default: scheme1..scheme4,unmodified)')
    parser.add_argument('--modification', metavar='A,B', action='append', default=None,
                        help='an extra (a, b) modification of the sweep (repeatable)')
    parser.add_argument('--steps-per-mesh', type=int, default=None,
                        help='integration steps per mesh cycle (default 48)')
    parser.add_argument('--collect-periods', type=int, default=None,
                        help='mesh periods of each RMS (default 10)')
    parser.add_argument('--settle-periods', type=int, default=None,
                        help='least mesh periods before the periodic-state test')
    parser.add_argument('--revolutions', type=float, default=None,
                        help='gear revolutions of the LTE experiment (default 1)')
    parser.add_argument('--steady', action='store_true',
                        help='start every operating point at its periodic state (no '
                             'transient to wait for: much faster sweeps)')
    parser.add_argument('--no-grating-error', action='store_true',
                        help='ideal gratings (no systematic error, no noise)')
    parser.add_argument('--population', type=int, default=None, help='GA population')
    parser.add_argument('--generations', type=int, default=None, help='GA generations')
    parser.add_argument('--backend', choices=('serial', 'pool', 'dask'), default=None,
                        help='GA evaluator back end')
    parser.add_argument('--params-file', metavar='FILE', default=None,
                        help='ROS 2 parameter file (default config/twin_params.yaml)')
    parser.add_argument('--timeout', type=float, default=1800.0,
                        help='wall seconds before the experiment is abandoned '
                             '(a finite number > 0)')


def _mods(values):
    out = []
    for v in values or ():
        try:
            a, b = (float(x) for x in v.split(','))
        except ValueError:
            raise GearTwinError(f'--modification {v!r}: expected A,B (two numbers)') from None
        out.append((a, b))
    return out or None


def run(args: argparse.Namespace) -> int:
    from gear_twin.core.rig import check_network_env, rows_table
    check_network_env()          # before rclpy is even imported
    parse_domain_id(os.environ.get(DOMAIN_VAR))
    if not (math.isfinite(args.timeout) and args.timeout > 0):
        raise GearTwinError(f'--timeout {args.timeout:g}: must be a finite number of '
                            f'seconds > 0')

    from gear_twin.nodes import run_scenario

    for name, (lo, hi) in RIG_SIZE_RANGES.items():
        v = getattr(args, name)
        if v is not None and not lo <= v <= hi:
            raise GearTwinError(f'--{name.replace("_", "-")} {v}: must be in [{lo}, {hi}]')
    if args.revolutions is not None and not 0 < args.revolutions <= MAX_REVOLUTIONS:
        raise GearTwinError(f'--revolutions {args.revolutions}: must be in (0, '
                            f'{MAX_REVOLUTIONS:g}]')
    kw = dict(
        loads=parse_list(args.loads, '--loads') if args.loads is not None else None,
        speeds_rpm=(parse_list(args.speeds_rpm, '--speeds-rpm')
                    if args.speeds_rpm is not None else None),
        schemes=[s.strip() for s in args.schemes.split(',') if s.strip()]
        if args.schemes else None,
        modifications=_mods(args.modification), steps_per_mesh=args.steps_per_mesh,
        collect_periods=args.collect_periods, settle_periods=args.settle_periods,
        lte_revolutions=args.revolutions, grating_error=not args.no_grating_error,
        grating_noise=not args.no_grating_error, ga_population=args.population,
        ga_generations=args.generations, ga_backend=args.backend)
    if args.scenario == 'run-up':
        if args.duration is not None and not args.duration > 0:
            raise GearTwinError(f'--duration {args.duration}: must be > 0')
        kw['runup_duration_s'] = args.duration
    params = {'gear_dynamics': {'transient': False}} if args.steady else None

    def say(line: str) -> None:
        try:   # a closed or full stderr loses the line, never the run
            if sys.stderr is not None:
                sys.stderr.write(f'gear-twin rig: {line}\n')
                sys.stderr.flush()
        except (OSError, ValueError):
            pass

    say(f'{args.scenario}: starting the graph')
    res = run_scenario(args.scenario, out=args.out, config=args.config,
                       overwrite=args.overwrite, params=params,
                       params_file=args.params_file, timeout_s=args.timeout,
                       progress=say, **kw)
    data = res.to_dict()
    lines = [f'scenario {res.scenario}: {"ok" if res.ok else "PROBLEM: " + (res.error or "row errors")}',
             f'bag {res.bag}',
             f'simulated {res.sim_s:.4g} s in {res.timings.get("run_s", res.wall_s):.3g} s '
             f'(real-time factor {res.real_time_factor:.3g}); '
             f'{sum(res.recorded.values())} messages recorded '
             f'({res.recorded_per_s:.0f}/s), lost: {res.lost or "none"}',
             rows_table(res.rows)]
    if res.lte:
        r = res.lte
        lines.append(f"LTE peak-to-peak per mesh {r.get('lte_ptp_per_mesh_arcsec', float('nan')):.4f}\""
                     f" (core LTCA {r.get('ltca_ptp_arcsec', float('nan')):.4f}\")")
    emit(args, data, '\n'.join(lines))
    return 0 if res.ok and not res.lost else 1
