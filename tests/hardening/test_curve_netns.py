"""Item 8: tcp + CURVE between two network namespaces made by the test (a veth pair, private
addresses inside the namespaces only). The graph runs across them for a client whose key is
authorized; a client with an unlisted key, or with the wrong server key, receives nothing and is
counted; without keys a non-loopback bind is refused."""

from __future__ import annotations

import json
import re
import sys
import time

import pytest

from nodes.runtime.discovery import Directory
from nodes.runtime.testing import spawn, wait_until
from nodes.runtime.transport import read_curve_keys, write_curve_keys

pytestmark = pytest.mark.timeout(240)


def in_ns(ns: str, *args: str) -> list[str]:
    return ["ip", "netns", "exec", ns, sys.executable, "-m", "nodes.cli", *args]


def test_graph_runs_across_namespaces_and_unauthorized_clients_get_nothing(netns_pair, tmp_path):
    ns_a, ip_a, ns_b, ip_b = netns_pair
    keys = {n: tmp_path / f"{n}.key" for n in ("graph", "listener", "outsider", "other_graph")}
    for k in keys.values():
        write_curve_keys(str(k))
    authorized = tmp_path / "authorized_keys"
    authorized.write_text(f"# who may subscribe\npublic: {read_curve_keys(str(keys['listener']))[0].decode()}\n"
                          f"{read_curve_keys(str(keys['graph']))[0].decode()} the graph's own nodes\n")
    host_a, host_b = tmp_path / "host_a", tmp_path / "host_b"
    for d in (host_a, host_b):
        d.mkdir(mode=0o700)
    server_env = {"DEPTHPUPPET_GRAPH_DIR": str(host_a), "DEPTHPUPPET_TRANSPORT": "tcp", "DEPTHPUPPET_BIND": ip_a,
                  "DEPTHPUPPET_ADVERTISE": ip_a, "DEPTHPUPPET_CURVE_KEYS": str(keys["graph"]),
                  "DEPTHPUPPET_CURVE_AUTHORIZED": str(authorized)}

    # without keys, binding the namespace's address is refused (one line, status 2)
    with spawn(in_ns(ns_a, "run", "tests.runtime.example_nodes:Talker"),
               env={**server_env, "DEPTHPUPPET_CURVE_KEYS": ""}) as bare:
        assert bare.wait(timeout=60) == 2
    assert f"DEPTHPUPPET_BIND={ip_a}: binding beyond loopback needs CURVE keys" in bare.output
    assert "Traceback" not in bare.output

    with spawn(in_ns(ns_a, "run", "tests.runtime.example_nodes:Talker", "-p", "rate=50"), env=server_env) as talker:
        rec = wait_until(lambda: [r for r in Directory(host_a).records() if r.name == "talker"]
                         or talker.popen.poll() is not None, 60, message="talker registered")
        assert talker.popen.poll() is None, talker.output
        rec = rec[0]
        endpoint = rec.endpoints["reliable"]
        assert endpoint.startswith(f"tcp://{ip_a}:"), endpoint
        client_env = {"DEPTHPUPPET_GRAPH_DIR": str(host_b), "DEPTHPUPPET_TRANSPORT": "tcp",
                      "DEPTHPUPPET_CURVE_KEYS": str(keys["graph"]), "DEPTHPUPPET_PEERS": endpoint}

        # the authorized listener in the other namespace receives the graph
        with spawn(in_ns(ns_b, "topic", "echo", "/skeleton", "-n", "20"),
                   env={**client_env, "DEPTHPUPPET_CURVE_CLIENT_KEYS": str(keys["listener"])}) as listener:
            assert listener.wait(timeout=60) == 0, listener.output
        assert listener.output.count("--- Skeleton") == 20

        # an unlisted client key (it knows the server's public key) and a wrong server key
        outsiders = {
            "unlisted": {**client_env, "DEPTHPUPPET_CURVE_CLIENT_KEYS": str(keys["outsider"])},
            "wrong server key": {**client_env, "DEPTHPUPPET_CURVE_KEYS": str(keys["other_graph"])},
        }
        for what, env in outsiders.items():
            with spawn(in_ns(ns_b, "topic", "echo", "/skeleton", "-n", "1"), env=env) as outsider:
                # 50 messages a second go out all the while; none may arrive
                time.sleep(3.0)
                assert outsider.popen.poll() is None, (what, outsider.output)
                assert "--- Skeleton" not in outsider.output, what
        refused = [int(n) for n in re.findall(r"\((\d+) refused so far\)", talker.output)]
        print(talker.output[-1500:])
        assert f"refused a CURVE client from {ip_b}: key" in talker.output  # the unlisted key, with its address
        assert "handshake failed" in talker.output                         # the wrong server key
        assert refused and refused[-1] >= 2

        # and the count is in the talker's diagnostics, read by an authorized client
        with spawn(in_ns(ns_b, "topic", "echo", "/diagnostics", "-n", "1", "--full"),
                   env={**client_env, "DEPTHPUPPET_CURVE_CLIENT_KEYS": str(keys["listener"])}) as diag:
            assert diag.wait(timeout=60) == 0, diag.output
        counted = int(re.search(r'"curve_refused": (\d+)', diag.output).group(1))
        assert counted >= 2, diag.output
        print(f"refused clients counted by the talker: {counted}")
        assert talker.popen.poll() is None


def test_authorized_keys_file_mistakes_are_one_line(tmp_path, monkeypatch):
    from nodes.runtime.auth import read_authorized_keys
    from nodes.runtime import UserError
    bad = tmp_path / "authorized"
    bad.write_text("# fine\n\nsecret: 0123456789012345678901234567890123456789\n")
    with pytest.raises(UserError, match=r"authorized:3: expected a 40-character Z85 public key"):
        read_authorized_keys(bad)
    bad.write_text("short\n")
    with pytest.raises(UserError, match=r"authorized:1: expected a 40-character"):
        read_authorized_keys(bad)
    bad.write_bytes(b"\xff\xfe")
    with pytest.raises(UserError, match="cannot read the authorized keys"):
        read_authorized_keys(bad)
    key = tmp_path / "k.key"
    write_curve_keys(str(key))
    key.chmod(0o644)
    with pytest.raises(UserError, match=r"readable by others \(mode 0644\); chmod 600"):
        read_curve_keys(str(key))
