"""Bags: MCAP recording and playback of the graph's messages, and dataset importers.

``bagfile`` (the MCAP layout, writer and tolerant reader), ``recorder`` and ``player`` (what the
``record`` and ``replay`` nodes run), ``info``, ``datasets`` + ``joint_mapping`` (CAD-60,
UTKinect, MSR Action3D → canonical NiTE-15), ``sensor_model`` (truth → realistic sensor output,
with labelled wrong frames), ``importers`` (``bag import``), ``cli`` (``depthpuppet bag …``).
"""
