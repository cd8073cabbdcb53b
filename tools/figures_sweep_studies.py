"""Two of the thesis's studies as ``hosm sweep`` runs, and the README's figures of them.

1. **The convergence regions of Khan's law** (Khan 2003 §5.4, eq. 5.31 and 5.35): scenario
   ``khan_regions`` (``y'' = 1 + u``, so ``sup F/G = 1``, from ``y = 1`` at rest, k = W = 1),
   ``hosm sweep`` over a grid of ``u0`` x ``lambda``. Figure ``doc/figures/sweep_khan_regions.png``:
   the IAE of ``y`` at each grid point (colour, log scale), the points that did not converge
   crossed out (the sweep's ``converged``: settled within 2 % of the unit step and sliding, and
   here also settled at least ``HELD`` s before the end),
   and the sufficient condition ``lambda > u0 > sup F/G`` of eq. 5.35 drawn: the line
   ``u0 = F/G = 1`` and the diagonal ``lambda = u0``. §5.4.6 reads: unbounded for
   ``u0 < F/G``, unbounded oscillation for ``lambda < u0``, a constant-amplitude oscillation
   at ``lambda = u0``, damped for ``lambda > u0 > F/G``.
2. **The SI engine under +-20 % parameter variations** (§4.5.3, Fig. 4.12: "modifying open loop
   parameters such as rotational moment of inertia J, spark advance and optimal
   stoichiometric air-fuel ratio AFR, up to 20% from their nominal values"; the manifold's
   RT/V is added as the issue asks): scenario ``ic_engine_st_tuned`` (super-twisting, W = 6,
   lambda = 2, speed 300 -> 450 -> 300 rad/s), ``hosm sweep`` with the four scales drawn
   uniformly within +-20 %. Figure ``doc/figures/sweep_ic_engine_variations.png``: histograms
   of the worst step's settling time (2 % band of the 150 rad/s step, 3 rad/s), its overshoot,
   the steady-state error (the mean over the last tenth of the last set point, 0.5 s) and the
   IAE, and the IAE against each scale (which variation costs most).

Prints the ``hosm sweep`` commands, their summaries (the tool's worst-case tables) and a Markdown
summary for the README. The grid's size and the number of draws are options (the defaults are
the README's: 15 x 17 grid points, 200 draws, seed 1).

Usage: ``python tools/figures_sweep_studies.py [--study both|khan|engine] [--grid 15x17] [--draws 200]
[--seed 1] [--out doc/figures]``.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from hosm_ros import offline
from hosm_ros.sweep import table

#: sup F/G of eq. 5.31 (F = 1, G = 1).
F_OVER_G = 1.0
#: The (u0, lambda) plane of the map: both from 0.2 to 3.0 and 4.0 (a choice: the §5.4 figures'
#: gains lie within it, u0 = 0.5 ... 2, lambda = 2 ... 5.5).
U0_RANGE = (0.2, 3.0)
LAM_RANGE = (0.2, 4.0)
#: A run counts as converged when it also stayed settled for the last HELD s (a choice: the
#: last tenth of the 20 s run).
HELD = 2.0
SCALES = ('inertia_scale', 'spark_scale', 'afr_scale', 'manifold_scale')
HISTOGRAMS = (('N.settling_time', 'settling time of the worst step [s]'),
              ('N.overshoot_percent', 'overshoot of the worst step [%]'),
              ('N.steady_state_error', 'mean N - N_ref over the last 0.5 s [rad/s]'),
              ('N.iae', 'IAE of N [rad]'))


def hosm_sweep(args: list[str]) -> str:
    """Run ``hosm sweep`` with ``args``; its output (the worst-case table and summary)."""
    command = [sys.executable, '-m', 'hosm_ros.cli.main', 'sweep', *args]
    print('$ hosm sweep ' + ' '.join(args), flush=True)
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        msg = f'hosm sweep failed ({done.returncode}): {done.stderr.strip() or done.stdout.strip()}'
        raise SystemExit(msg)
    print(done.stdout, flush=True)
    return done.stdout


def columns(path: Path) -> dict[str, np.ndarray]:
    t = table.read(path)
    return {name: np.asarray(t.column(name).to_pylist(), dtype=object) for name in t.column_names}


def numbers(values: np.ndarray) -> np.ndarray:
    return np.array([math.nan if v is None else float(v) for v in values])


def khan_regions(folder: Path, out: Path, grid: tuple[int, int]) -> str:
    """Study 1: the sweep, the map, and a Markdown summary."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm
    from hosm_ros.bag.plots import STYLE

    csv = folder / 'khan_regions.csv'
    hosm_sweep(['khan_regions', '--grid', f'controller:u0={U0_RANGE[0]}:{U0_RANGE[1]}:{grid[0]}',
                '--grid', f'controller:lam={LAM_RANGE[0]}:{LAM_RANGE[1]}:{grid[1]}', '--out', str(csv)])
    c = columns(csv)
    u0, lam = numbers(c['controller:u0']), numbers(c['controller:lam'])
    # converged: the sweep's judgement, and settled at least HELD s before the end (an oscillation
    # whose last samples happen to lie in the band is "settled" at the very end by the metric)
    held_until = offline.load('khan_regions').duration - HELD
    iae = numbers(c['y.iae'])
    ok = c['converged'].astype(bool) & (np.nan_to_num(numbers(c['y.settling_time']), nan=np.inf) <= held_until)
    us, ls = np.unique(u0), np.unique(lam)
    value = np.full((len(ls), len(us)), math.nan)
    conv = np.zeros_like(value, dtype=bool)
    for a, b, v, good in zip(u0, lam, iae, ok):
        i, j = int(np.searchsorted(ls, b)), int(np.searchsorted(us, a))
        value[i, j], conv[i, j] = v, good
    inside = (lam > u0) & (u0 > F_OVER_G)
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(7.0, 5.8), layout='constrained')
        finite = value[np.isfinite(value) & (value > 0)]
        mesh = ax.pcolormesh(us, ls, value, shading='nearest', cmap='viridis_r',
                             norm=LogNorm(finite.min(), finite.max()))
        fig.colorbar(mesh, ax=ax, label='IAE of y over the 20 s run')
        bad = ~conv
        uu, ll = np.meshgrid(us, ls)
        ax.plot(uu[bad], ll[bad], 'x', color='crimson', ms=5, label='did not converge in 20 s')
        ax.axvline(F_OVER_G, color='k', lw=1.5, label='u0 = sup F/G = 1')
        edge = np.array([F_OVER_G, LAM_RANGE[1]])
        ax.plot(edge, edge, 'k--', lw=1.5, label='lambda = u0')
        ax.fill_between([F_OVER_G, U0_RANGE[1]], [F_OVER_G, U0_RANGE[1]], LAM_RANGE[1] + 0.1, facecolor='none',
                        hatch='//', edgecolor='0.35', lw=0, label='sufficient region lambda > u0 > F/G (eq. 5.35)')
        ax.set_xlim(U0_RANGE[0] - 0.1, U0_RANGE[1] + 0.1)
        ax.set_ylim(LAM_RANGE[0] - 0.1, LAM_RANGE[1] + 0.1)
        ax.set_xlabel('u0')
        ax.set_ylabel('lambda')
        ax.set_title(f"Khan's law on y'' = 1 + u (Khan 2003 eq. 5.31), k = W = 1: {len(u0)} runs of hosm sweep",
                     fontsize=10)
        fig.legend(loc='outside lower center', ncols=2, fontsize=8)
        path = out / 'sweep_khan_regions.png'
        fig.savefig(path)
        plt.close(fig)
    print(f'figure: {path}')
    odd = ', '.join(f'(u0 = {a:.3g}, lambda = {b:.3g})' for a, b in zip(u0[~inside & ok], lam[~inside & ok]))
    return (f'| Khan regions | {len(u0)} | {int(np.sum(inside & ok))} of {int(np.sum(inside))} inside eq. 5.35 '
            f'converged; {int(np.sum(~inside & ok))} of {int(np.sum(~inside))} outside it{": " + odd if odd else ""} |')


