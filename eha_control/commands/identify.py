# Copyright 2026 The eha_control authors
# Licensed under the Apache License, Version 2.0 (the "License"); you may not use this file except
# in compliance with the License. You may obtain a copy of the License at
# http://www.apache.org/licenses/LICENSE-2.0 Unless required by applicable law or agreed to in
# writing, software distributed under the License is distributed on an "AS IS" BASIS, WITHOUT
# WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied. See the License for the specific
# language governing permissions and limitations under the License.
"""
``eha identify``: the nominal model from a rig's own bags (docs/identification.md).

``eha identify BAG... --out model.yaml`` reads y, P_L, v_e and u of each bag
(nothing else: no ground truth), fits the model, prints every estimate with
its 1-sigma uncertainty and what could not be identified and why, and writes
the ftdotc_node parameter file, a rig file for the simulator
(``model_rig.yaml``), the JSON record (``model.json``) and a plot of measured
against model-simulated y, P_L, v_e on held-out data (``model.png``).
``eha identify --plan FILE`` writes the ftdotc_node parameter file of the
identification experiment (``--scenario``, ``--set``) to run on a rig.
"""

import math
from pathlib import Path
import sys

from eha_control.errors import UsageError
from eha_control.tables import text_table

# rig-file values eha identify needs as priors besides model.* (friction shape, bias)
RIG_PRIORS = {'coulomb': ('friction', 'coulomb'), 'breakaway': ('friction', 'breakaway'),
              'v_stribeck': ('friction', 'v_stribeck'), 'v_smooth': ('friction', 'v_smooth'),
              'bias': ('valve', 'bias')}


def register(sub) -> None:
    """Add the ``identify`` sub-command."""
    p = sub.add_parser('identify', help='identify the nominal model from recorded bags')
    p.add_argument('bags', nargs='*', type=Path, metavar='BAG',
                   help='bags of an identification run (eha demo --scenario identification)')
    p.add_argument('--out', type=Path, help='the parameter file to write (model.yaml); '
                   'model_rig.yaml, model.json and model.png go next to it')
    p.add_argument('--prior', type=Path, metavar='FILE',
                   help='a ftdotc_node parameter file whose model.* are the priors (default: '
                        'the model the bag recorded, else config/ftdotc.yaml)')
    p.add_argument('--rig', default=None, metavar='NAME|FILE',
                   help='the prior rig (friction shape, bias, the rig file\'s other sections; '
                        'default: the rig the bag recorded, else realistic)')
    p.add_argument('--holdout', type=float, default=0.25,
                   help='share of each bag (its end) kept out of the fit for the quality '
                        'figures (default: %(default)s)')
    p.add_argument('--plan', type=Path, metavar='FILE',
                   help='write the experiment\'s ftdotc_node parameter file here instead')
    p.add_argument('--scenario', default='identification',
                   help='with --plan: the experiment scenario (default: %(default)s)')
    p.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                   help='with --plan: override a scenario key, e.g. '
                        'controller.identification.u_limit=4')
    p.add_argument('--json', action='store_true', help='print the JSON record on stdout')
    p.set_defaults(func=run)


# the experiment of config/scenarios/identification.yaml on the realistic rig, as
# shares of its stroke (half-stroke 0.3 m) and command range (10 V)
WINDOW_SHARE = 2.0 / 3.0          # the stroke window: +-0.2 m
REFERENCE_SHARE = 0.4             # of the window: the slow sine, 0.08 m
U_LIMIT_SHARE = 0.95              # of u_max: 9.5 V
DITHER_SHARE = 0.2                # of u_max: 2 V
LEVELS = (1.6, -1.6, 2.4, -2.4, 3.6, -3.6, 5.0, -5.0, 7.0, -7.0, 9.0, -9.0)   # of 9.5 V
SETTLE = 4.0                      # s after the last segment


