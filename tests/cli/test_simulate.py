"""ctcgen simulate (ctcgen.cli.simulate): the output files checked before the simulation,
one warning per problem, and the --law a,b,c comparison."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ctcgen.cli import main
from ctcgen.commands.simulate import simulate_laws

from helpers import ROOT, numbers_only_cflags, require


@pytest.fixture(autouse=True)
def _numbers_only(monkeypatch: pytest.MonkeyPatch) -> None:
    """The builds made here (the pendulums and their plants) compile at -O0
    (numbers_only_cflags: the same IEEE results as the default flags): these tests check
    the command's output, not speed."""
    monkeypatch.setenv("CTCGEN_CFLAGS", numbers_only_cflags("pendulum", "pendulum_plant"))


def _uncertain_pendulum(tmp_path: Path) -> Path:
    """The note's pendulum with its rod's mass uncertain by 20 %."""
    path = tmp_path / "pendulum_uncertain.yaml"
    path.write_text((ROOT / "examples" / "pendulum.yaml").read_text()
                    + "uncertainty:\n  links: {rod: {mass: 0.2}}\n")
    return path


@pytest.mark.parametrize("option, path, why", [
    ("--plot", "figure.xyz", "--plot has extension '.xyz'; use one of "),
    ("--plot", "figure", "--plot has no extension; use one of "),
    ("--plot", "afile/figure.png", "is a file, not a folder"),
    ("--plot", ".", "--plot is a folder; give a file name"),
    ("--plot", "/proc/ctcgen-figure.png", "cannot write this file (--plot): /proc: "),
    ("--csv", "afile/samples.csv", "is a file, not a folder"),
    ("--csv", ".", "--csv is a folder; give a file name"),
])
def test_plot_and_csv_paths_are_checked_before_the_simulation(
        option: str, path: str, why: str, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    require("matplotlib")
    if path.startswith("/proc/") and not Path("/proc/self").is_dir():
        pytest.skip("no /proc")
    (tmp_path / "afile").write_text("")
    target = str(tmp_path / path)  # an absolute path stays itself
    out = tmp_path / "build"
    assert main(["simulate", "examples/pendulum.yaml", "-o", str(out), "-q",
                 option, target]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"ctcgen: error: {Path(target)}: ") and why in err, err
    assert not out.exists()  # refused before building, let alone simulating
    if option == "--plot" and path.endswith(".xyz"):
        assert ".png" in err and ".pdf" in err and ".svg" in err


def test_warnings_are_printed_once(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    """simulate loads the description and build loads it again: one InertiaWarning."""
    text = (ROOT / "examples" / "pendulum.yaml").read_text()
    assert "izz: 0.0" in text
    robot = tmp_path / "odd.yaml"
    robot.write_text(text.replace("izz: 0.0", "izz: 0.5"))  # ixx + iyy < izz
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", str(robot), "-o", str(tmp_path / "k"), "-q"]) == 0
    err = capsys.readouterr().err
    warnings = [line for line in err.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1, err
    assert "triangle" in warnings[0]


def test_cli_compares_laws_side_by_side(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                        ) -> None:
    """--law computed_torque,robust: each law's summary, the comparison with the robust
    law's predicted bound, one figure with both laws' curves, and the JSON of both."""
    require("matplotlib")
    path = _uncertain_pendulum(tmp_path)
    scenario = tmp_path / "s.yaml"
    scenario.write_text("horizon: 3.0\ndt: 0.0005\ncontrol_rate: continuous\n"
                        "reference: [{sinusoid: {amplitude: 0.5, frequency: 0.5}}]\n"
                        "plant: {links: {rod: {mass_scale: 1.2}}}\n")
    png, summary = tmp_path / "cmp.png", tmp_path / "cmp.json"
    argv = ["simulate", str(path), "-o", str(tmp_path / "k"), "-s", str(scenario), "-q",
            "--law", "computed_torque,robust", "--plot", str(png), "--json", str(summary)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "== law computed_torque" in out and "== law robust" in out
    assert "compared: computed_torque, robust" in out
    assert "robust's predicted ultimate bound" in out
    assert png.stat().st_size > 10_000
    data = json.loads(summary.read_text())
    assert [d["run"]["law"] for d in data["laws"]] == ["computed_torque", "robust"]
    assert data["laws"][1]["robust"]["ultimate_bound"] > 0
    assert "robust" not in data["laws"][0]
    from ctcgen.commands.simulation.figures import figure

    results = simulate_laws(tmp_path / "k", scenario, ["computed_torque", "robust"],
                            description=path)
    fig = figure(results)
    gids = {line.get_gid() for ax in fig.axes for line in ax.get_lines()}
    assert {"q:computed_torque", "q:robust", "effort:robust", "error:robust"} <= gids
    # one run per law only: --csv refused with several
    assert main([*argv[:-4], "--csv", str(tmp_path / "x.csv")]) == 2
    assert "--csv writes one run" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:  # argparse's usage error
        main(["simulate", str(path), "--law", "robust,nope"])
    assert exc.value.code == 2
    assert "unknown control law 'nope'" in capsys.readouterr().err


def test_simulate_compares_the_laws(tmp_path: Path, capsys) -> None:
    """ctcgen simulate --law computed_torque,pd_gravity,feedforward on the note's pendulum:
    one summary per law and the table; on one joint (M constant) pd_gravity's error loop is
    the plain law's, so its step settles in the same time; feedforward's differs (gravity
    compensated at the reference)."""
    out = tmp_path / "summary.json"
    rc = main(["simulate", "examples/pendulum.yaml", "-s", "examples/pendulum_scenario.yaml",
               "-o", str(tmp_path / "pendulum"), "--law",
               "computed_torque,pd_gravity,feedforward", "--json", str(out), "-q"])
    assert rc == 0
    assert "compared: computed_torque, pd_gravity, feedforward" in capsys.readouterr().out
    runs = {r["run"]["law"]: r["joints"][0]["steps"] for r in json.loads(out.read_text())["laws"]}
    ct, pd, ff = (np.array([s["settling_time"] for s in runs[k]])
                  for k in ("computed_torque", "pd_gravity", "feedforward"))
    np.testing.assert_allclose(pd, ct, rtol=1e-6)
    assert ff[0] > 1.5 * ct[0] and ff[1] < ct[1]  # up: against gravity's gradient; down: with it
