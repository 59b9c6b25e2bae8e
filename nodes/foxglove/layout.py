"""The Foxglove layout for the graph's channels (``launch/foxglove_layout.json``), built with the
foxglove-sdk's layout classes (``foxglove.layouts``: Foxglove's own layout format, version 1).

    .venv/bin/python -m nodes.foxglove.layout > launch/foxglove_layout.json   # regenerate

Panels: a 3D view of ``world`` (the character smooth-shaded, the sensor skeleton and the rig beside
it, the joint frames, the depth points, a floor grid at z = 0), the depth image (``16UC1`` through a colour map), plots
of the pipeline's latency and rates from ``/diagnostics``, and the raw diagnostics.
"""

from __future__ import annotations

import json

import foxglove.layouts as fl

from .conversion import CHARACTER_FRAME, WORLD_FRAME

#: (label, message path) of the latency plot: each stage's receipt latency from the sensor stamp
LATENCY_SERIES = (
    ("retarget: /skeleton/filtered", '/diagnostics{node=="retarget"}.subscribed[:]{topic=="/skeleton/filtered"}.latency_ms_median'),
    ("skin: /pose", '/diagnostics{node=="skin"}.subscribed[:]{topic=="/pose"}.latency_ms_median'),
    ("viewer: /mesh", '/diagnostics{node=="viewer"}.subscribed[:]{topic=="/mesh"}.latency_ms_median'),
    ("foxglove: /mesh", '/diagnostics{node=="foxglove"}.subscribed[:]{topic=="/mesh"}.latency_ms_median'),
)
RATE_SERIES = (
    ("/skeleton", '/diagnostics{node=="clean"}.subscribed[:]{topic=="/skeleton"}.rate_hz'),
    ("/pose", '/diagnostics{node=="skin"}.subscribed[:]{topic=="/pose"}.rate_hz'),
    ("/mesh", '/diagnostics{node=="skin"}.published[:]{topic=="/mesh"}.rate_hz'),
)
SCENE_TOPICS = ("/mesh", "/skeleton", "/skeleton/filtered", "/rig", "/depth/points")


def default_layout() -> fl.Layout:
    scene = fl.ThreeDeePanel(title="depthpuppet", config=fl.ThreeDeeConfig(
        follow_tf=CHARACTER_FRAME, fixed_frame=WORLD_FRAME, follow_mode="follow-position",
        camera_state=fl.ThreeDeeCameraState(distance=5.0, phi=70.0, theta_offset=-90.0, perspective=True),
        topics={
            "/mesh": fl.BaseRendererSceneUpdateTopicSettings(visible=True, compute_vertex_normals=True),
            "/skeleton": fl.BaseRendererSceneUpdateTopicSettings(visible=True),
            "/skeleton/filtered": fl.BaseRendererSceneUpdateTopicSettings(visible=False),
            "/rig": fl.BaseRendererSceneUpdateTopicSettings(visible=True),
            "/depth/points": fl.BaseRendererPointCloudTopicSettings(visible=True, point_size=2.0, color_mode="colormap",
                                                                    color_field="z", color_map="turbo"),
        },
        layers={"grid": fl.BaseRendererGridLayerSettings(layer_id="foxglove.Grid", frame_id=WORLD_FRAME,
                                                         size=10.0, divisions=20, visible=True)},
    ))
    depth = fl.ImagePanel(title="/depth", config=fl.ImageConfig(image_mode=fl.ImageModeConfig(
        image_topic="/depth", calibration_topic="/depth/calibration", color_mode="colormap", color_map="turbo",
        min_value=0.0, max_value=5000.0)))

    def plot(title: str, series, label: str) -> fl.PlotPanel:
        return fl.PlotPanel(title=title, config=fl.PlotConfig(
            paths=[fl.PlotSeries(label=name, value=path, timestamp_method="receiveTime") for name, path in series],
            show_legend=True, legend_display="top", y_axis_label=label, time_window_mode="sliding",
            following_view_width=30.0))

    latency = plot("latency from the sensor stamp (median, ms)", LATENCY_SERIES, "ms")
    rates = plot("rates (Hz)", RATE_SERIES, "Hz")
    raw = fl.RawMessagesPanel(config=fl.RawMessagesConfig(topic_path='/diagnostics{node=="skin"}'))
    right = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=1.2, content=depth), fl.SplitItem(content=latency), fl.SplitItem(content=rates),
        fl.SplitItem(proportion=0.8, content=raw)])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=2, content=scene), fl.SplitItem(proportion=1, content=right)]))


def layout_json() -> str:
    """The layout as the committed file holds it (indented, so that diffs are readable)."""
    return json.dumps(json.loads(default_layout().to_json()), indent=2) + "\n"


if __name__ == "__main__":
    print(layout_json(), end="")
