"""``bag export --foxglove``: a depthpuppet bag -> an MCAP file that Foxglove shows with its own panels.

The bag's messages (depthpuppet frame encoding, which Foxglove can list but not show) go through the
same :class:`~nodes.foxglove.bridge.SceneBridge` as the live ``foxglove`` node, into an MCAP sink of
the ``foxglove-sdk``: Foxglove schemas, protobuf-encoded (diagnostics as JSON), each message logged
at the bag message's ``log_time``. A take recorded from a running graph (``bag record -a``) has the
character in 3D; an imported take has the skeleton (and the camera frame) only.
"""

from __future__ import annotations

import os
from pathlib import Path

import foxglove
from foxglove.mcap import MCAPCompression, MCAPWriteOptions

from nodes.bag.bagfile import BagReader
from nodes.errors import UserError

from .bridge import SceneBridge

PROFILE = ""   # Foxglove's schemas are not a ROS profile: the MCAP spec's empty profile


def check_paths(bag: Path, output: Path, *, overwrite: bool = False, allow_truncated: bool = False) -> BagReader:
    """A reader of ``bag`` once both paths are usable; else a UserError naming the file."""
    reader = BagReader(bag, allow_truncated=allow_truncated)   # UserError for a missing or damaged bag
    if output.resolve() == bag.resolve():
        raise UserError(f"{output}: the output would overwrite the bag being exported")
    if output.exists() and not overwrite:
        raise UserError(f"{output}: exists (use --force to overwrite)")
    if not output.parent.is_dir():
        raise UserError(f"{output}: folder {output.parent} does not exist")
    return reader


def export_foxglove(bag: str | Path, output: str | Path, *, overwrite: bool = False,
                    skeleton_topics=("/skeleton", "/skeleton/filtered"), allow_truncated: bool = False,
                    compression: str = "zstd", progress=None) -> dict:
    """Write ``output`` from ``bag``; return counts per Foxglove channel and what was dropped."""
    bag, output = Path(bag), Path(output)
    reader = check_paths(bag, output, overwrite=overwrite, allow_truncated=allow_truncated)
    context = foxglove.Context()
    options = MCAPWriteOptions(compression={"zstd": MCAPCompression.Zstd, "lz4": MCAPCompression.Lz4,
                                            "none": None}[compression], profile=PROFILE)
    bridge = SceneBridge(context, skeleton_topics=skeleton_topics)
    tmp = output.with_name(output.name + ".part")
    writer = foxglove.open_mcap(tmp, allow_overwrite=True, context=context, writer_options=options)
    read = 0
    try:
        for m in reader.messages():
            bridge.handle(m.topic, m.decode(), log_time=int(round(m.log_time * 1e9)))
            read += 1
            if progress is not None:
                progress(read)
        writer.write_metadata("depthpuppet.export", {"source": str(bag), "messages_read": str(read)})
    except BaseException:
        writer.close()
        tmp.unlink(missing_ok=True)
        raise
    writer.close()
    os.replace(tmp, output)
    return {"read": read, "written": dict(bridge.counts), "dropped": dict(bridge.dropped)}