def plan_overrides(scenario_name: str, sets: dict) -> dict:
    """
    Return the experiment's settings derived from the rig's stroke and command range.

    The stroke window, the plausible positions (the stroke itself), the command
    limit, the constant openings (scaled to the limit), the dither, the slow
    sine and the duration (one period per opening); what ``sets`` gives
    explicitly stays as given.  A rig without end stops keeps the scenario's.
    """
    from eha_sim.scenarios import load_scenario

    # the rig and its command range only: the experiment's own sets may not fit the
    # scenario's defaults yet (u_limit=6 under the default levels up to 9 V)
    scenario = load_scenario(scenario_name, {k: v for k, v in sets.items()
                                             if not k.startswith('controller.')})
    stroke, g = scenario.rig.stroke, scenario.controller_params
    if stroke is None:
        return {}
    from eha_control.identification.model_file import plausible_positions

    centre, half = 0.5 * (stroke.y_max + stroke.y_min), 0.5 * (stroke.y_max - stroke.y_min)
    window = WINDOW_SHARE * half
    u_limit = float(_given(sets, 'identification.u_limit', U_LIMIT_SHARE * float(g['u_max'])))
    period = float(_given(sets, 'identification.period', g['identification.period']))
    cycles = int(_given(sets, 'identification.cycles', g['identification.cycles']))
    given = sets.get('controller.identification.levels')
    levels = given if isinstance(given, list) and given else LEVELS     # --set levels: its own
    c = 'controller.'
    derived = {
        c + 'identification.y_min': centre - window, c + 'identification.y_max': centre + window,
        **{c + k: v for k, v in plausible_positions(stroke.y_min, stroke.y_max).items()},
        c + 'identification.u_limit': u_limit,
        c + 'identification.levels': [round(x * u_limit / 9.5, 4) for x in LEVELS],
        c + 'identification.dither_amplitude': DITHER_SHARE * float(g['u_max']),
        c + 'reference.amplitude': REFERENCE_SHARE * window, c + 'reference.offset': centre,
        # the experiment ends by itself after its passes; the run ends SETTLE later
        'duration': max(cycles, 1) * len(levels) * period + SETTLE,
    }
    return {**derived, **sets}


def _given(sets: dict, name: str, default):
    """
    Return ``--set controller.NAME`` if it is a finite number, else ``default``.

    Any other value is left to the scenario's validation, which
    refuses it naming the parameter and its rule.
    """
    value = sets.get('controller.' + name, default)
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    return value if number and math.isfinite(value) else default


def _ending(g) -> str:
    """Say when the experiment ends by itself (identification.cycles)."""
    cycles = int(g['identification.cycles'])
    if cycles == 0:
        return '# identification.cycles = 0: the experiment repeats until the node is stopped.'
    end = cycles * len(g['identification.levels']) * float(g['identification.period'])
    return (f'# It ends by itself at {end:g} s ({cycles} pass(es) through the openings): '
            'then the loop alone holds the piston where it is, no dither (phase 3, done).')


def write_plan(args) -> int:
    """Write the identification experiment as a ftdotc_node parameter file."""
    import yaml

    from eha_control.control.params import controller_part, nest
    from eha_control.identification.model_file import LICENCE
    from eha_control.options import parse_sets
    from eha_sim.scenarios import load_scenario

    sets = parse_sets(args.set)
    scenario = load_scenario(args.scenario, plan_overrides(args.scenario, sets))
    params = controller_part(scenario.controller_params)
    if params['controller'] != 'identification':
        raise UsageError(f'--scenario {args.scenario}: runs controller '
                         f'{params["controller"]!r}, not the identification experiment')
    g = scenario.controller_params
    lines = [LICENCE, f'# The identification experiment of scenario {scenario.name} '
             f'({scenario.duration:g} s): run it on the rig, record it, then eha identify.',
             f'# Stroke window [{g["identification.y_min"]:g}, {g["identification.y_max"]:g}] m,'
             f' |u| <= {g["identification.u_limit"]:g} V (derived from the rig\'s stroke and '
             'command range unless --set); model.* only scales the loop gain.',
             _ending(g),
             '# Run: ros2 run eha_control ftdotc_node --ros-args --params-file THIS_FILE']
    body = yaml.safe_dump({'/**/ftdotc_node': {'ros__parameters': nest(dict(params))}},
                          sort_keys=False)
    if args.plan.exists():
        raise UsageError(f'--plan {args.plan} exists; choose another file or remove it')
    try:
        args.plan.write_text('\n'.join(lines) + '\n' + body)
    except OSError as exc:
        raise UsageError(f'--plan {args.plan}: cannot write ({exc.strerror or exc})') from None
    print(f'wrote {args.plan}')
    return 0


