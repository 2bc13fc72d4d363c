"""wmr_mj.outputs.report and ``wmr-mj report``: figures drawn from a recording alone, a page that
references only files beside it, robustness maps of a sweep folder, bad sources exit 2."""

import csv
import json
import os
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from wmr_mj.cli import main

# CI sets WMR_MJ_REQUIRE_EXTRAS=report (.ci/run): there a missing [report] extra fails instead of skipping.
if "report" in os.environ.get("WMR_MJ_REQUIRE_EXTRAS", "").split(","):
    import matplotlib  # noqa: F401
else:
    pytest.importorskip("matplotlib")

from matplotlib.image import imread  # noqa: E402

from controllers.basis import paper_basis  # noqa: E402
from wmr_mj.outputs.report import PAGE_NAME, RUN_FIGURES, load_run, run_figures  # noqa: E402


class Page(HTMLParser):
    """The tags and the attributes that name other files."""

    def __init__(self, text):
        super().__init__()
        self.tags, self.references = [], []
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        self.references += [value for name, value in attrs if name in ("src", "href", "data")]


def assert_self_contained(folder: Path) -> Page:
    page = Page((folder / PAGE_NAME).read_text())
    assert "script" not in page.tags and "link" not in page.tags
    for reference in page.references:
        assert re.fullmatch(r"[\w.-]+", reference), f"{reference}: not a file beside the page"
        assert (folder / reference).is_file(), f"{reference}: referenced but not written"
    return page


def assert_png_drawn(path: Path, min_size=(400, 700)) -> None:
    image = imread(path)
    assert image.shape[0] >= min_size[0] and image.shape[1] >= min_size[1], f"{path.name}: {image.shape}"
    rgb = image[:, :, :3].reshape(-1, 3)
    packed = np.round(rgb * 255).astype(np.int64) @ np.array([65536, 256, 1])
    # Not blank: many distinct colours (curves, text, shades), and a fair share of non-white pixels.
    assert len(np.unique(packed)) > 50, f"{path.name}: looks blank"
    assert np.mean(rgb.min(axis=1) < 0.9) > 0.01, f"{path.name}: almost all white"


@pytest.fixture(scope="module")
def lookahead_run(tmp_path_factory):
    """``wmr-mj run paper_curve_lookahead --report``: the recording, its summary and its report."""
    folder = tmp_path_factory.mktemp("lookahead")
    rrd = folder / "paper_curve_lookahead.rrd"
    assert main(["run", "paper_curve_lookahead", "--out", str(rrd), "--report"]) == 0
    return rrd


def test_run_report_writes_the_figures_and_a_self_contained_page(lookahead_run):
    folder = lookahead_run.with_name("paper_curve_lookahead_report")
    pngs = sorted(folder.glob("*.png"))
    assert len(pngs) >= 6
    assert {p.stem for p in pngs} == {figure.stem for figure in RUN_FIGURES}  # this run has every kind
    for png in pngs:
        assert_png_drawn(png)
    page = assert_self_contained(folder)
    assert sorted(page.references) == sorted(p.name for p in pngs)


def test_report_is_made_later_from_the_recording_alone(tmp_path):
    """Moved away from its summary and scenario, an .rrd still gives the figures and the run's numbers."""
    rrd = tmp_path / "short.rrd"
    assert main(["run", "paper_curve_lookahead", "--set", "duration=6.0", "--set", "expect.after=3.0",
                 "--out", str(rrd)]) == 0
    summary = json.loads(rrd.with_suffix(".json").read_text())
    alone = tmp_path / "moved" / "alone.rrd"
    alone.parent.mkdir()
    rrd.rename(alone)
    assert main(["report", str(alone)]) == 0
    out = tmp_path / "moved" / "alone_report"  # the default: NAME_report/ beside the recording
    assert len(list(out.glob("*.png"))) >= 6
    # The page's RMS over the last half equals the summary's rms_error (evaluated over t >= 3 s of 6 s).
    text = (out / PAGE_NAME).read_text()
    for plant, run in summary["runs"].items():
        assert f"<td>{plant}</td>" in text
        assert f"<td>{run['metrics']['rms_error'] * 1e3:.4g}</td>" in text


