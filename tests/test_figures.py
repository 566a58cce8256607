"""Figures that answer the question at a glance: the locomotion figure's yaw and yaw-rate
panels against their commands and its title, legends beside (not over) the data, plan
figures with every drawn element in the legend and one flight per jump, and the figure
formats of ``--plot``."""

import argparse

import numpy as np
import pytest
from matplotlib.colors import to_rgb

from panther_drake.cli import main
from panther_drake.cli.common import CliError, plot_path
from panther_drake.outputs import figure_format, save_figure
from panther_drake.sim.run import locomotion_title
from panther_drake.sim.scenario import SCENARIOS, LocomotionScenario
from panther_drake.systems.push import PushConfig

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture
def captured(monkeypatch):
    """The figures the plotting modules would write (not written, not closed)."""
    figures = []

    def capture(fig, path, dpi=120):
        figures.append(fig)
        return path

    import panther_drake.studies.trot as trot
    import panther_drake.viz.locomotion_plots as loc
    import panther_drake.viz.planning_plots as plan

    for module in (loc, plan, trot):
        monkeypatch.setattr(module, "save_figure", capture)
    yield figures
    import matplotlib.pyplot as plt

    for fig in figures:
        plt.close(fig)


def assert_legends_clear_of_data(fig) -> int:
    """No legend box overlaps any axes' box; returns the number of legends."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    boxes = [ax.get_window_extent(renderer) for ax in fig.axes]
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    for legend in legends:
        box = legend.get_window_extent(renderer)
        for ax_box in boxes:
            assert not box.overlaps(ax_box), "a legend sits over a panel"
    return len(legends)


def turning_logs(n: int = 400, dt: float = 0.005, rate: float = 0.4) -> dict:
    """A level body turning at ``rate`` (rad/s) from t = 0.5 s, as commanded."""
    t = np.arange(n) * dt
    yaw = rate * np.clip(t - 0.5, 0.0, None)
    body = np.zeros((n, 18))
    body[:, 2] = 0.2
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros((n, 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
    body[:, 6:15] = R.transpose(0, 2, 1).reshape(n, 9)  # vec(R), column-major
    body[:, 17] = np.where(t >= 0.5, rate, 0.0)
    command = np.zeros((n, 7))
    command[:, 2] = np.where(t >= 0.5, rate, 0.0)
    command[:, 3] = 0.2
    sched = np.ones((n, 4))
    return {"t": t, "true_body": body, "estimate": body.copy(), "command": command,
            "forces": np.zeros((n, 12)), "schedule": sched, "in_contact": sched > 0.5}


def panel(fig, label: str):
    matches = [ax for ax in fig.axes if ax.get_ylabel().replace("\n", " ").startswith(label)]
    assert len(matches) == 1, [ax.get_ylabel() for ax in fig.axes]
    return matches[0]


def line(ax, label: str) -> np.ndarray:
    found = [ln for ln in ax.get_lines() if ln.get_label() == label]
    assert len(found) == 1, [ln.get_label() for ln in ax.get_lines()]
    return np.asarray(found[0].get_ydata(), dtype=float)


def test_locomotion_figure_has_yaw_and_yaw_rate_against_their_commands(captured):
    from panther_drake.viz.locomotion_plots import plot_locomotion

    logs = turning_logs()
    plot_locomotion(logs, "turn.png", title="a turn")
    fig = captured[-1]
    t = logs["t"]
    yaw = panel(fig, "yaw (rad)")
    expected = 0.4 * np.clip(t - 0.5, 0.0, None)
    # The commanded yaw is the commanded rate integrated (trapezoids: exact for this ramp
    # to within one sample's half-step at the corner).
    np.testing.assert_allclose(line(yaw, "yaw commanded"), expected, atol=0.4 * 0.005)
    np.testing.assert_allclose(line(yaw, "yaw true"), expected, atol=1e-12)
    rate = panel(fig, "yaw rate")
    np.testing.assert_allclose(line(rate, "yaw rate commanded"), logs["command"][:, 2])
    np.testing.assert_allclose(line(rate, "yaw rate true"), logs["true_body"][:, 17])
    assert fig._suptitle.get_text() == "a turn"
    assert assert_legends_clear_of_data(fig) >= 7


def test_balance_figure_legends_beside_the_data(captured):
    from panther_drake.viz.locomotion_plots import plot_locomotion

    logs = turning_logs()
    n = len(logs["t"])
    logs["platform"] = np.c_[0.2 * np.sin(logs["t"]), 0.1 * np.cos(logs["t"]), np.zeros((n, 2))]
    logs["platform_angular_velocity"] = np.zeros((n, 3))
    plot_locomotion(logs, "balance.png")  # the balance scenario's figure (Fig. 3.10)
    assert assert_legends_clear_of_data(captured[-1]) == 6


def test_locomotion_title_names_what_sets_the_run_apart():
    walk = locomotion_title("trot-walk", SCENARIOS["trot-walk"]())
    turn = locomotion_title("trot-walk-turn", SCENARIOS["trot-walk-turn"]())
    assert walk != turn
    assert "v = (0.5, 0) m/s, yaw rate 0 rad/s" in walk and "yaw rate 0.5 rad/s" in turn
    assert "mass error +0 %" in walk and "no pushes" in walk
    pushed = LocomotionScenario(mass_error=0.2, pushes=[PushConfig(start_time=2.0,
                                                                   force=[0.0, 27.0, 0.0])])
    title = locomotion_title("custom", pushed)
    assert "mass error +20 %" in title
    assert "pushes: 27 N [0, 27, 0] at 2 s for 0.1 s" in title
    assert "command: teleop" in locomotion_title("trot-walk", pushed, teleop=True)


def drawn_colors(ax) -> set[tuple]:
    """The RGB colors of everything drawn on ``ax`` with data (lines, filled patches)."""
    out = set()
    for ln in ax.get_lines():
        if len(ln.get_xdata()):
            out.add(tuple(np.round(to_rgb(ln.get_color()), 3)))
    for patch in ax.patches:
        out.add(tuple(np.round(patch.get_facecolor()[:3], 3)))
    return out


def legend_colors(ax) -> set[tuple]:
    out = set()
    for handle in ax.get_legend().legend_handles:
        if hasattr(handle, "get_color") and not hasattr(handle, "get_facecolor"):
            out.add(tuple(np.round(to_rgb(handle.get_color()), 3)))
        else:
            out.add(tuple(np.round(handle.get_facecolor()[:3], 3)))
    return out


def test_hybrid_plot_one_flight_per_jump_and_every_element_in_the_legend(captured):
    from panther_drake.planning.hybrid.planner import plan_hybrid
    from panther_drake.planning.terrains import hybrid_terrain
    from panther_drake.viz.planning_plots import FLIGHT_GID, plot_hybrid_result

    terrain = hybrid_terrain("stairs_lrl")
    result = plan_hybrid(terrain, seed=3)
    assert result.success and result.plan is not None
    jumps = len(result.plan.stances) - 1
    assert jumps >= 3
    ax = plot_hybrid_result(result, terrain, "plan.png")
    flights = [ln for ln in ax.get_lines() if ln.get_gid() == FLIGHT_GID]
    assert len(flights) == jumps
    numbers = sorted(int(t.get_text()) for t in ax.texts if t.get_text().isdigit())
    assert numbers == list(range(1, jumps + 1))
    missing = drawn_colors(ax) - legend_colors(ax)
    assert not missing, f"drawn but not in the legend: {missing}"
    assert assert_legends_clear_of_data(ax.figure) == 1


class _TrotLog:
    """What ``studies.trot.plot`` reads of an SrbLog."""

    def __init__(self, n: int = 200) -> None:
        self.t = np.linspace(0.0, 1.0, n)
        self.x = np.zeros((n, 18))
        self.x[:, 3] = 0.5 * self.t
        self.v_d = np.zeros((n, 3))
        self.v_d[:, 0] = 0.5 * self.t
        self.u = np.tile([0.0, 0.0, 27.0], (n, 4))

    def orientation_error(self):
        return np.zeros((len(self.t), 3))


def test_trot_study_legends_beside_the_data(captured):
    from panther_drake.studies import trot

    trot.plot(_TrotLog(), "trot.png")
    assert assert_legends_clear_of_data(captured[-1]) == 3


def test_figure_formats(tmp_path):
    import matplotlib.pyplot as plt

    for suffix, magic in ((".png", PNG_MAGIC), (".svg", b"<?xml"), (".pdf", b"%PDF")):
        fig, ax = plt.subplots()
        ax.plot([0, 1], [1, 0])
        path = save_figure(fig, tmp_path / f"f{suffix}")
        assert path.read_bytes().startswith(magic), suffix
    fig = plt.figure()
    with pytest.raises(ValueError, match=r"unknown figure format \.bmp"):
        save_figure(fig, tmp_path / "f.bmp")
    assert not (tmp_path / "f.bmp").exists()
    assert figure_format("A.PDF") == "pdf"
    with pytest.raises(ValueError, match="no suffix"):
        figure_format("figure")


def test_plot_path_of_the_command_line():
    def resolve(plot, fmt=None):
        return plot_path(argparse.Namespace(plot=plot, plot_format=fmt))

    assert resolve(None) is None
    assert resolve("a.svg") == "a.svg"
    assert resolve("a", "pdf") == "a.pdf" and resolve("a.v2", "svg") == "a.v2.svg"
    assert resolve("a.png", "png") == "a.png"
    for plot, fmt, message in (("a.bmp", None, r"unknown figure format \.bmp"),
                               ("a", None, "no suffix"),
                               ("a.png", "pdf", r"ends in \.png"),
                               (None, "svg", "needs --plot")):
        with pytest.raises(CliError, match=message):
            resolve(plot, fmt)


def test_unknown_plot_format_is_refused_before_the_run(tmp_path, capsys):
    assert main(["sim", "trot-walk", "--plot", str(tmp_path / "run.bmp")]) == 2
    assert "unknown figure format .bmp" in capsys.readouterr().err
    assert main(["study", "trot", "--plot", str(tmp_path / "t"), "--plot-format", "jpg"]) == 2
    assert "invalid choice: 'jpg'" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_micp_plan_plot_every_element_in_the_legend(captured):
    from panther_drake.planning.micp.cspace import CSpaceConfig
    from panther_drake.planning.micp.r1 import R1PlanConfig, plan_r1
    from panther_drake.planning.terrains import micp_terrain
    from panther_drake.viz.planning_plots import plot_micp_plan

    terrain = micp_terrain("step_up")
    cfg = R1PlanConfig(n_jumps=1, n_nodes=4, bezier_order=3, t_air_step=0.1,
                       objective="goal_l1", flight_samples=0,
                       cspace=CSpaceConfig(n_angle=3, n_radius=1))
    plan, _ = plan_r1(terrain, cfg, solver="bnb", time_limit=60, speed_replan=False)
    assert plan is not None
    plot_micp_plan(plan, terrain, cfg, "r1.png")
    fig = captured[-1]
    for ax in fig.axes:
        missing = drawn_colors(ax) - legend_colors(ax)
        assert not missing, f"drawn but not in the legend: {missing}"
    assert assert_legends_clear_of_data(fig) == 3
