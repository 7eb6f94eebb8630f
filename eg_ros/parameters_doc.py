"""docs/PARAMETERS.md, generated from the settings catalog (``python3 -m eg_ros.parameters_doc``;
a test fails when it is stale)."""

from __future__ import annotations

from eg_ros.settings import NODE_SETTINGS, SETTINGS, nodes_of

#: Where the parameters' reference lives.
PARAMETERS_DOC = "docs/PARAMETERS.md"


def parameters_document() -> str:
    """docs/PARAMETERS.md: every node parameter (markdown_table) and how to change one."""
    return (
        "# Parameters\n\n"
        "Every node's parameters, generated from `eg_ros/settings.py` by `python3 -m"
        " eg_ros.parameters_doc`. Live ones take a change (`ros2 param set`) at the next\n"
        "decision or request; the others are read-only. `run_experiment.py` takes each as an"
        " option (`--world-options`, ...).\n\n" + markdown_table()
    )


def markdown_table() -> str:
    """The parameter table: every node parameter, its default, range, nodes and liveness."""
    rows = [
        "| parameter | default | allowed | nodes | live | meaning |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for setting in SETTINGS.values():
        nodes = nodes_of(setting.name)
        if not nodes:
            continue
        value = (
            repr(setting.default)
            if isinstance(setting.default, str)
            else (
                f"{setting.default:g}"
                if isinstance(setting.default, float)
                else str(setting.default).lower()
            )
        )
        unit = f" ({setting.unit})" if setting.unit else ""
        where = "all" if len(nodes) == len(NODE_SETTINGS) else ", ".join(nodes)
        rows.append(
            f"| `{setting.name}` | `{value}` | {setting.rule()} | {where} | "
            f"{'yes' if setting.live else 'no'} | {setting.description}{unit} |"
        )
    return "\n".join(rows) + "\n"


if __name__ == "__main__":
    from pathlib import Path

    target = Path(__file__).resolve().parents[1] / PARAMETERS_DOC
    target.write_text(parameters_document())
    print(target)