def test_the_slip_figure_shows_lift_and_tilt_of_the_plant_that_reports_them(lookahead_run):
    """MuJoCo reports wheel lift and chassis tilt (the dashboard plots them): the report draws them too,
    lift on its three named levels, and only for MuJoCo (the analytic plant is planar)."""
    run = load_run(lookahead_run)
    (figure,) = [figure for spec, figure in run_figures(run) if spec.stem == "slip_contact"]
    axes = {axis.get_ylabel().split("\n")[0]: axis for axis in figure.axes}
    assert list(axes) == ["longitudinal", "lateral", "normal force", "wheel contact", "wheel lift", "chassis tilt"]
    assert [label.get_text() for label in axes["wheel lift"].get_yticklabels()] == ["0 floor", "1 tipping", "2 hopping"]
    assert axes["chassis tilt"].get_ylabel().endswith("[rad]")
    for name in ("wheel lift", "chassis tilt"):
        labels = [line.get_label() for line in axes[name].get_lines() if not line.get_label().startswith("_")]
        assert labels and all(label.startswith("mujoco") for label in labels), (name, labels)


def test_a_figure_that_makes_its_own_panels_is_as_tall_as_the_panels_it_drew(lookahead_run, tmp_path):
    """slip_contact draws six panels with MuJoCo and two (slip) for a planar plant alone: each panel keeps
    one height, so the planar figure is the shorter one (sized for six, its two panels were 3x as tall)."""
    rrd = tmp_path / "planar.rrd"
    assert main(["run", "paper_curve_lookahead", "--set", "plants=[analytic]", "--set", "duration=2",
                 "--set", "expect={after: 1.0}", "--out", str(rrd)]) == 0
    heights = {}
    for name, path in (("planar", rrd), ("mujoco", lookahead_run)):
        (figure,) = [figure for spec, figure in run_figures(load_run(path)) if spec.stem == "slip_contact"]
        heights[name] = (len(figure.axes), figure.get_size_inches()[1])
    (planar_panels, planar_height), (mujoco_panels, mujoco_height) = heights["planar"], heights["mujoco"]
    assert (planar_panels, mujoco_panels) == (2, 6)
    assert planar_height < 0.5 * mujoco_height  # 0.45 rows each plus a margin: 1.1 of 2.9 figure heights


def test_every_axis_says_its_unit_and_every_plot_of_several_lines_has_a_legend(lookahead_run):
    """What a still image must show: a unit on each value axis (in [...]), and a legend (or, for the
    weights, a legend per plant column) wherever several lines share an axis; both plants named."""
    run = load_run(lookahead_run)
    drawn = {spec.stem: figure for spec, figure in run_figures(run)}
    assert set(drawn) == {figure.stem for figure in RUN_FIGURES}
    for stem, figure in drawn.items():
        legends = [text.get_text() for legend in figure.legends + [a.get_legend() for a in figure.axes if a.get_legend()]
                   for text in legend.get_texts()]
        for axis in figure.axes:
            if stem != "path":
                assert re.search(r"\[[^\]]+\]", axis.get_ylabel()), f"{stem}: y label {axis.get_ylabel()!r} has no unit"
            assert axis.get_xlabel() == "" or "[" in axis.get_xlabel(), f"{stem}: x label {axis.get_xlabel()!r}"
            lines = [line for line in axis.get_lines() if not line.get_label().startswith("_")]
            if len(lines) > 1 and stem != "weights":
                assert axis.get_legend() is not None, f"{stem}: {axis.get_ylabel()!r} has {len(lines)} lines, no legend"
        if stem != "weights":
            assert any("mujoco" in text for text in legends) and any("analytic" in text for text in legends), stem
    weights = drawn["weights"]
    titles = [axis.get_legend().get_title().get_text() for axis in weights.axes if axis.get_legend()]
    assert titles == ["mujoco: basis term (shade)", "analytic: basis term (shade)"]
    # frozen at W*: drawn as W - W* (all zero) and said in the title
    assert all("frozen" in axis.get_title() and "0% from W*" in axis.get_title() for axis in weights.axes)
    assert all(np.allclose(line.get_ydata()[:-1], 0.0) for axis in weights.axes for line in axis.get_lines()[:9])


