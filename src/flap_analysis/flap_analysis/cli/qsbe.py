"""flap-qsbe: QSBE slope factors (slope / a0) for given Strouhal numbers.

St is Table 1's St = 2 R sin(theta_m) f / U. St = 0 is gliding (factor 1).
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from dataclasses import replace
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from flap_analysis import qsbe
from flap_common.rig import Rig


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='flap-qsbe',
        description='QSBE pitch-stiffness factors (d C_M_LE/d alpha) / a0 of Gissler & Breuer. '
                    'St = 2 R sin(theta_m) f / U (Table 1); St = 0 means gliding (factor 1).')
    p.add_argument('--strouhal', '-s', type=float, nargs='+', metavar='ST',
                   help='Strouhal numbers (Table 1 definition), >= 0 (required unless --figures)')
    p.add_argument('--figures', metavar='DIR', default=None,
                   help='write the model figures of the paper (stiffness_scaling, eff_AoA, S1, S4, S5) '
                        'as PNGs into DIR, with DIR/summary.md captioning each')
    p.add_argument('--amplitude-deg', type=float, default=None,
                   help='wingbeat amplitude theta_m in degrees (default: the rig\'s, 30)')
    p.add_argument('--rig', default=None, metavar='RIG.YAML',
                   help='rig geometry (span, tip radius, amplitude); default: the paper\'s Table 1')
    p.add_argument('--variants', action='store_true',
                   help='add the SI model variants: factor_no_cos, factor_geometric_aoa, factor_no_wind')
    p.add_argument('--a0', type=float, default=None,
                   help='gliding slope a0 [1/rad]: also print the predicted slopes per degree')
    p.add_argument('--format', choices=('csv', 'json'), default='csv')
    return p


def table(strouhal: Sequence[float], amplitude_rad: float, span_ratio: float, variants: bool,
          a0: Optional[float] = None) -> list[dict[str, float]]:
    """Rows of the output table (pure; the CLI prints them)."""
    st = np.asarray(strouhal, dtype=float)
    columns = {'strouhal': st,
               'factor_full': np.atleast_1d(qsbe.slope_factor_full(st, amplitude_rad, span_ratio)),
               'factor_reduced': np.atleast_1d(qsbe.slope_factor_reduced(st, amplitude_rad, span_ratio))}
    if variants:
        for v in qsbe.VARIANTS[1:]:
            columns[f'factor_{v}'] = np.atleast_1d(qsbe.slope_factor_full(st, amplitude_rad, span_ratio, v))
    if a0 is not None:
        per_deg = a0 * math.pi / 180.0
        columns['qsbe_full_per_deg'] = per_deg * columns['factor_full']
        columns['qsbe_reduced_per_deg'] = per_deg * columns['factor_reduced']
    return [{k: float(v[i]) for k, v in columns.items()} for i in range(st.size)]


def write_figures(out: Path, rig: Rig) -> list:
    """The model figures and their captions (out/summary.md); prints where they went."""
    from flap_analysis.figures.model import write_model_figures
    figs = write_model_figures(out, rig)
    lines = ['# flap-qsbe model figures', '',
             f'Rig: R = {rig.tip_radius_m} m, l = {rig.span_m} m, theta_m = {math.degrees(rig.amplitude_rad):.4g} deg; '
             'St = 2 R sin(theta_m) f / U (Table 1).', '']
    lines += [f'- `{f.name}`: {f.caption}' for f in figs]
    (out / 'summary.md').write_text('\n'.join(lines) + '\n', encoding='utf-8')
    print(f'flap-qsbe: {len(figs)} figures -> {out}', file=sys.stderr)
    return figs


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.strouhal is None and args.figures is None:
        parser.error('give --strouhal ST [ST ...] and/or --figures DIR')
    try:
        rig = Rig.from_yaml(args.rig) if args.rig else Rig()
        amplitude = rig.amplitude_rad if args.amplitude_deg is None else math.radians(args.amplitude_deg)
        if args.a0 is not None and not math.isfinite(args.a0):
            raise ValueError('--a0 must be a finite number (per radian)')
        if args.figures is not None:
            write_figures(Path(args.figures), replace(rig, amplitude_rad=amplitude))
        if args.strouhal is None:
            return 0
        rows = table(args.strouhal, amplitude, rig.span_ratio, args.variants, args.a0)
    except (OSError, ValueError) as exc:
        print(f'flap-qsbe: error: {exc}', file=sys.stderr)
        return 2
    if args.format == 'json':
        json.dump({'amplitude_rad': amplitude, 'span_ratio': rig.span_ratio,
                   'strouhal_definition': '2 R sin(theta_m) f / U', 'rows': rows}, sys.stdout, indent=1)
        sys.stdout.write('\n')
    else:
        writer = csv.DictWriter(sys.stdout, fieldnames=list(rows[0]), lineterminator='\n')
        writer.writeheader()
        for row in rows:
            writer.writerow({k: repr(v) for k, v in row.items()})
    return 0


if __name__ == '__main__':
    sys.exit(main())
