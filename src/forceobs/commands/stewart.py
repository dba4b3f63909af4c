"""``forceobs stewart demo``: the Stewart-platform experiments of paper 003 (figs. 7-9)."""

from __future__ import annotations

import argparse
import sys


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``stewart`` command group."""
    p = sub.add_parser("stewart", help="pneumatic Stewart platform: force and contact point "
                                       "from leg position errors (paper 003)")
    s = p.add_subparsers(dest="stewart_command", metavar="ACTION", parser_class=type(p))
    d = s.add_parser("demo", help="simulate figs. 7-9 (normal push, three impulses) and print "
                                  "estimated force and contact point against the truth")
    d.add_argument("--out", default="results/stewart-demo", help="output folder (PNGs, JSON, npz)")
    d.add_argument("--radius", type=float, default=0.15, help="shell radius in m")
    d.add_argument("--force", type=float, default=20.0, help="peak force of each push in N")
    d.add_argument("--alpha-deg", type=float, default=120.0, help="contact azimuth in deg")
    d.add_argument("--beta-deg", type=float, default=42.0, help="contact elevation in deg")
    d.add_argument("--quantize", action="store_true",
                   help="quantise sensors like the paper's (12.2 um, 29.4 Pa)")
    d.add_argument("--impedance", choices=("rational", "eq17-fit", "eq17"), default="rational",
                   help="leg model: identified 2nd-order (eq. 7 shape, default), identified eq. 17,"
                        " or eq. 17 with the paper's K, T1 (no identification, fast)")
    d.add_argument("--no-plots", action="store_true", help="skip the PNGs")
    d.add_argument("--seed", type=int, default=0, help="seed of the identification force")
    d.set_defaults(func=_run_demo)


def _run_demo(args: argparse.Namespace) -> int:
    from ..observers.stewart.demo import format_summary, run_demo

    if not args.no_plots:
        from ..plotting import require_plots

        require_plots("--no-plots")
    summary = run_demo(args.out, radius=args.radius, force=args.force, alpha_deg=args.alpha_deg,
                       beta_deg=args.beta_deg, quantize=args.quantize,
                       impedance=args.impedance, seed=args.seed, plots=not args.no_plots,
                       progress=sys.stderr.isatty())
    print(format_summary(summary))
    from pathlib import Path

    pngs = sorted(p.name for p in Path(args.out).glob("fig*.png"))   # no fig7 under eq17
    print(f"wrote {args.out}/summary.json, runs.npz" + (f", {', '.join(pngs)}" if pngs else ""))
    return 0
