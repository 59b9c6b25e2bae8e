"""launch/replay.yaml + launch/logging.yaml as a real launch: a real Kinect take through the whole
graph in fast mode, recorded; nothing is lost on the way."""

from __future__ import annotations

import textwrap

from nodes.bag.importers import import_file
from nodes.bag.info import bag_info
from nodes.runtime.testing import spawn


def test_replay_launch_fast_mode_records_every_frame(shared_data, repo_root, tmp_path):
    take = tmp_path / "take.mcap"
    import_file("msr3d", shared_data / "kinect" / "MSRAction3D" / "a01_s01_e01_skeleton3D.txt", take)
    n = bag_info(take).topics["/skeleton"].count
    out = tmp_path / "processed.mcap"
    launch = tmp_path / "graph.yaml"
    launch.write_text(textwrap.dedent(f"""
        include:
          - {{file: {repo_root}/launch/replay.yaml,
              args: {{bag: {take}, fast: true, wait: "[clean, retarget, skin, recorder]"}}}}
          - {{file: {repo_root}/launch/logging.yaml, args: {{take: {out}}}}}
    """))
    with spawn(["depthpuppet", "launch", str(launch)]) as proc:
        assert proc.wait(120) == 0, proc.output
    info = bag_info(out)
    assert info.closed and info.gaps == 0, proc.output
    topics = info.topics
    assert topics["/skeleton"].count == n, {t: v.count for t, v in topics.items()}
    # the filter emits the frames their lag held back once the stream goes quiet: nothing is lost
    assert topics["/skeleton/filtered"].count == n and topics["/pose"].count == n and topics["/mesh"].count == n, \
        {t: v.count for t, v in topics.items()}
    assert topics["/mesh/topology"].latched and topics["/mesh/topology"].count == 1
