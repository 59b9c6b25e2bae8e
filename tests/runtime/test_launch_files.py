"""Bad launch files, parameters and CLI input: one line naming file and line, nothing started."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from nodes.runtime.discovery import Directory
from nodes.errors import UserError
from nodes.runtime.launch import load_launch


def write(tmp_path, text, name="l.yaml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def cli(*args):
    return subprocess.run([sys.executable, "-m", "nodes.cli", *args], capture_output=True, text=True, timeout=60)


BAD = {
    "yaml_syntax": ("nodes:\n  - {name: a, node: 'tests.runtime.example_nodes:Talker'\n  - b: [\n", r"l\.yaml:\d+: YAML syntax error"),
    "unknown_type": ("nodes:\n  - {name: a, node: warpdrive}\n", r"l\.yaml:2: unknown node type 'warpdrive'"),
    "unknown_param": ("nodes:\n  - name: a\n    node: 'tests.runtime.example_nodes:Talker'\n    params: {rat: 3}\n",
                      r"l\.yaml:4: node 'a': unknown parameter 'rat' \(known: count, latched, rate, topic\)"),
    "ill_typed_param": ("nodes:\n  - name: a\n    node: 'tests.runtime.example_nodes:Talker'\n    params:\n      rate: fast\n",
                        r"l\.yaml:5: node 'a': parameter 'rate': expected float in \[0.1, 10000.0\], got 'fast'"),
    "out_of_range": ("nodes:\n  - {name: a, node: 'tests.runtime.example_nodes:Talker', params: {rate: -1}}\n", r"parameter 'rate': expected float in"),
    "missing_arg": ("args:\n  bag: {description: the take}\nnodes: []\n",
                    r"l\.yaml:2: arg 'bag' has no default and was not given \(add bag:=VALUE\)"),
    "undeclared_arg": ("nodes:\n  - {name: a, node: 'tests.runtime.example_nodes:Talker', params: {topic: $(arg t)}}\n", r"\$\(arg t\): no such arg"),
    "duplicate_name": ("nodes:\n  - {name: a, node: 'tests.runtime.example_nodes:Talker'}\n  - {name: a, node: 'tests.runtime.example_nodes:Listener'}\n",
                       r"l\.yaml:3: duplicate node name 'a' \(first at .*l\.yaml:2\)"),
    "unknown_key": ("nodes:\n  - {name: a, node: 'tests.runtime.example_nodes:Talker', respwan: true}\n", r"unknown node key 'respwan'"),
    "missing_include": ("nodes: []\ninclude:\n  - nope/missing.yaml\n",
                        r"l\.yaml:\d+: included launch file 'nope/missing\.yaml' not found \(looked in "),
    "bad_flag": ("nodes:\n  - {name: a, node: 'tests.runtime.example_nodes:Talker', required: maybe}\n", r"'required' must be true or false"),
    "not_mapping": ("- a\n- b\n", r"l\.yaml:1: expected a mapping"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_launch_file_gives_one_line_and_starts_nothing(tmp_path, case):
    text, pattern = BAD[case]
    path = write(tmp_path, text)
    with pytest.raises(UserError, match=pattern):
        load_launch(path)
    r = cli("launch", str(path))
    assert r.returncode == 2
    assert r.stdout == "" and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "Traceback" not in r.stderr
    assert Directory().records() == []


def test_include_cycle_is_detected(tmp_path):
    write(tmp_path, "include: [b.yaml]\nnodes: []\n", "a.yaml")
    write(tmp_path, "include: [a.yaml]\nnodes: []\n", "b.yaml")
    with pytest.raises(UserError, match=r"include cycle: .*a\.yaml -> .*b\.yaml -> .*a\.yaml"):
        load_launch(tmp_path / "a.yaml")


def test_args_overrides_includes_and_typed_substitution(tmp_path):
    write(tmp_path, """
        args: {rate: 30.0, topic: /inner}
        nodes:
          - {name: talker, node: 'tests.runtime.example_nodes:Talker', params: {rate: $(arg rate), topic: $(arg topic)}}
    """, "inner.yaml")
    top = write(tmp_path, """
        args: {rate: 10.0}
        nodes:
          - {name: listener, node: 'tests.runtime.example_nodes:Listener', params: {topic: /x}}
        include:
          - {file: inner.yaml, args: {topic: /outer}}
    """, "top.yaml")
    desc = load_launch(top, {"rate": "60"})
    by_name = {n.name: n for n in desc.nodes}
    assert by_name["talker"].params == {"rate": 60.0, "topic": "/outer"}  # parent arg flows in, typed
    assert isinstance(by_name["talker"].params["rate"], float)
    with pytest.raises(UserError, match="unknown arg 'rat'"):
        load_launch(top, {"rat": "1"})
    with pytest.raises(UserError, match="parameter 'rate': expected float"):
        load_launch(top, {"rate": "fast"})


def test_shipped_launch_files_validate(repo_root):
    for path in sorted((repo_root / "launch").glob("*.yaml")):
        if path.name in ("logging.yaml",):
            continue
        try:
            load_launch(path, {})
        except UserError as e:
            # files that need an arg with no default say so; everything else must validate
            assert "has no default and was not given" in str(e), str(e)


def test_run_with_bad_parameters_and_unknown_node_fail_cleanly():
    r = cli("run", "tests.runtime.example_nodes:Talker", "--param", "rate=abc")
    assert r.returncode == 2 and r.stderr.startswith("depthpuppet: node 'talker': parameter 'rate': expected float")
    r = cli("run", "nosuchnode")
    assert r.returncode == 2 and "unknown node type 'nosuchnode'" in r.stderr and "Traceback" not in r.stderr
    r = cli("run", "tests.runtime.example_nodes:Talker", "--param", "rate")
    assert r.returncode == 2 and "'rate' is not key=value" in r.stderr
    r = cli("run", "tests.runtime.example_nodes:Talker", "--help-node")
    assert r.returncode == 0 and "rate: float in [0.1, 10000.0] = 30.0" in r.stdout
