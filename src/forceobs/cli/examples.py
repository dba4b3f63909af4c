"""Examples shown at the end of each sub-command's ``--help``; every input is one the README's
tour makes or ships in ``examples/``."""

from __future__ import annotations

EXAMPLES: dict[str, str] = {
    "sweep": """\
  forceobs sweep                                              ulna7, wipe1 + wipe2, Coulomb +-10 %
  forceobs sweep --robot panda --trajectory wipe2 --parameter mass --levels -20:20:2
  forceobs sweep --parameter all --out results/s1             later: --out results/s1 --resume""",
    "campaign": """\
  forceobs campaign campaign.toml                             draws on a local Dask cluster
  forceobs campaign campaign.toml --scheduler tcp://127.0.0.1:8786""",
    "observe": """\
  forceobs observe run.npz --robot ulna7 --out est.npz
  forceobs observe examples/ur10e_vendor.csv --columns examples/ur10e_vendor_csv.toml \\
      --robot ur10e --gain auto --deadband auto --out est.csv
  forceobs observe examples/panda_bag --topic /joint_states --robot panda --out est.npz""",
    "check": """\
  forceobs check free.npz --robot ulna7 --friction friction.json
  forceobs check examples/ur10e_vendor.csv --columns examples/ur10e_vendor_csv.toml \\
      --robot ur10e""",
    "detect": """\
  forceobs detect examples/ur10e_vendor.csv --columns examples/ur10e_vendor_csv.toml \\
      --robot ur10e --out det.npz --plot det.png
  forceobs detect push.npz --robot panda --free free.npz --coulomb 20 --out det.npz""",
    "localize": """\
  forceobs localize examples/panda_bag --robot panda --out loc.npz
  forceobs view examples/panda_bag --robot panda --localize loc.npz --html loc.html""",
    "simulate": """\
  forceobs simulate --robot ulna7 --trajectory wipe1 --out run.npz
  forceobs simulate --robot panda --pushes random:5 --noise encoder --out push.npz
  forceobs simulate --robot ur10e --pushes pushes.json --hold --out push.npz""",
    "identify": """\
  forceobs identify free.npz --robot ulna7 --out friction.json
  forceobs identify free.npz --robot panda --model tanh --out friction.json
  forceobs identify free.npz --robot panda --with-inertia --out friction.json""",
    "excite": """\
  forceobs excite --robot ulna7 --out exc.npz --simulate free.npz
  forceobs excite --robot panda --period 20 --harmonics 6 --out exc.csv""",
    "view": """\
  forceobs view run.npz --estimate est.npz                   serves on 127.0.0.1 until Ctrl-C
  forceobs view run.npz --estimate est.npz --html run.html   a self-contained page
  forceobs view examples/panda_bag --robot panda --localize loc.npz --html loc.html""",
    "pair": """\
  forceobs pair demo --out results/pair
  forceobs pair table""",
    "flange": """\
  forceobs flange demo --out results/flange
  forceobs flange design""",
    "stewart": """\
  forceobs stewart demo --out results/stewart""",
    "live": """\
  forceobs live ros2:/joint_states --robot panda                 publishes under /forceobs
  forceobs live ros2:/joint_states --robot ur10e --detect --noise 0.3 --out live.npz
  forceobs live replay:examples/ur10e_vendor.csv --columns examples/ur10e_vendor_csv.toml \\
      --robot ur10e --speed 4 --out live.csv""",
}


def epilog(command: str) -> str | None:
    """The ``examples:`` block of a sub-command's help, or ``None``."""
    text = EXAMPLES.get(command)
    return None if text is None else "examples:\n" + text
