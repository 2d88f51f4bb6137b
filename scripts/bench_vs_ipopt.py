#!/usr/bin/env python3
"""Side by side in one run: swimleg's SQP (target/release/optimize) and the
CasADi + IPOPT peer scripts on the same problems.

What it needs:
  - a release build of optimize: `cargo build --release --bin optimize`
    (or another binary given by --tool);
  - the folder with the CasADi + IPOPT peer scripts: ipopt_solve.py (B1 and B2,
    with collocate.py and modelp.py beside it) and kick_ocp.py (the kick design
    and its grid, with modelw_ca.py beside it), given as --peers DIR or in the
    environment variable SWIMLEG_IPOPT_PEERS; a clone of swimleg does not
    include them;
  - the Python packages casadi, numpy and scipy (collocate.py imports scipy) in
    the Python that runs this script, which also runs the peers, e.g.
    `python3 -m venv ~/ipopt-venv && ~/ipopt-venv/bin/pip install numpy scipy casadi`.
A missing folder, script, package or binary stops it with one line on stderr
and exit code 2.

  python3 scripts/bench_vs_ipopt.py --peers DIR     # B1, B2 (HS, N=100), kick design (HS, N=50)
  python3 scripts/bench_vs_ipopt.py --peers DIR --qp-solver both   # each row with Clarabel, then the structured QP
  python3 scripts/bench_vs_ipopt.py --peers DIR --grid --Ns 25,50,100 --schemes hs,trap
  python3 scripts/bench_vs_ipopt.py --peers DIR --grid --freqs 1.2,1.6,2.0 --thrusts 2,4   # another grid
  python3 scripts/bench_vs_ipopt.py --summary grid.json   # a grid's summary again, from --json

Run from the repository root after `cargo build --release`. Prints one row per
problem: iterations and seconds of both solvers, each by the same protocol
(B1/B2: the median of 3 solves in one process, ours by `optimize bench
--problem ... --repeats 3`, IPOPT's by ipopt_solve.py; the kick design and the
grid: one solve, ours the solution.json's solve_seconds of an `optimize` run,
IPOPT's solver call), our time over
IPOPT's, and J's relative difference. Timings depend on the machine's load:
only rows of one run compare. For the three problems the two solvers take
turns (`--rounds`, ours then the peer's, each round), so that a drift of the
machine's speed within the run reaches both; the row gives the medians of
both times and of the rounds' time ratios, with the ratios' range. The grid
is the kick design retuned as src/app/kick_grid.rs does (duration 1/f, the
seeding sinusoid's omega 2 pi f, min_mean_thrust). `--qp-solver` picks our
QP solver (the problem's `solver.qp_solver`, written into a copy of the
problem file beside it for the run): `clarabel` (the problems' own
setting), `structured` (the Riccati interior point), or `both` (each row
with Clarabel, then again with the structured QP, in the same run); each
row says which solver ran, from our output."""
import argparse
import importlib.util
import json
import math
import os
import re
import statistics
import subprocess
import sys
import tempfile
from contextlib import contextmanager

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PEERS_ENV = 'SWIMLEG_IPOPT_PEERS'
PEERS = None  # the peer scripts' folder, set by --peers or SWIMLEG_IPOPT_PEERS
TOOL = os.path.join(ROOT, 'target', 'release', 'optimize')
KICK = os.path.join(ROOT, 'problems', 'kick_freestyle_design.json')
SCHEME = {'hs': 'hermite-simpson', 'trap': 'trapezoidal'}
ENV = dict(os.environ, OMP_NUM_THREADS='1')


def set_tool(path):
    global TOOL
    TOOL = os.path.abspath(path)


# The peer scripts each run needs, with the modules they import from beside them.
PEER_SCRIPTS = {'B1/B2': ('ipopt_solve.py', 'collocate.py', 'modelp.py'),
                'kick design': ('kick_ocp.py', 'modelw_ca.py')}
PEER_PACKAGES = ('casadi', 'numpy', 'scipy')


def fail(message):
    """One line on stderr, exit code 2 (what is missing and what to do)."""
    print(f"bench_vs_ipopt.py: {message}", file=sys.stderr)
    sys.exit(2)


