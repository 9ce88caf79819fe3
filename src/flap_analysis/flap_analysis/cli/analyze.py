"""flap-analyze: reduce contract bags to trials.csv, slopes.csv, figures and summary.md.

    flap-analyze BAG [BAG...] --out DIR [--rig rig.yaml] [--progress] [--figures paper]
                 [--jobs N | --scheduler tcp://HOST:PORT]
    flap-analyze BAG --mounting          # fit sensor_rpy_rad from a wind-off pitch sweep
    flap-analyze BAG --phase-calibration # the top of stroke: phase offset and galil.top_counts

BAG: rosbag2 directories, .mcap/.db3 files, or directories of them (split bags are merged in
time order; several bags, e.g. one per night, form one campaign; the recorder's bags are reduced
in parallel one segment file per worker, other bags one bag per worker). Problems are reported on stderr naming the bag or trial; good trials are still
reported. Exit code: 0 when at least one trial was usable, 1 when nothing was, 2 for bad usage.
"""
from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Optional, Sequence, Union

from flap_common.kinematics import KINEMATICS
from flap_common.rig import Rig

from ..bagreader import ContractReader
from ..campaign import Campaign
from ..parallel import default_jobs, read_campaign
from ..phase_calibration import LOST_STEP_TOL_DEG

if TYPE_CHECKING:                      # the fits' modules (scipy) load only when used
    from ..paper_fits import FitOptions


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='flap-analyze', description=__doc__.split('\n\n')[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('bags', nargs='+', metavar='BAG', help='rosbag2 dir, .mcap/.db3 file, or a directory of them')
    p.add_argument('--out', metavar='DIR', help='output directory (created; required unless --mounting)')
    p.add_argument('--rig', metavar='rig.yaml', help='rig geometry override (else /rig/description, '
                                                      'else the paper\'s rig)')
    p.add_argument('--progress', action='store_true', help='progress bar on stderr even when not a tty')
    p.add_argument('--se-target-per-deg', type=float, default=None,
                   help='mark sets whose slope SE is at or below this [1/deg]')
    p.add_argument('--no-figures', action='store_true', help='skip the PNG figures')
    p.add_argument('--drift-correction', choices=('plan', 'linear', 'none'), default='plan',
                   help='linear drift correction between each trial\'s before/after offsets: as the '
                        'plan asked (drift.correct, the default), for every trial, or none')
    paper = p.add_argument_group('the paper\'s readings (defaults: what the paper printed, as the lab\'s '
                                 'compareStabilityUI.m computes it; summary.md names each choice)')
    paper.add_argument('--figures', choices=('default', 'paper'), default='default',
                       help='paper: also every data figure of the paper the bags support')
    paper.add_argument('--weighted-fit', action='store_true',
                       help='weight the power law a St^b + c by 1/SE^2 (default: unweighted, the lab\'s power2)')
    paper.add_argument('--a0-weighted', action='store_true',
                       help='a0 = inverse-variance weighted mean of the gliding slopes (default: plain mean)')
    paper.add_argument('--reduced-convention', choices=('as_plotted', 'small_angle'), default='as_plotted',
                       help='reduced model: as_plotted = the printed a0 (0.93 + 3.95 St^2) with Table 1\'s St, '
                            'the paper\'s dashed line -0.12 St^2 - 0.028 (default); small_angle = the '
                            'model\'s own small-angle St inside (a0 (0.93 + 4.33 St^2) in Table 1\'s St, '
                            'which the text\'s 11-63 %% gains use)')
    paper.add_argument('--reduced-as-plotted', action='store_true', help=argparse.SUPPRESS)  # now the default
    paper.add_argument('--effective-wind', choices=('mean', 'rms'), default='mean',
                       help='u_eff of the grey (re-normalised) slopes: mean = mean |u_eff| over span and '
                            'cycle, as the lab divides by mean(u_rel) (default); rms = eq. 12\'s closed form')
    paper.add_argument('--pitch-inertia', type=float, default=None, metavar='KG_M2',
                       help='pitch moment of inertia of a free flier [kg m^2] for the quasi-static ratio '
                            'f / f_n (calc_nat_freq.m); without it only the stiffness and the inertia '
                            'above which f / f_n >= 10 are given')
    paper.add_argument('--sensor-accuracy-pct-fs', type=float, default=None, metavar='PCT',
                       help='the F/T sensor\'s accuracy from its calibration certificate [%% of full scale] '
                            'for the uncertainty budget (the .cal holds the full scale, not the accuracy; '
                            'without it the budget gives C_M per 1 %% FS)')
    paper.add_argument('--subtract-wind-off', action='store_true',
                       help='subtract the matching wind-off (U = 0) trial\'s mean wrench from each wind-on trial')
    p.add_argument('--gravity-model', action='store_true',
                   help="subtract each rig configuration's gravity model, fitted on its wind-off still sweep "
                        "(plans with tare.when: model, e.g. plans/paper-fast.yaml); reports its residuals")
    p.add_argument('--drift-chain', action='store_true',
                   help='follow the drift along the chain of wind-on offsets and subtract it from each trial '
                        '(plans with one tare per wind speed, e.g. plans/paper-fast.yaml)')
    p.add_argument('--mounting', action='store_true',
                   help='fit the sensor mounting (sensor_rpy_rad) from a wind-off pitch sweep and print it')
    cal = p.add_argument_group('phase calibration (the wingbeat motor\'s top of stroke, from wind-off flapping trials)')
    cal.add_argument('--phase-calibration', action='store_true',
                     help='fit the offset of the true top of stroke from the wind-off flapping trials, '
                          'print it and the galil.top_counts line for the rig file, flag lost steps')
    cal.add_argument('--kinematics', choices=KINEMATICS, default='fourbar',
                     help='the motor_node kinematics of the recording (default fourbar, the lab\'s)')
    cal.add_argument('--counts-per-wingbeat', type=float, default=51200.0, metavar='N',
                     help='galil.counts_per_rev x galil.gear_ratio of the rig file (default 51200)')
    cal.add_argument('--top-counts', type=float, default=0.0, metavar='N',
                     help='the galil.top_counts the bag was recorded with (default 0)')
    cal.add_argument('--lost-step-tol-deg', type=float, default=LOST_STEP_TOL_DEG, metavar='DEG',
                     help=f'flag trials whose offsets differ by more (default {LOST_STEP_TOL_DEG})')
    p.add_argument('--jobs', type=int, default=None, metavar='N',
                   help='worker processes, one bag segment at a time each (default: the number of cores)')
    p.add_argument('--scheduler', metavar='tcp://HOST:PORT',
                   help='reduce the bags on this Dask distributed cluster instead (bags on a shared '
                        'file system)')
    return p


def _load_fits() -> None:
    """Import what follows the reading (scipy's optimizers: about 0.5 s of CPU), meanwhile."""
    from .. import fits, outputs, paper_fits, summary  # noqa: F401


def _warn(msg: str) -> None:
    print(f'flap-analyze: {msg}', file=sys.stderr)


def run(bags: Sequence[str], out: Path, rig: Optional[Rig] = None, progress: bool = False,
        se_target_per_rad: Optional[float] = None, figures: bool = True,
        drift_correction: str = 'plan', options: Union['FitOptions', dict, None] = None,
        paper_figures: bool = False, jobs: int = 1, scheduler: Optional[str] = None) -> dict:
    """The analysis behind the CLI; returns what was written and found (for tests and tools).

    ``options``: FitOptions, or its keyword arguments (the fits' modules, scipy among them, are
    then imported while the workers read, not before).
    """
    reader = read_campaign(list(bags), rig=rig, jobs=jobs, scheduler=scheduler, progress=progress,
                           drift_correction=drift_correction, on_started=_load_fits)
    from ..paper_fits import FitOptions, fit_slopes
    if isinstance(options, dict):
        options = FitOptions(**options)
    options = replace(options or FitOptions(), se_target_per_rad=se_target_per_rad)
    campaign = Campaign(rig)
    campaign.extend(reader.rows)
    if rig is None:
        rig = reader.rig
        rig_source = ('/rig/description in ' + ', '.join(reader.rig_sources)) if reader.rig_sources \
            else 'paper defaults (no /rig/description in the bags)'
    else:
        rig_source = 'override (--rig)'
    campaign.rig = rig
    wind_off_notes: list[str] = []
    if options.drift_chain:        # first: the gravity model is fitted on drift-free readings
        from ..drift_chain import subtract_chained_drift
        campaign.rows, c_notes = subtract_chained_drift(campaign.rows, list(bags), rig)
        wind_off_notes += c_notes
    if options.gravity_model:      # before the wind-off subtraction: that one then sees inertia only
        from ..gravity_model import subtract_gravity_model
        campaign.rows, g_notes, g_problems = subtract_gravity_model(campaign.rows, rig)
        wind_off_notes += g_problems + g_notes
    if options.wind_off_subtract:
        from ..windoff import subtract_wind_off
        campaign.rows, off_notes = subtract_wind_off(campaign.rows, rig)
        wind_off_notes += off_notes
    problems = [str(i) for i in reader.issues]
    problems += [f'{r.source}: {r.message}' if r.source else r.message for r in campaign.invalid_rows]
    problems += [f'trial {tid!r} (sweep {sid!r}): ABORTed, not reduced' for sid, tid in reader.aborted]
    problems += reader.notes
    rows = campaign.all_rows()
    problems += campaign.notes + wind_off_notes
    from ..phase_calibration import row_lost_step_notes
    problems += row_lost_step_notes(rows)
    from ..settle_check import settle_lines
    settle_text, settle_problems = settle_lines(rows)
    problems += settle_problems
    from ..fits import CampaignFits
    slopes = []
    fit_notes: list[str] = []
    fits = CampaignFits(weighted=options.weighted_power_law)
    if any(r.valid and r.wings_attached for r in rows):
        try:
            slopes, fits = fit_slopes(campaign.wings_rows(), campaign.rows, rig, options, fit_notes)
        except ValueError as exc:
            fit_notes.append(f'stability fit failed: {exc}')
    problems += fit_notes
    from ..provenance import attach, read_provenance, summarise
    prov = read_provenance(list(bags))       # its notes (e.g. bags without /ft/status) go to summary.md
    rows = attach(rows, prov)
    provenance = summarise([r for r in rows if r.valid], prov.notes)
    from ..drift_correction import read_drift_records
    from ..paper_tables import campaign_tables
    tables = campaign_tables(slopes, fits, campaign.wings_rows() + [r for r in campaign.rows if not r.body_subtracted],
                             rig, drift=read_drift_records(list(bags)),
                             sensor_accuracy_pct_fs=options.sensor_accuracy_pct_fs,
                             pitch_inertia_kgm2=options.pitch_inertia_kgm2)
    problems += tables.warnings

    from ..outputs import write_slopes_csv, write_slopes_mat, write_trials_csv, write_trials_mat
    out.mkdir(parents=True, exist_ok=True)
    written = [write_trials_csv(out / 'trials.csv', rows), write_slopes_csv(out / 'slopes.csv', slopes),
               write_trials_mat(out / 'trials.mat', rows), write_slopes_mat(out / 'slopes.mat', slopes)]
    from ..report_tables import write_tables
    written += write_tables(out, tables)
    figs, skipped = [], []
    if figures:
        from ..figures import write_figures
        try:
            figs, skipped = write_figures(out, rows, slopes, rig, fits, paper=paper_figures, options=options,
                                          banner=provenance.banner())
        except Exception as exc:  # a figure must never lose the numbers
            problems.append(f'figures failed: {type(exc).__name__}: {exc}')
    from ..summary import render_summary
    (out / 'summary.md').write_text(render_summary(
        bags=reader.bags_read or [str(b) for b in bags], rig=rig, rig_source=rig_source, rows=rows,
        slopes=slopes, power_fits=fits, problems=problems, figures=figs, counts=reader.counts,
        options=options, skipped_figures=skipped, provenance=provenance, tables=tables,
        settle=settle_text), encoding='utf-8')
    (out / 'problems.txt').write_text(''.join(p + '\n' for p in problems), encoding='utf-8')
    written += [f.path for f in figs] + [out / 'summary.md', out / 'problems.txt']
    return {'rows': rows, 'slopes': slopes, 'problems': problems, 'written': written,
            'power_fits': fits, 'reader': reader, 'rig': rig, 'skipped_figures': skipped,
            'provenance': provenance, 'tables': tables}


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
    if args.mounting:
        return _mounting(args.bags, rig, args.progress)
    if args.phase_calibration:
        return _phase_calibration(args, rig)
    if not args.out:
        _warn('--out DIR is required (except with --mounting)')
        return 2
    if args.jobs is not None and args.jobs < 1:
        _warn('--jobs must be at least 1')
        return 2
    options = dict(weighted_power_law=args.weighted_fit,
                   a0_weighting='weighted' if args.a0_weighted else 'mean',
                   reduced_convention=args.reduced_convention,
                   effective_wind=args.effective_wind, wind_off_subtract=args.subtract_wind_off,
                   gravity_model=args.gravity_model, drift_chain=args.drift_chain,
                   pitch_inertia_kgm2=args.pitch_inertia, sensor_accuracy_pct_fs=args.sensor_accuracy_pct_fs)
    for name, v in (('--pitch-inertia', args.pitch_inertia), ('--sensor-accuracy-pct-fs', args.sensor_accuracy_pct_fs)):
        if v is not None and not (math.isfinite(v) and v > 0):
            _warn(f'{name} must be a positive number')
            return 2
    try:
        result = run(args.bags, Path(args.out), rig=rig, progress=args.progress, se_target_per_rad=se,
                     figures=not args.no_figures, drift_correction=args.drift_correction,
                     options=options, paper_figures=args.figures == 'paper',
                     jobs=args.jobs or default_jobs(), scheduler=args.scheduler)
    except RuntimeError as exc:       # the Dask scheduler cannot be reached
        _warn(str(exc))
        return 2
    except OSError as exc:
        _warn(f'cannot write to {args.out}: {exc}')
        return 2
    for p in result['problems']:
        _warn(p)
    for name, why in result['skipped_figures']:
        _warn(f'figure {name} not drawn: {why}')
    valid = [r for r in result['rows'] if r.valid]
    print(f'flap-analyze: {len(result["rows"])} trials ({len(valid)} valid), '
          f'{len(result["slopes"])} slope sets -> {args.out}')
    if not valid:
        _warn('nothing usable: no trial could be reduced (see the messages above)')
        return 1
    return 0


def _mounting(bags: Sequence[str], rig: Optional[Rig], progress: bool) -> int:
    """--mounting: fit sensor_rpy_rad from the bags' wind-off still trials and print it."""
    from ..mounting import fit_mounting, wind_off_means
    reader = ContractReader(list(bags), rig=rig, progress=progress)
    alpha, means, notes = wind_off_means(win for _, win in reader.windows())
    for note in [str(i) for i in reader.issues] + notes:
        _warn(note)
    try:
        fit = fit_mounting(alpha, means)
    except ValueError as exc:
        _warn(f'{exc} (found {alpha.size} wind-off still angles: U = 0 and f = 0 in the trial specs)')
        return 1
    print(fit.report())
    return 0


def _phase_calibration(args, rig: Optional[Rig]) -> int:
    """--phase-calibration: the offset of the top of stroke from the wind-off flapping trials."""
    from ..phase_calibration import calibrate
    if not (math.isfinite(args.counts_per_wingbeat) and args.counts_per_wingbeat > 0):
        _warn('--counts-per-wingbeat must be a positive number')
        return 2
    reader = ContractReader(list(args.bags), rig=rig, progress=args.progress)
    pooled, per, notes = calibrate((win for _, win in reader.windows()), rig=rig,
                                   kinematics=args.kinematics, tolerance_deg=args.lost_step_tol_deg)
    for note in [str(i) for i in reader.issues]:
        _warn(note)
    if pooled is None:
        for note in notes:
            _warn(note)
        _warn('no wind-off flapping trial to calibrate from (U = 0, f > 0, wings on): run the plan step '
              'phase_calibration, or a trial at wind 0 with the wings flapping')
        return 1
    print(pooled.report(args.counts_per_wingbeat, args.top_counts))
    if len(per) > 1:
        print('per trial (lost steps move the offset between trials):')
        for f in per:
            print(f'  {f.trial_ids[0]}: {f.offset_deg:.2f} +- {f.se_deg:.2f} deg, {f.n_wingbeats} wingbeats')
    for note in notes:
        _warn(note)
    return 0


if __name__ == '__main__':
    sys.exit(main())
