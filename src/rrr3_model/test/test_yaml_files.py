"""rrr3_model.yaml_files.read_yaml: the same values as yaml.safe_load for every packaged YAML file,
a fresh copy per call, an edited file read again, PyYAML's errors."""

from importlib import resources
from pathlib import Path

import pytest
import yaml

from rrr3_model.yaml_files import read_yaml


def _packaged_yaml():
    files = []
    for pkg in ("rrr3_model", "rrr3_sim", "rrr3_control", "rrr3_study", "rrr3_recording",
                "rrr3_bringup"):
        root = Path(str(resources.files(pkg)))
        files += sorted(root.rglob("*.yaml"))
    return files


def test_read_yaml_equals_safe_load_for_every_packaged_file():
    files = _packaged_yaml()
    assert len(files) >= 10
    for path in files:
        assert read_yaml(path) == yaml.safe_load(path.read_text(encoding="utf-8")), path


def test_each_call_gets_its_own_copy(tmp_path):
    p = tmp_path / "a.yaml"
    p.write_text("a: [1, 2]\nb: {c: 3.5}\n", encoding="utf-8")
    first = read_yaml(p)
    first["a"].append(99)
    first["b"]["c"] = 0
    assert read_yaml(p) == {"a": [1, 2], "b": {"c": 3.5}}


def test_an_edited_file_is_read_again(tmp_path):
    p = tmp_path / "a.yaml"
    p.write_text("x: 1\n", encoding="utf-8")
    assert read_yaml(p) == {"x": 1}
    p.write_text("x: 22\ny: 3\n", encoding="utf-8")
    assert read_yaml(p) == {"x": 22, "y": 3}


def test_errors_are_pyyamls_and_the_os(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2\n", encoding="utf-8")
    with pytest.raises(yaml.YAMLError):
        read_yaml(bad)
    with pytest.raises(OSError):
        read_yaml(tmp_path / "missing.yaml")
    (tmp_path / "empty.yaml").write_text("", encoding="utf-8")
    assert read_yaml(tmp_path / "empty.yaml") is None
