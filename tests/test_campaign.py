"""Campaigns: spec files, Monte-Carlo draws against a brute-force observer, Dask == in-process."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest

from forceobs.cli import main
from forceobs.errors import ForceobsError
from forceobs.sensitivity.campaign import CampaignSpec, run_campaign, run_task, task_rng


@pytest.fixture(scope="module")
def spec(tmp_path_factory) -> CampaignSpec:
    cache = tmp_path_factory.mktemp("campaign-cache")
    return CampaignSpec(robots=["ulna7"], trajectories=["wipe1"], seeds=[0, 1], draws=4,
                        parameters=["coulomb", "viscous", "mass", "payload"], spread=5.0,
                        sim={"dt": 1e-3}, cache=str(cache))


@pytest.fixture(scope="module")
def in_process(spec) -> list[dict]:
    return run_campaign(spec, in_process=True)


def test_spec_files(tmp_path) -> None:
    toml = tmp_path / "c.toml"
    toml.write_text('robots = ["ulna7"]\nseeds = [3, 4]\ndraws = 7\n[sim]\ndt = 1e-3\n')
    s = CampaignSpec.load(toml)
    assert s.seeds == [3, 4] and s.draws == 7 and s.sim == {"dt": 1e-3}
    assert len(s.tasks()) == 2 * 2                           # 2 trajectories x 2 seeds
    js = tmp_path / "c.json"
    js.write_text(json.dumps({"robots": ["ulna7"], "draws": 2, "distribution": "normal"}))
    assert CampaignSpec.load(js).distribution == "normal"
    js.write_text(json.dumps({"robotz": ["ulna7"]}))
    with pytest.raises(ForceobsError, match="robotz"):
        CampaignSpec.load(js)
    with pytest.raises(ForceobsError, match="distribution"):
        CampaignSpec(distribution="cauchy")
    with pytest.raises(ForceobsError, match="sim"):
        CampaignSpec(sim={"dtt": 1.0})
    # wrong types: a clear error naming the file and value, not a TypeError from deep inside
    for text, word in (({"robots": 3}, "robots"), ({"seeds": ["a"]}, "seeds"),
                       ({"spread": "ten"}, "bad value")):
        js.write_text(json.dumps(text))
        with pytest.raises(ForceobsError, match=word):
            CampaignSpec.load(js)


def test_draw_equals_brute_force_observer(spec, in_process) -> None:
    """Re-run the observer with every parameter of one draw perturbed at once."""
    from forceobs.io.log import load_log
    from forceobs.model.robot import load_robot
    from forceobs.observers import estimate_residual, estimate_wrench
    from forceobs.sensitivity import metrics, perturb

    robot = load_robot("ulna7")
    res = in_process[1]
    c = {k: np.asarray(v) for k, v in res["coeffs"].items()}
    d = 2
    changes = [(p, c["mass"][d, k] / 100) for k, p in enumerate(perturb.link_parts(robot))]
    changes.append((perturb.payload_part(robot), c["payload"][d, 0] / 100))
    model = perturb.with_inertia_changes(robot, changes)
    fr = robot.friction.scaled(fc=1 + c["coulomb"][d] / 100, fv=1 + c["viscous"][d] / 100)
    log = load_log(next(Path(spec.cache).glob("sim-wipe1-*.npz")), robot)
    r = estimate_residual(model, log, friction=fr)
    f = estimate_wrench(model, log.q, r).values
    np.testing.assert_allclose(res["force_mae"][d], metrics.mae(f - log.wrench[:, :3]),
                               rtol=1e-9)


def test_draws_follow_the_seed(spec, in_process) -> None:
    a, b = in_process
    assert a["seed"] == 0 and b["seed"] == 1
    assert not np.allclose(a["coeffs"]["coulomb"], b["coeffs"]["coulomb"])
    again = run_task(spec.tasks()[0])
    assert again == a
    u = np.asarray(a["coeffs"]["coulomb"])
    assert np.all(np.abs(u) <= spec.spread)
    np.testing.assert_array_equal(u, task_rng(0, "ulna7", "wipe1").uniform(-5, 5, (4, 7)))


@pytest.mark.slow
def test_local_cluster_gives_the_in_process_results(spec, in_process) -> None:
    on_dask = run_campaign(spec, workers=2)
    assert on_dask == in_process


def test_cli_campaign(spec, tmp_path, capsys) -> None:
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(asdict(spec)))
    out = tmp_path / "out"
    assert main(["campaign", str(path), "--in-process", "--quiet", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "MAPE mean" in text and "report:" in text
    summ = json.loads((out / "campaign.json").read_text())
    assert {r["axis"] for r in summ["statistics"]} == {"x", "y", "z"}
    lines = (out / "campaign.csv").read_text().splitlines()
    assert len(lines) == 1 + 2 * 4


@pytest.mark.parametrize("argv,word", [
    (["missing.toml"], "missing.toml"),
    (["SPEC", "--workers", "0"], "--workers"),
    (["SPEC", "--in-process", "--scheduler", "tcp://127.0.0.1:1"], "--scheduler"),
])
def test_cli_campaign_errors(argv, word, spec, tmp_path, capsys) -> None:
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(asdict(spec)))
    argv = [str(path) if a == "SPEC" else a for a in argv]
    assert main(["campaign", *argv, "--quiet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and word in err


@pytest.mark.slow
def test_existing_scheduler_address(spec, in_process) -> None:
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        assert run_campaign(spec, scheduler=cluster.scheduler_address) == in_process


def test_a_diverged_observer_writes_no_report(tmp_path) -> None:  # noqa: ANN001
    """Forward Euler at K h = 10: NaN metrics are an error, not a campaign.csv of NaNs."""
    from forceobs.sensitivity.campaign import write_campaign

    spec = CampaignSpec(robots=["ulna7"], trajectories=["wipe1"], seeds=[0], draws=1,
                        parameters=["coulomb"], cache=str(tmp_path / "c"))
    bad = [{"robot": "ulna7", "trajectory": "wipe1", "seed": 0,
            "force_mae": np.full((1, 3), np.nan), "force_rmse": np.full((1, 3), np.nan),
            "force_mape": np.full((1, 3), np.nan)}]
    with pytest.raises(ForceobsError, match="diverged"):
        write_campaign(spec, bad, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_an_edited_description_is_simulated_again(tmp_path) -> None:
    """The campaign cache follows the robot's contents, not its path (issue 22): after editing
    ``[armature]`` in place, the rerun equals a run on a fresh cache."""
    import shutil

    from forceobs.model.robot import load_robot

    src = Path(load_robot("ulna7").description.path).parent
    for name in ("ulna7.toml", "ulna7.urdf"):
        shutil.copy(src / name, tmp_path / name)
    desc = tmp_path / "ulna7.toml"

    def campaign(cache: str) -> list[dict]:
        spec = CampaignSpec(robots=[str(desc)], trajectories=["wipe1"], seeds=[0], draws=3,
                            parameters=["payload"], spread=5.0, sim={"dt": 1e-3},
                            cache=str(tmp_path / cache))
        return run_campaign(spec, in_process=True)

    campaign("shared")
    text = desc.read_text()
    assert "joint2 = 0.4\n" in text
    desc.write_text(text.replace("joint2 = 0.4\n", "joint2 = 1.6\n"))   # 4x the rotor inertia
    again, fresh = campaign("shared"), campaign("fresh")
    # the observer's model is the simulated one: a few per cent MAPE (a stale truth: > 100 %)
    assert np.nanmax(fresh[0]["force_mape"]) < 20.0
    for key in ("force_mae", "force_mape"):
        np.testing.assert_allclose(again[0][key], fresh[0][key], rtol=1e-9)
    assert len(list((tmp_path / "shared").glob("sim-*.npz"))) == 2
