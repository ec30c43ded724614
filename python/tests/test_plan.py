"""`tson.plan.next` against `tson plan next`: the same picks from the same fit, bad input a
ValueError naming the argument."""

import json

import pytest

import tson
from conftest import ROOT, run_cli


def test_next_picks_what_tson_plan_next_picks(tmp_path, capture_set):
    maps = tmp_path / "maps"
    run_cli("fit", capture_set, "--out", maps, "--backend", "cpu")
    cli = json.loads(run_cli("plan", "next", capture_set, "--maps", maps, "--count", "3", "--json").stdout)
    chosen = tson.plan.next(capture_set, maps=maps, count=3)
    assert len(chosen.picks) == 3 and chosen.candidates == cli["candidates"] == 3600
    for p, c in zip(chosen.picks, cli["picks"]):
        assert p.light == (c["capture"]["light"]["theta"], c["capture"]["light"]["phi"])
        assert p.view == (c["capture"]["view"]["theta"], c["capture"]["view"]["phi"])
        assert p.gain == pytest.approx(c["gain"], rel=1e-12) and p.gain > 0
    assert [(l, v) for l, v in chosen.plan.captures] == [(p.light, p.view) for p in chosen.picks]
    # Fitted in memory on the CPU where no maps are given: the same fit, the same picks.
    assert tson.plan.next(capture_set, count=3, backend="cpu").picks == chosen.picks
    d = tson.plan.next(capture_set, maps=maps, count=2, criterion="d", faces=12)
    assert d.candidates == 144 and len(d.picks) == 2


# The tests' direct-mode rig (tests/data/rig-direct.toml), its lamp stopped at θi ≤ 45° (the first
# `max` is the lamp's), at φi = 180° only (docs/drivers.md).
RIG_45 = (ROOT / "tests" / "data" / "rig-direct.toml").read_text().replace("max = 90.0", "max = 45.0", 1)
assert "max = 45.0" in RIG_45


def test_next_keeps_to_what_the_rig_reaches_as_tson_plan_next_does(tmp_path, capture_set):
    maps = tmp_path / "maps"
    run_cli("fit", capture_set, "--out", maps, "--backend", "cpu")
    rig = tmp_path / "rig.toml"
    rig.write_text(RIG_45)
    cli = json.loads(run_cli("plan", "next", capture_set, "--maps", maps, "--count", "3", "--rig", rig, "--json").stdout)
    chosen = tson.plan.next(capture_set, maps=maps, count=3, rig=rig)
    assert chosen.candidates == cli["candidates"] < 3600
    assert [(p.light, p.view) for p in chosen.picks] == [
        ((c["capture"]["light"]["theta"], c["capture"]["light"]["phi"]), (c["capture"]["view"]["theta"], c["capture"]["view"]["phi"]))
        for c in cli["picks"]
    ]
    assert all(p.light[0] <= 45.0 and p.light[1] == pytest.approx(180.0) for p in chosen.picks)
    with pytest.raises(ValueError, match="nowhere.toml"):
        tson.plan.next(capture_set, maps=maps, rig=tmp_path / "nowhere.toml")


def test_next_refuses_bad_input_naming_the_argument(capture_set):
    with pytest.raises(ValueError, match="--count"):
        tson.plan.next(capture_set, count=0, backend="cpu")
    with pytest.raises(ValueError, match="criterion"):
        tson.plan.next(capture_set, criterion="e", backend="cpu")