def sign_check(rec) -> None:
    """Refuse a recording that contradicts one of the model's signs (polarity.py)."""
    from eha_control.identification.polarity import check_signs

    a, b = max(rec.pieces, key=lambda piece: piece[1] - piece[0])   # the longest gap-free
    if b - a < 3:
        return
    signs = check_signs(rec.t[a:b], rec.y[a:b], rec.p_load[a:b], rec.spool[a:b], rec.u[a:b])
    wrong = signs.problems()
    if wrong:
        raise UsageError(f'{rec.path}: the sign check refuses to identify: {"; ".join(wrong)}')
    for name in signs.unexcited():
        rec.report.append(f'sign check: too little motion to tell the sign of {name}')


def priors(args, records) -> tuple:
    """Return (prior values, prior rig tree) from --prior/--rig or the bags' metadata."""
    import yaml

    from eha_control.control.param_files import load_params_file
    from eha_control.identification.data import prior_from_metadata
    from eha_control.resources import config_dir, resolve_config

    if args.prior is not None:
        try:
            flat = load_params_file(args.prior)
        except (OSError, ValueError) as exc:
            raise UsageError(f'--prior {args.prior}: {exc}') from None
        model = {k: v for k, v in flat.items() if k.startswith('model.')}
        if not model:
            raise UsageError(f'--prior {args.prior}: sets no model.* parameter')
    else:
        model = next((prior_from_metadata(r.metadata) for r in records
                      if prior_from_metadata(r.metadata)), None)
        if model is None:
            model = prior_from_metadata({'controller_params': load_params_file(
                config_dir() / 'ftdotc.yaml')})
    from eha_control.control.params import DEFAULT_PARAMS
    values = {k[len('model.'):]: float(DEFAULT_PARAMS[k]) for k in DEFAULT_PARAMS
              if k.startswith('model.')}
    values.update({k[len('model.'):]: float(v) for k, v in model.items()})
    tree = None
    if args.rig is None:
        tree = next((r.metadata['rig'] for r in records
                     if isinstance(r.metadata.get('rig'), dict)), None)
    if tree is None:
        path = resolve_config('rigs', args.rig or 'realistic')
        with open(path) as f:
            tree = yaml.safe_load(f)
    for key, (section, name) in RIG_PRIORS.items():
        try:
            values[key] = float(tree[section][name])
        except (KeyError, TypeError, ValueError):
            raise UsageError(f'--rig: the prior rig lacks {section}.{name}') from None
    return values, tree


