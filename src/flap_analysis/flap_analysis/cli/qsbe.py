"""flap-qsbe: QSBE slope factors (slope / a0) for given Strouhal numbers.

St is Table 1's St = 2 R sin(theta_m) f / U. St = 0 is gliding (factor 1).
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from typing import Optional, Sequence

import numpy as np

from flap_analysis import qsbe
from flap_common.rig import Rig


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='flap-qsbe',
        description='QSBE pitch-stiffness factors (d C_M_LE/d alpha) / a0 of Gissler & Breuer. '
                    'St = 2 R sin(theta_m) f / U (Table 1); St = 0 means gliding (factor 1).')
    p.add_argument('--strouhal', '-s', type=float, nargs='+', required=True, metavar='ST',
                   help='Strouhal numbers (Table 1 definition), >= 0')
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


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = _parser().parse_args(argv)
    try:
        rig = Rig.from_yaml(args.rig) if args.rig else Rig()
        amplitude = rig.amplitude_rad if args.amplitude_deg is None else math.radians(args.amplitude_deg)
        if args.a0 is not None and not math.isfinite(args.a0):
            raise ValueError('--a0 must be a finite number (per radian)')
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