def set_peers(folder, grid, label):
    """Check and set the peer scripts' folder, the packages the peers import
    and our binary before anything runs; `grid` needs only the kick design's.
    `label` names where the folder came from in the messages."""
    global PEERS
    if not folder:
        fail(f"the CasADi + IPOPT peer scripts' folder is not given: pass --peers DIR "
             f"or set {PEERS_ENV}")
    if not os.path.isdir(folder):
        fail(f"{label}: no such folder (it must hold the CasADi + IPOPT peer scripts "
             f"ipopt_solve.py and kick_ocp.py)")
    runs = ('kick design',) if grid else ('B1/B2', 'kick design')
    for run in runs:
        for script in PEER_SCRIPTS[run]:
            if not os.path.isfile(os.path.join(folder, script)):
                fail(f"{label}: {script} is missing (needed for {run}); "
                     f"give the folder with the CasADi + IPOPT peer scripts")
    for package in PEER_PACKAGES:
        if importlib.util.find_spec(package) is None:
            fail(f"Python package {package} is missing in {sys.executable} (the peers need "
                 f"{', '.join(PEER_PACKAGES)}): pip install {' '.join(PEER_PACKAGES)}")
    if not os.path.isfile(TOOL):
        fail(f"{TOOL}: no such binary: run `cargo build --release --bin optimize` "
             f"or pass --tool")
    PEERS = os.path.abspath(folder)


@contextmanager
def with_qp_solver(problem, qp_solver):
    """`problem` with `solver.qp_solver` set to `qp_solver`: a copy beside it
    (relative paths in it still resolve), removed afterwards; the file
    itself for `clarabel` when it sets nothing."""
    d = json.load(open(problem))
    section = d.get('optimize', {}).get('solver', {})
    if qp_solver == section.get('qp_solver', 'clarabel'):
        yield problem
        return
    d['optimize'].setdefault('solver', {})['qp_solver'] = qp_solver
    fd, path = tempfile.mkstemp(prefix='.vs_ipopt_', suffix='.json', dir=os.path.dirname(problem))
    try:
        with os.fdopen(fd, 'w') as f:
            json.dump(d, f, indent=1)
        yield path
    finally:
        os.remove(path)


def ours(problem, n, scheme):
    with tempfile.TemporaryDirectory(prefix='vs_ipopt_') as d:
        subprocess.run([TOOL, '--problem', problem, '--out', d, '--intervals', str(n),
                        '--transcription', SCHEME[scheme]], capture_output=True, text=True, cwd=ROOT)
        s = json.load(open(os.path.join(d, 'solution.json')))
    return dict(J=s['objective'], it=s['iterations'], status=s['status'], t=s['solve_seconds'],
                qp_solver=s.get('qp', {}).get('solver', 'clarabel'))


def ours_repeated(problem, n, scheme, repeats=3):
    """Our solve by the peer's protocol for B1/B2 (ipopt_solve.py: the median
    of 3 solves in one process): `optimize bench --problem ... --repeats 3`."""
    out = subprocess.run([TOOL, 'bench', '--problem', problem, '--intervals', str(n),
                          '--transcription', SCHEME[scheme], '--repeats', str(repeats), '--json'],
                         capture_output=True, text=True, cwd=ROOT).stdout
    r = json.loads(out)
    return dict(J=r['objective'], it=r['iterations'], status=r['status'], t=r['solve_seconds'],
                qp=statistics.median(r['qp_seconds_each']), qp_solver=r.get('qp_solver', 'clarabel'))


def ipopt_bench(name, scheme, n):
    out = subprocess.run([sys.executable, os.path.join(PEERS, 'ipopt_solve.py'), name, scheme, str(n)],
                         capture_output=True, text=True, env=ENV, cwd=ROOT).stdout
    r = json.loads(out.strip().splitlines()[-1])
    return dict(J=r['J'], it=r['iters'], status=r['status'], t=r['solve_seconds'])


def ipopt_kick(problem, n, scheme, freq=None, thrust=None):
    cmd = [sys.executable, os.path.join(PEERS, 'kick_ocp.py'), 'solve', '--problem', problem,
           '--N', str(n), '--scheme', scheme]
    if freq is not None:
        cmd += ['--freq', str(freq)]
    if thrust is not None:
        cmd += ['--min-thrust', str(thrust)]
    out = subprocess.run(cmd, capture_output=True, text=True, env=ENV, cwd=ROOT).stdout
    m = re.search(r'J=(\S+) it=(\d+) (\S+) t_solve=(\S+)s', out)
    if not m:
        return dict(J=math.nan, it=0, status='peer failed', t=math.nan)
    return dict(J=float(m.group(1)), it=int(m.group(2)), status=m.group(3), t=float(m.group(4)))


def retuned(freq, thrust, folder):
    d = json.load(open(KICK))
    o = d['optimize']
    o['duration'] = 1.0 / freq
    o['objective']['tracking']['reference']['sinusoid']['omega'] = 2 * math.pi * freq
    o.setdefault('cycle', {})['min_mean_thrust'] = thrust
    d['name'] = f'kick_{freq}Hz_{thrust}N'
    path = os.path.join(folder, d['name'] + '.json')
    json.dump(d, open(path, 'w'), indent=1)
    return path


def time_ratio(a, b):
    return a['t'] / b['t'] if b['t'] and b['t'] == b['t'] else math.nan


