"""OpenNI2 input: devices and ``.oni`` recordings through the real OpenNI2 runtime, NiTE2 skeletons.

``library`` finds and loads ``libOpenNI2``; ``device`` opens a device by URI and copies frames out;
``reader`` is the thread all OpenNI2 calls run on; ``oni_file`` inspects and repairs ``.oni``
files; ``nite`` converts NiTE2 users to canonical skeletons; ``recording`` records ``.oni`` files
and converts them to bags; ``cli`` is ``depthpuppet oni``.
"""