def test_the_observer_range_is_the_window_and_the_spikes_are_marked(lookahead_run):
    run = load_run(lookahead_run)
    figure = dict((spec.stem, figure) for spec, figure in run_figures(run))["observer"]
    for k, axis in enumerate(figure.axes):
        low, high = axis.get_ylim()
        for plant in run.plants:
            times, values = run.series(f"/{plant}/signals/d_hat")
            window = values[times >= run.info[plant]["after"], k]
            assert low <= np.nanmin(window) and np.nanmax(window) <= high  # the steady state fills the range
            assert np.nanmax(np.abs(values[:, k])) > max(abs(low), abs(high))  # the start-up leaves it ...
        assert any("clipped" in text.get_text() for text in axis.texts)  # ... and is marked
        assert any(line.get_marker() in ("^", "v") for line in axis.get_lines())


def test_the_page_names_one_window_per_column_group(lookahead_run):
    text = (lookahead_run.with_name("paper_curve_lookahead_report") / PAGE_NAME).read_text()
    assert '<th colspan="3">evaluation window [after, end]</th><th>whole run</th>' in text
    summary = json.loads(lookahead_run.with_suffix(".json").read_text())
    for plant, run in summary["runs"].items():
        metrics = run["metrics"]
        # the page's window figures are the summary's (the max error is not the whole run's 300 mm start)
        assert f"<td>{metrics['rms_error'] * 1e3:.4g}</td><td>{metrics['max_error'] * 1e3:.4g}</td>" in text


def test_components_are_read_back_with_their_names(lookahead_run):
    run = load_run(lookahead_run)
    assert run.plants == ["mujoco", "analytic"]
    assert run.labels("mujoco", "signals/critic_weights") == [f"critic_weights {t}" for t in paper_basis().labels]
    assert run.info["analytic"]["controller"] == "reference"
    # The reference mode's weights are the LQR weights: the logged reference equals them.
    _, learned = run.series("/mujoco/signals/critic_weights")
    _, reference = run.series("/mujoco/learning/reference_weights")
    np.testing.assert_allclose(reference, learned[[0, 0]], rtol=1e-12)  # (the last row is after the last call: NaN)


@pytest.mark.parametrize("name, has_reference", [("paper_curve", False), ("baseline_curve", False),
                                                 ("paper_curve_learning", True)])
def test_reference_weights_exist_where_the_lqr_problem_does(name, has_reference):
    """None for Kanayama and for L = 0 (the paper preset: no LQR solution), one weight per term of
    the controller's value basis otherwise (10 for the learning preset's full basis)."""
    from wmr_mj.compose.build import controller, reference_weights
    from wmr_mj.scenario.definition import load

    scenario = load(name)
    weights = reference_weights(scenario)
    assert (weights is not None) == has_reference
    if has_reference:
        assert weights.shape == (controller(scenario, "analytic").basis.n_terms,) and np.all(np.isfinite(weights))


# ------------------------------------------------------------------ sweep folders

