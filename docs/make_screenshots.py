"""Screenshots of the dashboard and the report's figures for docs/, made headlessly.

Each scenario is run as ``wmr-mj run`` runs it (``scenario_outputs``: the same recording, run info
and window metrics), then

- for every tab its dashboard has, the recording's blueprint is saved with that tab active and the
  time cursor at the end (``wmr_mj.outputs.recording.blueprint.dashboard``) and the viewer asked for
  one frame: ``rerun REC.rrd TAB.rbl --window-size WxH --screenshot-to TAB.png``, under Xvfb with
  Mesa's software Vulkan (llvmpipe); the viewer's 2x frame is halved with Pillow (which comes with
  the ``[report]`` extra's matplotlib). Written as ``OUT/<scenario>_<tab>.png``.
- its report (``wmr-mj report``) is drawn into ``OUT/report/<scenario>/``, and a sweep's smoke run
  (``wmr-mj sweep FILE --smoke``) into ``OUT/report/<sweep>/``.

Needs the Debian packages ``xvfb`` and ``mesa-vulkan-drivers`` for the dashboard (``--no-dashboard``
draws the reports alone)::

    python docs/make_screenshots.py [--scenarios paper_curve_lookahead paper_curve ice_patch]
                                    [--sweep sweeps/friction_robustness.yaml] [--out docs/screenshots]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from PIL import Image

from wmr_mj import cli
from wmr_mj.compose.build import reference_weights
from wmr_mj.outputs.recording.blueprint import dashboard, dashboard_tabs
from wmr_mj.outputs.report import run_report, sweep_report
from wmr_mj.outputs.summary import scenario_outputs
from wmr_mj.run.experiment import run_scenario
from wmr_mj.scenario.definition import load

WINDOW = "1600x900"
DOCS = Path(__file__).resolve().parent
SCENARIOS = ("paper_curve_lookahead", "paper_curve", "ice_patch")
SWEEP = DOCS.parent / "sweeps" / "friction_robustness.yaml"


def screenshot(recording: Path, blueprint: Path, target: Path) -> None:
    """One frame of the viewer on ``recording`` laid out by ``blueprint``, halved, into ``target``."""
    rerun = Path(sys.executable).with_name("rerun")
    env = dict(os.environ, RERUN_ANALYTICS="false")
    # A screen larger than the window keeps the (centred) pointer off it: no hover tooltips.
    subprocess.run(["xvfb-run", "-a", "-s", "-screen 0 5120x2880x24", str(rerun), "--renderer", "vulkan",
                    "--window-size", WINDOW, "--screenshot-to", str(target), str(recording), str(blueprint)],
                   check=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=600)
    with Image.open(target) as frame:
        half = frame.convert("RGB").resize((frame.width // 2, frame.height // 2), Image.LANCZOS)
    half.save(target, optimize=True)


def fresh_folder(folder: Path) -> Path:
    """``folder`` emptied of an earlier run's files (a figure a run no longer draws must not linger)."""
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    return folder


def scenario_pictures(name: str, out: Path, scratch: Path, with_dashboard: bool, tabs: list[str] | None) -> None:
    scenario = load(name)
    recording = scratch / f"{name}.rrd"
    with scenario_outputs(scenario, recording, scratch / f"{name}.json") as outputs:
        outcome = run_scenario(scenario, recording=outputs.recording)
        outputs.summarise(outcome)
    results = list(outcome.results.values())
    for path in run_report(recording, fresh_folder(out / "report" / name)):
        print(f"wrote {path}")
    if not with_dashboard:
        return
    weights = reference_weights(scenario)
    with_terrain = scenario.terrain is not None
    for tab in tabs or dashboard_tabs(results):
        blueprint = scratch / f"{name}_{tab}.rbl"
        dashboard(results, with_terrain, active_tab=tab, at_end=True, reference_weights=weights,
                  windows={plant: metrics.after for plant, metrics in outcome.metrics.items()}).save("wmr-mj", blueprint)
        target = out / f"{name}_{tab.replace(' & ', '_')}.png"
        screenshot(recording, blueprint, target)
        print(f"wrote {target}")


def sweep_pictures(sweep_file: Path, out: Path, scratch: Path) -> None:
    folder = scratch / sweep_file.stem
    status = cli.main(["sweep", str(sweep_file), "--smoke", "--workers", "1", "--out-dir", str(folder)])
    if status != 0:
        raise SystemExit(f"{sweep_file}: the smoke sweep ended with status {status}")
    for path in sweep_report(folder, fresh_folder(out / "report" / sweep_file.stem)):
        print(f"wrote {path}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    parser.add_argument("--tabs", nargs="+", help="only these dashboard tabs (default: every tab a run has)")
    parser.add_argument("--sweep", type=Path, default=SWEEP, help="sweep file whose smoke run's maps are drawn")
    parser.add_argument("--no-sweep", action="store_true", help="no sweep report")
    parser.add_argument("--no-dashboard", action="store_true", help="the reports only (no viewer, no Xvfb)")
    parser.add_argument("--out", type=Path, default=DOCS / "screenshots")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as scratch:
        for name in args.scenarios:
            scenario_pictures(name, args.out, Path(scratch), not args.no_dashboard, args.tabs)
        if not args.no_sweep:
            sweep_pictures(args.sweep, args.out, Path(scratch))
    return 0


if __name__ == "__main__":
    sys.exit(main())