def engine_variations(folder: Path, out: Path, draws: int, seed: int) -> str:
    """Study 2: the Monte Carlo, the histograms and scatters, and a Markdown summary."""
    import matplotlib.pyplot as plt
    from hosm_ros.bag.plots import STYLE

    csv = folder / 'ic_engine_variations.csv'
    vary = [a for name in SCALES for a in ('--vary', f'plant:{name}=uniform:-20%:+20%')]
    hosm_sweep(['ic_engine_st_tuned', *vary, '-n', str(draws), '--seed', str(seed), '--out', str(csv)])
    c = columns(csv)
    ok = c['converged'].astype(bool)
    scale = {name: numbers(c[f'engine_plant:{name}']) for name in SCALES}
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(2, 4, figsize=(13.0, 6.0), layout='constrained')
        for ax, (column, label) in zip(axes[0], HISTOGRAMS):
            v = numbers(c[column])
            finite = v[np.isfinite(v)]
            ax.hist(finite, bins=20)
            missing = len(v) - len(finite)
            ax.set_xlabel(label + (f'\n({missing} runs never settled)' if missing else ''))
            ax.set_ylabel('runs')
        iae = numbers(c['N.iae'])
        for ax, name in zip(axes[1], SCALES):
            ax.plot(scale[name], iae, '.', ms=4)
            ax.set_xlabel(name)
            ax.set_ylabel('IAE of N [rad]')
        fig.suptitle(f'SI engine, super-twisting W = 6, lambda = 2 (Khan 2003 §4.5.3): J, spark, AFR and RT/V '
                     f'within +-20 %, {len(ok)} draws of hosm sweep (seed {seed}), {int(ok.sum())} converged',
                     fontsize=10)
        path = out / 'sweep_ic_engine_variations.png'
        fig.savefig(path)
        plt.close(fig)
    print(f'figure: {path}')
    settle = numbers(c['N.settling_time'])
    over = numbers(c['N.overshoot_percent'])
    sse = np.abs(numbers(c['N.steady_state_error']))
    return (f'| SI engine +-20 % | {len(ok)} | {int(ok.sum())} converged; settling median '
            f'{np.nanmedian(settle):.2f} s, worst {np.nanmax(settle):.2f} s; overshoot worst {np.nanmax(over):.2f} %; '
            f'steady-state error worst {np.nanmax(sse):.3f} rad/s |')


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--grid', default='15x17', help="u0 x lambda points of the map (default 15x17)")
    parser.add_argument('--draws', type=int, default=200, help='Monte Carlo draws of the engine (default 200)')
    parser.add_argument('--seed', type=int, default=1, help='seed of the draws (default 1)')
    parser.add_argument('--study', choices=('both', 'khan', 'engine'), default='both',
                        help='which study (default both)')
    parser.add_argument('--out', type=Path, default=Path(__file__).resolve().parent.parent / 'doc' / 'figures')
    args = parser.parse_args(argv)
    try:
        grid = tuple(int(n) for n in args.grid.lower().split('x'))
    except ValueError:
        grid = ()
    if len(grid) != 2 or min(grid) < 2:
        parser.error(f'--grid takes Nu0xNlambda with both at least 2, e.g. 15x17, not {args.grid!r}')
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        rows = [khan_regions(Path(tmp), args.out, grid)] if args.study in ('both', 'khan') else []
        if args.study in ('both', 'engine'):
            rows.append(engine_variations(Path(tmp), args.out, args.draws, args.seed))
    print('\n| study | runs | result |\n| --- | --- | --- |\n' + '\n'.join(rows))
    return 0


if __name__ == '__main__':
    sys.exit(main())
