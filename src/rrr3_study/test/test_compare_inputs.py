"""rrr3_study.compare's input syntax and its refusals, without a run: a bag folder, a scenario name
or YAML path, SCENARIO:MODE; default labels; a bad input is a CompareError naming it, raised before
any run starts."""

from __future__ import annotations

import pytest

from rrr3_study.compare import BAG, SCENARIO, compare, parse_input, parse_inputs
from rrr3_study.errors import CompareError, StudyError


def test_the_kinds_of_input(tmp_path):
    bag = tmp_path / "run_a"
    bag.mkdir()
    yaml_file = tmp_path / "mine.yaml"
    yaml_file.write_text("mode: rac\n")
    assert parse_input("demo") == parse_input("demo", "")
    cases = {
        "demo": (SCENARIO, "demo", "", "demo"),
        "demo:rac": (SCENARIO, "demo", "rac", "demo:rac"),
        str(yaml_file): (SCENARIO, str(yaml_file), "", "mine"),
        f"{yaml_file}:example_ctc": (SCENARIO, str(yaml_file), "example_ctc", "mine:example_ctc"),
        str(bag): (BAG, str(bag), "", "run_a"),
    }
    for text, (kind, source, mode, label) in cases.items():
        got = parse_input(text)
        assert (got.kind, got.source, got.mode, got.label, got.text) == (kind, source, mode,
                                                                       label, text), text
    assert parse_input("demo:rac", "mine").label == "mine"


def test_an_existing_path_with_a_colon_is_that_path(tmp_path):
    bag = tmp_path / "run:2"
    bag.mkdir()
    got = parse_input(str(bag))
    assert (got.kind, got.source, got.mode, got.label) == (BAG, str(bag), "", "run:2")


def test_bad_inputs_are_clear_errors(tmp_path):
    bag = tmp_path / "bag"
    bag.mkdir()
    for text, match in ((f"{bag}:rac", "a bag takes no mode"), ("", "empty"),
                        ("demo:", "both non-empty"), (":rac", "both non-empty")):
        with pytest.raises(CompareError, match=match):
            parse_input(text)
    with pytest.raises(CompareError, match="at least one input"):
        parse_inputs([])
    with pytest.raises(CompareError, match="2 labels for 1 inputs"):
        parse_inputs(["demo"], ["a", "b"])
    with pytest.raises(CompareError, match="same label 'demo:rac'"):
        parse_inputs(["demo:rac", "demo:rac"])
    assert issubclass(CompareError, StudyError)


def test_every_input_is_checked_before_a_run(tmp_path):
    """The bad input is the last one: a run that started would have logged its line first."""
    bag = tmp_path / "bag"
    bag.mkdir()
    asked: list = []
    started: list = []

    def opener(path):
        asked.append(path)
        return None, {}

    cases = ((["demo:rac", "demo:no_such_mode"], "unknown controller mode 'no_such_mode'"),
             (["demo:rac", "no_such_scenario"], "no scenario 'no_such_scenario'"),
             (["demo:rac", str(tmp_path / "gone" / "bag")], "no such bag folder or scenario"),
             (["demo:rac", str(tmp_path / "gone.yaml")], "no such bag folder or scenario"),
             (["demo:rac", str(bag)], "reading bags needs the ROS side"))
    for inputs, match in cases:
        with pytest.raises(CompareError, match=match):
            compare(inputs, duration=0.01, log=started.append)
    with pytest.raises(CompareError, match="unknown controller mode 'pid'"):
        compare([str(bag), "demo:pid"], open_bag=opener, duration=0.01, log=started.append)
    assert asked == [bag] and started == []  # the bag was read (input order), nothing ran
    with pytest.raises(CompareError, match="engine 'turbo'"):
        compare(["demo"], engine="turbo")
    with pytest.raises(CompareError, match="duration must be > 0"):
        compare(["demo"], duration=0.0)
