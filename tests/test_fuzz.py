"""Fuzzing the readers, small sample (issue 10, part 2): only InputError may escape.

``python bench/fuzz.py`` runs the same targets with ≥ 10 000 cases each.
"""
from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings

from bad_inputs.fuzzing import TARGETS, Tally, check_reader, file_contents

SAMPLE = 150


@pytest.mark.parametrize("name", list(TARGETS))
def test_reader_raises_only_input_error(name, tmp_path):
    _, _, seed, is_json = TARGETS[name]
    tally = Tally()

    @settings(max_examples=SAMPLE, deadline=None, database=None, derandomize=True,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(data=file_contents(seed, is_json))
    def run(data):
        check_reader(name, data, str(tmp_path), tally)

    run()
    # The mutations must reach both outcomes: some files still read, most are refused.
    assert tally.cases >= SAMPLE * 0.9
    assert tally.refused > 0
    if not is_json:
        assert tally.accepted > 0, tally


def test_seeds_are_valid(tmp_path):
    for name, (_, _, seed, _) in TARGETS.items():
        tally = Tally()
        check_reader(name, seed.encode(), str(tmp_path), tally)
        assert tally.accepted == 1, name
