"""launch/foxglove_layout.json: current with nodes.foxglove.layout, and everything it shows exists —
its topics are channels the foxglove node advertised during the demo, and each plot's message path
selects values in the /diagnostics messages the reference client received."""

from __future__ import annotations

import json
import re

import pytest

from nodes.foxglove.layout import LATENCY_SERIES, RATE_SERIES, SCENE_TOPICS, layout_json

from .conftest import REPO

pytestmark = pytest.mark.slow


def test_committed_layout_is_the_generated_one():
    committed = (REPO / "launch" / "foxglove_layout.json").read_text()
    assert committed == layout_json(), "regenerate: python -m nodes.foxglove.layout > launch/foxglove_layout.json"


def test_layout_topics_are_advertised(demo_run):
    advertised = {e["topic"] for e in demo_run.events if e["event"] == "advertise"}
    layout = json.loads(layout_json())
    text = json.dumps(layout)
    for topic in (*SCENE_TOPICS, "/depth", "/depth/calibration", "/diagnostics"):
        assert f'"{topic}"' in text or topic in text
        assert topic in advertised, topic


def test_plot_paths_select_values_in_the_received_diagnostics(demo_run):
    reports = [json.loads(p.read_bytes()) for p in demo_run.saved("/diagnostics")]
    pattern = re.compile(r'^/diagnostics\{node=="([^"]+)"\}\.(subscribed|published)\[:\]\{topic=="([^"]+)"\}\.(\w+)$')
    for label, path in (*LATENCY_SERIES, *RATE_SERIES):
        node, section, topic, field = pattern.match(path).groups()
        values = [item[field] for r in reports if r["node"] == node
                  for item in r[section] if item["topic"] == topic and field in item]
        assert values and all(isinstance(v, (int, float)) for v in values), f"{label}: {path} selects nothing"
