"""The shipped parameter files of ``config/``: the defaults, each experiment of the paper with its
world and its EG explorer, and the noise study's reading that holds Fig. 4 (``python3 -m
eg_ros.reproduction.config_files`` writes them; a test fails when one is stale)."""

from __future__ import annotations

import sys
from pathlib import Path

from eg_ros.params_files import params_file_text
from eg_ros.reproduction.experiments import paper_experiments
from eg_ros.reproduction.noise_study import FIG4_FIRST_ACTION
from eg_ros.settings import Value

CONFIG = Path(__file__).resolve().parents[2] / "config"


def shipped_files() -> dict[str, tuple[dict[str, Value], str]]:
    """The files of ``config/``: the defaults, each experiment of the paper with its world and its
    EG explorer, and the noise study's reading that holds Fig. 4; name -> (values, header)."""
    run = "python3 scripts/run_experiment.py --params-file config/{}.yaml"
    files = {
        "default": (
            {},
            "The defaults of every node: the main job of the README.\n" + run.format("default"),
        )
    }
    for experiment in paper_experiments():
        eg = [
            v for v in experiment.variants if v.settings.get("criterion") == "eg" and not v.extra
        ]
        variant = max(eg, key=lambda v: v.settings.get("horizon", 1))
        values = {"world": experiment.world, **variant.settings}
        header = (
            f"Paper experiment '{experiment.name}': {experiment.notes}.\nIts {variant.label}"
            " explorer; compare with --criterion ig (or pe, novelty, random).\n"
            + run.format(experiment.name)
        )
        files[experiment.name] = (values, header)
    label, settings = FIG4_FIRST_ACTION
    files["state_noise_first_action"] = (
        {"world": "state_noise_room", **settings},
        f"Fig. 4 under the noise study's reading '{label}':\n"
        "of each chosen sequence only the first action is executed, then the sequences are\n"
        "judged again. At 10 seeds x 50,000 steps in rooms of 7 and 9 it prefers the noiseless\n"
        "left half where the default does not, and visits every cell, but the report's stuck\n"
        "check flags it: 0.41 of the visits in one cell of that half over the whole run, 0.47\n"
        "in the last fifth (reports/noise/verdicts/REPORT.md).\n"
        + run.format("state_noise_first_action"),
    )
    return files


def write_shipped_files(folder: Path = CONFIG) -> list[Path]:
    folder.mkdir(exist_ok=True)
    written = []
    for name, (values, header) in shipped_files().items():
        path = folder / f"{name}.yaml"
        path.write_text(params_file_text(values, header))
        written.append(path)
    return written


if __name__ == "__main__":
    for written_path in write_shipped_files(Path(sys.argv[1]) if len(sys.argv) > 1 else CONFIG):
        print(written_path)