def row(label, scheme, n, a, b, ratios=None):
    ratio = statistics.median(ratios) if ratios else time_ratio(a, b)
    spread = f" ({min(ratios):.2f}-{max(ratios):.2f})" if ratios else ''
    dj = (a['J'] - b['J']) / abs(b['J']) if b['J'] == b['J'] else math.nan
    label = f"{label} [{a['qp_solver']}]" if 'qp_solver' in a else label
    print(f"{label:36s} {scheme:4s} {n:4d} | ours {a['it']:4d} it {a['t']:7.3f} s {a['status']:14s} | "
          f"IPOPT {b['it']:4d} it {b['t']:7.3f} s {b['status']:18s} | t ratio {ratio:5.2f}{spread} | "
          f"it ratio {a['it'] / max(b['it'], 1):4.2f} | dJ/J {dj:+.1e}", flush=True)
    return dict(problem=label, scheme=scheme, N=n, ours=a, ipopt=b, time_ratio=ratio,
                round_ratios=ratios, dJ=dj)


def in_turns(label, scheme, n, run_ours, run_peer, rounds):
    """`rounds` rounds of our solve then the peer's; the row of their medians."""
    pairs = [(run_ours(), run_peer()) for _ in range(rounds)]
    a = dict(pairs[-1][0], t=statistics.median(p[0]['t'] for p in pairs))
    b = dict(pairs[-1][1], t=statistics.median(p[1]['t'] for p in pairs))
    r = row(label, scheme, n, a, b, [time_ratio(x, y) for x, y in pairs])
    if 'qp' in a:
        qp = statistics.median(p[0]['qp'] for p in pairs)
        who = "the structured QP's" if a.get('qp_solver') == 'structured' else "Clarabel's"
        print(f"{'':26s}      of ours: {who} QP solves {qp:.3f} s, "
              f"{qp / b['t']:.2f} of IPOPT's time", flush=True)
        r['ours_qp_seconds'] = qp
    return r


SAME_OPTIMUM = 1e-6  # |dJ/J| at which both solvers reached the same local optimum (issue 12)


def same_optimum(r):
    return abs(r['dJ']) <= SAME_OPTIMUM


def over_iterations(r):
    """Issue 12's bound: at most 1.5x IPOPT's iterations."""
    return r['ours']['it'] > 1.5 * r['ipopt']['it']


def grid_summary(rows):
    """The grid against issue 12's criteria: per scheme and N, how many
    converged, iterations and seconds of both, how many reached the same
    optimum (|dJ/J| <= 1e-6) and of those how many took over 1.5x IPOPT's
    iterations; then the totals and the rows over 1.5x, as Markdown."""
    print('\n| scheme | N | converged ours / IPOPT | iterations ours / IPOPT '
          '| seconds ours / IPOPT | same optimum | of those over 1.5x |')
    print('|---|---|---|---|---|---|---|')
    keys = sorted({(r['scheme'], r['N']) for r in rows})
    for scheme, n in keys:
        rs = [r for r in rows if (r['scheme'], r['N']) == (scheme, n)]
        same = [r for r in rs if same_optimum(r)]
        over = [r for r in same if over_iterations(r)]
        print(f"| {scheme} | {n} | {sum(r['ours']['status'] == 'converged' for r in rs)} / "
              f"{sum(r['ipopt']['status'] == 'Solve_Succeeded' for r in rs)} | "
              f"{sum(r['ours']['it'] for r in rs)} / {sum(r['ipopt']['it'] for r in rs)} | "
              f"{sum(r['ours']['t'] for r in rs):.1f} / {sum(r['ipopt']['t'] for r in rs):.1f} | "
              f"{len(same)} | {len(over)} |")
    same = [r for r in rows if same_optimum(r)]
    other = [r for r in rows if not same_optimum(r)]
    print(f"\n{len(rows)} problems: ours converged on "
          f"{sum(r['ours']['status'] == 'converged' for r in rows)}, IPOPT on "
          f"{sum(r['ipopt']['status'] == 'Solve_Succeeded' for r in rows)}; "
          f"ours {sum(r['ours']['it'] for r in rows)} iterations in "
          f"{sum(r['ours']['t'] for r in rows):.1f} s, IPOPT {sum(r['ipopt']['it'] for r in rows)} in "
          f"{sum(r['ipopt']['t'] for r in rows):.1f} s")
    if same:
        its = statistics.median(r['ours']['it'] / max(r['ipopt']['it'], 1) for r in same)
        ts = statistics.median(r['time_ratio'] for r in same)
        print(f"same optimum on {len(same)}: median iteration ratio {its:.2f}, median time ratio {ts:.2f}")
    print(f"other optima on {len(other)}: ours lower J on {sum(r['dJ'] < 0 for r in other)}, "
          f"higher on {sum(r['dJ'] > 0 for r in other)}")
    for r in filter(over_iterations, same):
        print(f"over 1.5x IPOPT's iterations: {r['problem']} {r['scheme']} N = {r['N']}: "
              f"{r['ours']['it']} against {r['ipopt']['it']}")


