"""flap-analyze: reduce contract bags to trials.csv, slopes.csv, figures and summary.md.

    flap-analyze BAG [BAG...] --out DIR [--rig rig.yaml] [--progress] [--jobs N | --scheduler tcp://HOST:PORT]

BAG: rosbag2 directories, .mcap/.db3 files, or directories of them (split bags are merged in
time order; several bags, e.g. one per night, form one campaign and are reduced in parallel,
one bag per worker). Problems are reported on stderr naming the bag or trial; good trials are still
reported. Exit code: 0 when at least one trial was usable, 1 when nothing was, 2 for bad usage.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Optional, Sequence

from flap_common.rig import Rig

from ..campaign import Campaign, power_fits
from ..parallel import default_jobs, read_campaign


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='flap-analyze', description=__doc__.split('\n\n')[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('bags', nargs='+', metavar='BAG', help='rosbag2 dir, .mcap/.db3 file, or a directory of them')
    p.add_argument('--out', required=True, metavar='DIR', help='output directory (created)')
    p.add_argument('--rig', metavar='rig.yaml', help='rig geometry override (else /rig/description, '
                                                      'else the paper\'s rig)')
    p.add_argument('--progress', action='store_true', help='progress bar on stderr even when not a tty')
    p.add_argument('--se-target-per-deg', type=float, default=None,
                   help='mark sets whose slope SE is at or below this [1/deg]')
    p.add_argument('--no-figures', action='store_true', help='skip the PNG figures')
    p.add_argument('--jobs', type=int, default=None, metavar='N',
                   help='worker processes, one bag at a time each (default: the number of cores)')
    p.add_argument('--scheduler', metavar='tcp://HOST:PORT',
                   help='reduce the bags on this Dask distributed cluster instead (bags on a shared '
                        'file system)')
    return p


def _warn(msg: str) -> None:
    print(f'flap-analyze: {msg}', file=sys.stderr)


def run(bags: Sequence[str], out: Path, rig: Optional[Rig] = None, progress: bool = False,
        se_target_per_rad: Optional[float] = None, figures: bool = True, jobs: int = 1,
        scheduler: Optional[str] = None) -> dict:
    """The analysis behind the CLI; returns what was written and found (for tests and tools)."""
    reader = read_campaign(list(bags), rig=rig, jobs=jobs, scheduler=scheduler, progress=progress)
    campaign = Campaign(rig)
    campaign.extend(reader.rows)
    if rig is None:
        rig = reader.rig
        rig_source = ('/rig/description in ' + ', '.join(reader.rig_sources)) if reader.rig_sources \
            else 'paper defaults (no /rig/description in the bags)'
    else:
        rig_source = 'override (--rig)'
    campaign.rig = rig
    problems = [str(i) for i in reader.issues]
    problems += [f'{r.source}: {r.message}' if r.source else r.message for r in campaign.invalid_rows]
    problems += [f'trial {tid!r} (sweep {sid!r}): ABORTed, not reduced' for sid, tid in reader.aborted]
    problems += reader.notes
    rows = campaign.all_rows()
    problems += campaign.notes
    slopes = []
    fit_notes: list[str] = []
    fits: dict = {}
    if any(r.valid and r.wings_attached for r in rows):
        try:
            slopes = campaign.fit(se_target=se_target_per_rad)
        except ValueError as exc:
            fit_notes.append(f'stability fit failed: {exc}')
        fits = power_fits(slopes, fit_notes)
    problems += fit_notes

    from ..outputs import write_slopes_csv, write_trials_csv
    out.mkdir(parents=True, exist_ok=True)
    written = [write_trials_csv(out / 'trials.csv', rows), write_slopes_csv(out / 'slopes.csv', slopes)]
    figs = []
    if figures:
        from ..figures import write_figures
        try:
            figs = write_figures(out, rows, slopes, rig, fits)
        except Exception as exc:  # a figure must never lose the numbers
            problems.append(f'figures failed: {type(exc).__name__}: {exc}')
    from ..summary import render_summary
    (out / 'summary.md').write_text(render_summary(
        bags=reader.bags_read or [str(b) for b in bags], rig=rig, rig_source=rig_source, rows=rows,
        slopes=slopes, power_fits=fits, problems=problems, figures=figs, counts=reader.counts),
        encoding='utf-8')
    (out / 'problems.txt').write_text(''.join(p + '\n' for p in problems), encoding='utf-8')
    written += figs + [out / 'summary.md', out / 'problems.txt']
    return {'rows': rows, 'slopes': slopes, 'problems': problems, 'written': written,
            'power_fits': fits, 'reader': reader, 'rig': rig}


def main(argv: Optional[Sequence[str]] = None) -> int:
    args = build_parser().parse_args(argv)
    rig = None
    if args.rig:
        try:
            rig = Rig.from_yaml(args.rig)
        except (OSError, ValueError, TypeError) as exc:
            _warn(f'--rig {args.rig}: {exc}')
            return 2
        except Exception as exc:  # YAML syntax errors
            _warn(f'--rig {args.rig}: cannot read the rig file: {exc}')
            return 2
    se = None
    if args.se_target_per_deg is not None:
        if not (math.isfinite(args.se_target_per_deg) and args.se_target_per_deg > 0):
            _warn('--se-target-per-deg must be a positive number')
            return 2
        se = args.se_target_per_deg / (math.pi / 180.0)
    if args.jobs is not None and args.jobs < 1:
        _warn('--jobs must be at least 1')
        return 2
    try:
        result = run(args.bags, Path(args.out), rig=rig, progress=args.progress, se_target_per_rad=se,
                     figures=not args.no_figures, jobs=args.jobs or default_jobs(), scheduler=args.scheduler)
    except RuntimeError as exc:       # the Dask scheduler cannot be reached
        _warn(str(exc))
        return 2
    except OSError as exc:
        _warn(f'cannot write to {args.out}: {exc}')
        return 2
    for p in result['problems']:
        _warn(p)
    valid = [r for r in result['rows'] if r.valid]
    print(f'flap-analyze: {len(result["rows"])} trials ({len(valid)} valid), '
          f'{len(result["slopes"])} slope sets -> {args.out}')
    if not valid:
        _warn('nothing usable: no trial could be reduced (see the messages above)')
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