def write_csv(path: Path, rows: list[dict]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def fake_sweep(folder: Path) -> Path:
    """A small sweep folder in the format of the sweeps engineer (/work/brief/maps.md)."""
    frictions, controllers, plants = ["0.05", "0.1", "0.2", "0.5", "1.0"], ["reference", "kanayama"], ["mujoco", "analytic"]
    results, grid, status, threshold = [], [], [], []
    for plant in plants:
        for controller in controllers:
            for friction in frictions:
                error = 0.0006 / float(friction) * (2 if controller == "kanayama" else 1) * (1.3 if plant == "mujoco" else 1)
                results.append({"terrain.floor_friction": friction, "controller.type": controller, "seed": 0,
                                "plant": plant, "status": "completed" if error < 0.01 else "diverged", "cause": "",
                                "divergence_time": "", "rms_position_error": error})
                grid.append({"plant": plant, "terrain.floor_friction": friction, "controller.type": controller,
                             "count": 3, "value": error, "min": 0.9 * error, "max": 1.1 * error})
                done = 3 if error < 0.01 else 1
                status.append({"plant": plant, "terrain.floor_friction": friction, "controller.type": controller,
                               "count": 3, "value": done / 3, "min": "", "max": "", "completed": done,
                               "diverged": 3 - done, "error": 0})
            first = "0.1" if controller == "kanayama" else ""
            threshold.append({"plant": plant, "controller.type": controller, "count": 3,
                              "first_failure_median": first, "first_failure_min": first, "first_failure_max": first,
                              "never_failed": 0 if first else 3})
    write_csv(folder / "results.csv", results)
    maps = folder / "maps"
    grid_name = "grid__rms_position_error__terrain.floor_friction__controller.type.csv"
    status_name = "grid__status__terrain.floor_friction__controller.type.csv"
    write_csv(maps / grid_name, grid)
    write_csv(maps / status_name, status)
    write_csv(maps / "threshold__terrain.floor_friction.csv", threshold)
    index = {"sweep": "friction_robustness", "maps": [
        {"file": grid_name, "kind": "grid", "metric": "rms_position_error", "x": "terrain.floor_friction",
         "y": "controller.type", "group_by": ["plant"], "log_x": True},
        {"file": status_name, "kind": "grid", "metric": "status", "x": "terrain.floor_friction",
         "y": "controller.type", "group_by": ["plant"], "log_x": True},
        {"file": "threshold__terrain.floor_friction.csv", "kind": "threshold", "x": "terrain.floor_friction",
         "failure": "status != completed or rms_position_error > 0.005", "group_by": ["plant", "controller.type"]},
    ]}
    (maps / "index.json").write_text(json.dumps(index))
    return folder


def test_sweep_report_draws_every_map(tmp_path):
    folder = fake_sweep(tmp_path / "sweep")
    assert main(["report", str(folder)]) == 0
    out = folder / "report"
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs == ["grid__rms_position_error__terrain.floor_friction__controller.type.png",
                    "grid__status__terrain.floor_friction__controller.type.png", "threshold__terrain.floor_friction.png"]
    for png in pngs:
        assert_png_drawn(out / png, min_size=(400, 600))
    page = assert_self_contained(out)
    assert sorted(page.references) == pngs
    assert "friction_robustness" in (out / PAGE_NAME).read_text()


def test_a_map_with_a_missing_column_is_bad_input(tmp_path, capsys):
    folder = fake_sweep(tmp_path / "sweep")
    path = folder / "maps" / "threshold__terrain.floor_friction.csv"
    rows = list(csv.DictReader(open(path)))
    write_csv(path, [{k: v for k, v in row.items() if k != "never_failed"} for row in rows])
    assert main(["report", str(folder), "--out-dir", str(tmp_path / "out")]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "threshold__terrain.floor_friction.csv" in line and "never_failed" in line


def test_a_sweep_folder_with_a_map_missing_leaves_no_report_half_written(tmp_path, capsys):
    """The figures are drawn into a temporary folder renamed into place: a map missing after two
    were drawn leaves neither report/ nor the temporary folder; an earlier report/ stays as it was."""
    folder = fake_sweep(tmp_path / "sweep")
    (folder / "maps" / "threshold__terrain.floor_friction.csv").unlink()
    assert main(["report", str(folder)]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "threshold__terrain.floor_friction.csv" in line
    assert sorted(p.name for p in folder.iterdir()) == ["maps", "results.csv"]
    (folder / "report").mkdir()
    (folder / "report" / PAGE_NAME).write_text("the earlier page")
    assert main(["report", str(folder)]) == 2
    assert [p.name for p in (folder / "report").iterdir()] == [PAGE_NAME]
    assert (folder / "report" / PAGE_NAME).read_text() == "the earlier page"
    assert sorted(p.name for p in folder.iterdir()) == ["maps", "report", "results.csv"]


def test_a_fifo_given_as_the_recording_is_named_as_one(tmp_path, capsys):
    fifo = tmp_path / "x.rrd"
    os.mkfifo(fifo)
    assert main(["report", str(fifo), "--out-dir", str(tmp_path / "out")]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f"{fifo}: is a FIFO (expected a .rrd recording") and "no such file" not in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.rrd"]


@pytest.mark.parametrize("make, expected", [
    (lambda d: d / "absent.rrd", "no such file"),
    (lambda d: (d / "bad.rrd").write_bytes(b"not a recording") and d / "bad.rrd", "not a readable Rerun recording"),
    (lambda d: (d / "run.json").write_text("{}") and d / "run.json", "neither an .rrd recording nor a sweep folder"),
    (lambda d: d, "maps/index.json"),
])
def test_bad_sources_exit_2_with_one_line(tmp_path, capsys, make, expected):
    source = make(tmp_path)
    assert main(["report", str(source), "--out-dir", str(tmp_path / "out")]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert expected in line
    assert not (tmp_path / "out").exists()


def test_run_report_needs_the_recording(tmp_path, capsys):
    assert main(["run", "baseline_curve", "--no-rrd", "--report", "--summary", str(tmp_path / "s.json")]) == 2
    assert "--report" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