def plot(result, path: Path) -> None:
    """Measured against model-simulated y, P_L, v_e (free run on held-out data)."""
    import numpy as np

    from eha_control.analysis.plots import _plt, DPI

    data = result.held_out
    plt = _plt()
    fig, axes = plt.subplots(4, 1, figsize=(10, 10))
    nrmse = result.quality.get('free_run', {})
    t = data['t']
    # the pressure again over the 0.3 s where it moves most: the hydraulic mode,
    # cycle by cycle
    n = max(2, int(0.3 / max(t[1] - t[0], 1e-9)))
    p = data['p_load']
    starts = range(0, max(1, len(t) - n), max(1, n // 4))
    first = max(starts, key=lambda i: float(np.std(p[i:i + n])))
    zoom = slice(first, first + n)
    for ax, (name, label, unit, k, part) in zip(axes, (
            ('y', 'position y', 'mm', 1e3, slice(None)),
            ('p_load', 'load pressure P_L', 'bar', 1e-5, slice(None)),
            ('p_load', 'P_L, 0.3 s of it', 'bar', 1e-5, zoom),
            ('spool', 'spool v_e', 'v_e', 1.0, slice(None)))):
        ax.plot(t[part], data[name][part] * k, color='0.55', lw=0.8, label='measured')
        ax.plot(t[part], data[name + '_sim'][part] * k, color='C0', lw=1.0,
                label=f'model, free run (NRMSE {nrmse.get(name, float("nan")):.3g})')
        ax.set_ylabel(f'{label} [{unit}]')
        ax.grid(True, alpha=0.3)
        ax.legend(loc='upper right', fontsize=8)
    for ax in axes:
        ax.set_xlabel('time from the start of the held-out data [s]', fontsize=8)
    fig.suptitle(f'eha identify: measured vs identified model, held-out data of '
                 f'{"/".join(Path(data["bag"]).parts[-2:])}')
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def run(args) -> int:
    """Identify, print, write the files."""
    import json

    from eha_control.bag.reader import BagError
    from eha_control.identification.data import load_record
    from eha_control.identification.fit import identify
    from eha_control.identification.model_file import record, rig_stroke, write_model, write_rig

    if args.plan is not None:
        return write_plan(args)
    if not args.bags:
        raise UsageError('give at least one BAG (or --plan FILE)')
    if args.out is None:
        raise UsageError('--out FILE is required: the parameter file to write')
    outputs = (args.out, args.out.with_name(args.out.stem + '_rig.yaml'),
               args.out.with_suffix('.json'), args.out.with_suffix('.png'))
    existing = [str(p) for p in outputs if p.exists()]
    if existing:       # before the fit: nothing is lost, nothing overwritten
        raise UsageError(f'--out {args.out}: {", ".join(existing)} exist(s); choose another '
                         '--out or remove them')
    if not 0.0 < args.holdout < 0.9:
        raise UsageError(f'--holdout {args.holdout:g} must be > 0 and < 0.9')
    records = []
    for bag in args.bags:
        try:
            records.append(load_record(bag))
        except BagError as exc:
            raise UsageError(str(exc)) from None
    for rec in records:
        if rec.damage:           # fitted on what was read; the user must know what was not
            print(f'eha identify: warning: {rec.path}: {rec.damage}', file=sys.stderr)
        sign_check(rec)
    prior, tree = priors(args, records)
    try:
        result = identify(records, prior, holdout=args.holdout)
    except ValueError as exc:
        raise UsageError(f'cannot identify from {", ".join(map(str, args.bags))}: {exc}') \
            from None
    bags = [str(b) for b in args.bags]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_model(result, prior, bags, args.out, rig_stroke(tree))
    rig_path = args.out.with_name(args.out.stem + '_rig.yaml')
    write_rig(result, prior, tree, bags, rig_path, round(float(records[0].dt), 9))
    png = args.out.with_suffix('.png')
    if result.held_out is not None:
        plot(result, png)
    if args.json:
        print(json.dumps(record(result, prior, bags)))
        return 0
    for rec in records:
        for text in rec.report:
            print(f'{rec.path}: {text}')
    print(text_table(
        [(name, f'{e.value:.5g}', f'{e.sigma:.3g}', f'{e.prior:.5g}',
          e.unit + ('' if e.identified else f'  NOT IDENTIFIED: {e.why}; prior kept'))
         for name, e in result.estimates.items()],
        header=('parameter', 'estimate', '1-sigma', 'prior'), align='<>>>',
        widths=(14, 12, 10, 12), gap=' '))
    for kind, q in result.quality.items():
        if q:
            print(f'NRMSE held-out {kind.replace("_", "-")}: '
                  + ', '.join(f'{k} {v:.3g}' for k, v in q.items()))
    for text in result.report:
        if 'not identified' not in text:
            print(text)
    print(f'wrote {args.out}, {rig_path}, {args.out.with_suffix(".json")}'
          + (f', {png}' if result.held_out is not None else ''))
    return 0
