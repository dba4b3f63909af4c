"""``forceobs campaign SPEC``: Monte-Carlo sweeps over robots x trajectories x seeds on Dask."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from forceobs.errors import InvalidParameter


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "campaign", help="Monte-Carlo model errors over robots x trajectories x seeds (Dask)",
        description="Draw all model parameters at once for many runs (spec in TOML or JSON, see "
                    "docs/sweep.md) and report the spread of the force-estimate error. Runs on "
                    "a local Dask cluster unless --scheduler gives one.")
    p.add_argument("spec", type=Path, help="campaign spec (.toml or .json)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="address of a running Dask scheduler (default: a LocalCluster)")
    p.add_argument("--workers", type=int, default=2, help="workers of the local cluster (2)")
    p.add_argument("--in-process", action="store_true", help="run here, without Dask")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default results/campaign-<time>/)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from forceobs.sensitivity.campaign import CampaignSpec, aggregate, run_campaign, write_campaign

    if args.workers < 1:
        raise InvalidParameter("--workers", args.workers, "must be >= 1")
    if args.scheduler and args.in_process:
        raise InvalidParameter("--scheduler", args.scheduler, "cannot be combined with "
                               "--in-process")
    spec = CampaignSpec.load(args.spec)
    from forceobs.io.files import check_output_folder

    stamp = time.strftime("%Y%m%d-%H%M%S")
    out = check_output_folder(args.out or Path("results") / f"campaign-{stamp}",
                              command="campaign", expect=["campaign.csv", "campaign.json"],
                              inputs=[("SPEC", args.spec)])
    t0 = time.perf_counter()
    results = run_campaign(spec, scheduler=args.scheduler, workers=args.workers,
                           in_process=args.in_process,
                           progress=not args.quiet and sys.stderr.isatty())
    write_campaign(spec, results, out)
    where = "in-process" if args.in_process else (args.scheduler or "local Dask cluster")
    print(f"campaign: {len(results)} tasks x {spec.draws} draws of "
          f"{', '.join(spec.parameters)} (+-{spec.spread:g}, {spec.distribution}) on {where}, "
          f"{time.perf_counter() - t0:.1f} s")
    print("robot      trajectory axis  MAPE mean  median    p95   usable  MAE mean [N]")
    for r in aggregate(spec, results):
        print(f"{r['robot']:<10} {r['trajectory']:<10} {r['axis']:>4} {r['mape_mean']:>9.3g} "
              f"{r['mape_median']:>7.3g} {r['mape_p95']:>7.3g} {100 * r['usable_fraction']:>6.0f}%"
              f" {r['mae_mean']:>10.3g}")
    print(f"report: {out / 'campaign.json'}", file=sys.stdout)
    return 0
