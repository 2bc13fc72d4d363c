"""Screenshots of the dashboard for docs/, made headlessly with the Rerun viewer's own screenshot option.

Runs a shipped scenario, writes its recording, then for each tab saves the recording's blueprint with
that tab active and the time cursor at the end (``wmr_mj.outputs.recording.blueprint.dashboard``) and asks the
viewer for one frame: ``rerun REC.rrd TAB.rbl --window-size WxH --screenshot-to TAB.png``, under Xvfb
with Mesa's software Vulkan (llvmpipe), then halves the viewer's 2x frame with Pillow (which comes with
the ``[report]`` extra's matplotlib). Needs the Debian packages ``xvfb`` and ``mesa-vulkan-drivers``.

    python docs/make_screenshots.py [--scenario paper_curve_lookahead] [--out docs/screenshots]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from PIL import Image

from wmr_mj.outputs.recording.blueprint import TABS, dashboard
from wmr_mj.outputs.recording.writer import write_recording
from wmr_mj.run.experiment import run_scenario
from wmr_mj.compose.build import reference_weights
from wmr_mj.scenario.definition import load

WINDOW = "1600x900"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper_curve_lookahead")
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "screenshots")
    parser.add_argument("--tabs", nargs="+", default=["tracking", "learning", "observer"], choices=TABS)
    args = parser.parse_args(argv)
    scenario = load(args.scenario)
    outcome = run_scenario(scenario)
    results = list(outcome.results.values())
    rerun = Path(sys.executable).with_name("rerun")
    env = dict(os.environ, RERUN_ANALYTICS="false")
    args.out.mkdir(parents=True, exist_ok=True)
    weights = reference_weights(scenario)
    with tempfile.TemporaryDirectory() as scratch:
        recording = write_recording(Path(scratch) / f"{scenario.name}.rrd", results, params=scenario.robot.table1,
                                    terrain=scenario.terrain, reference_weights=weights)
        for tab in args.tabs:
            blueprint = Path(scratch) / f"{tab}.rbl"
            dashboard(results, scenario.terrain is not None, active_tab=tab, at_end=True,
                      reference_weights=weights).save("wmr-mj", blueprint)
            target = args.out / f"{scenario.name}_{tab.replace(' & ', '_')}.png"
            # A screen larger than the window keeps the (centred) pointer off it: no hover tooltips.
            subprocess.run(["xvfb-run", "-a", "-s", "-screen 0 5120x2880x24", str(rerun), "--renderer", "vulkan",
                            "--window-size", WINDOW, "--screenshot-to", str(target), str(recording), str(blueprint)],
                           check=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=300)
            with Image.open(target) as frame:
                half = frame.convert("RGB").resize((frame.width // 2, frame.height // 2), Image.LANCZOS)
            half.save(target, optimize=True)
            print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
