"""``python -m scripts.view3d.layout [FILE]``: the Foxglove layout for the view's topics
(default ``docs/foxglove_layout.json``), built with ``foxglove.layouts``: the 3D panel in the
world frame with every scene topic shown, the drone table and the coverage plot over sim
time. Import it in Foxglove with Layouts > Import from file."""

from __future__ import annotations

import sys
from pathlib import Path

import foxglove.layouts as fl

from scripts.view3d.publish import SCENE_TOPICS

LAYOUT = Path(__file__).resolve().parents[2] / "docs" / "foxglove_layout.json"


def layout() -> fl.Layout:
    three_d = fl.ThreeDeePanel(title="Mission in 3D", config=fl.ThreeDeeConfig(
        follow_tf="world", topics={t: fl.BaseRendererSceneUpdateTopicSettings(visible=True)
                                   for t in SCENE_TOPICS}))
    table = fl.TablePanel(title="Drones", config=fl.TableConfig(topic_path="/drones.drones"))
    plot = fl.PlotPanel(title="Coverage", config=fl.PlotConfig(
        paths=[fl.PlotSeries(value="/mission/status.coverage", label="cells scanned (share)"),
               fl.PlotSeries(value="/mission/status.persons_served",
                             label="persons served", use_right_y_axis=True)],
        y_axis_label="coverage", show_legend=True))
    side = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=1, content=table), fl.SplitItem(proportion=1, content=plot)])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=2, content=three_d), fl.SplitItem(proportion=1, content=side)]))


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else LAYOUT
    out.write_text(layout().to_json() + "\n")
    print(f"layout: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