def three_problems(qp_solver, rounds):
    """B1 and B2 (HS, N = 100) and the kick design (HS, N = 50), each in
    turns with the peer, ours on `qp_solver`."""
    rows = []
    for name, f in (('B1', 'bench_b1.json'), ('B2', 'bench_b2.json')):
        with with_qp_solver(os.path.join(ROOT, 'problems', f), qp_solver) as p:
            rows.append(in_turns(name, 'hs', 100, lambda: ours_repeated(p, 100, 'hs'),
                                 lambda: ipopt_bench(name, 'hs', 100), rounds))
    with with_qp_solver(KICK, qp_solver) as p:
        rows.append(in_turns('kick_freestyle_design', 'hs', 50, lambda: ours(p, 50, 'hs'),
                             lambda: ipopt_kick(KICK, 50, 'hs'), rounds))
    return rows


def grid_rows(a, qp_solver, folder):
    """The kick grid's rows, ours on `qp_solver` (problem files in `folder`)."""
    rows = []
    for scheme in a.schemes.split(','):
        for n in [int(v) for v in a.Ns.split(',')]:
            for freq in [float(v) for v in a.freqs.split(',')]:
                for thrust in [float(v) for v in a.thrusts.split(',')]:
                    with with_qp_solver(retuned(freq, thrust, folder), qp_solver) as p:
                        rows.append(row(f'kick {freq} Hz >= {thrust} N', scheme, n, ours(p, n, scheme),
                                        ipopt_kick(KICK, n, scheme, freq, thrust)))
    return rows


def main():
    ap = argparse.ArgumentParser(
        description="swimleg's SQP beside CasADi + IPOPT, in one run. Needs a release build of "
                    "optimize (cargo build --release --bin optimize), the folder with the "
                    "CasADi + IPOPT peer scripts (ipopt_solve.py for B1/B2, kick_ocp.py for "
                    "the kick design, with the modules beside them) and the Python packages "
                    "casadi, numpy and scipy. A missing folder, script, package or binary: "
                    "one line on stderr, exit code 2.")
    ap.add_argument('--peers', metavar='DIR', default=os.environ.get(PEERS_ENV),
                    help=f'the folder with the CasADi + IPOPT peer scripts (ipopt_solve.py, '
                         f'kick_ocp.py, collocate.py, modelp.py, modelw_ca.py); required '
                         f'unless {PEERS_ENV} is set (not needed with --summary)')
    ap.add_argument('--grid', action='store_true', help='the kick design grid instead of the three problems')
    ap.add_argument('--Ns', default='25,50,100')
    ap.add_argument('--schemes', default='hs,trap')
    ap.add_argument('--freqs', default='1.0,1.4,1.8,2.2', help="the grid's kick rates (Hz)")
    ap.add_argument('--thrusts', default='1.5,3.0,5.0', help="the grid's minimum mean thrusts (N)")
    ap.add_argument('--rounds', type=int, default=3,
                    help='turns of ours then the peer for the three problems (medians)')
    ap.add_argument('--qp-solver', choices=('clarabel', 'structured', 'both'), default='clarabel',
                    help="our QP solver (solver.qp_solver): clarabel (default), structured, "
                         "or both (each row twice, Clarabel then the structured QP)")
    ap.add_argument('--json', help='write the rows here')
    ap.add_argument('--tool', default=TOOL, help='our binary (default target/release/optimize)')
    ap.add_argument('--summary', metavar='JSON',
                    help="only summarise a grid's rows written earlier by --grid --json")
    a = ap.parse_args()
    if a.summary:
        grid_summary(json.load(open(a.summary)))
        return
    set_tool(a.tool)
    from_env = a.peers is not None and a.peers == os.environ.get(PEERS_ENV) and '--peers' not in sys.argv
    set_peers(a.peers, a.grid, f"{PEERS_ENV}={a.peers}" if from_env else f"--peers {a.peers}")
    print(f"load average at start: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cpus)", flush=True)
    rows = []
    solvers = ('clarabel', 'structured') if a.qp_solver == 'both' else (a.qp_solver,)
    if not a.grid:
        for qs in solvers:
            rows += three_problems(qs, a.rounds)
    else:
        with tempfile.TemporaryDirectory(prefix='kick_grid_') as d:
            for qs in solvers:
                rows += grid_rows(a, qs, d)
    print(f"load average at end: {os.getloadavg()[0]:.2f}", flush=True)
    if a.grid:
        grid_summary(rows)
    if a.json:
        json.dump(rows, open(a.json, 'w'), indent=1)


if __name__ == '__main__':
    main()
