"""The presets and the examples give bit-identical outputs across a refactoring (issue 23).

``tests/data/digests.json`` holds the digests of every run, survey, verify and sweep output of the
presets and the examples (``tests/digests.py``), recorded at the commit it names (first before the
parameters layer was drawn; again where an output's layout changed on purpose, the commit
message naming what). A change of structure must leave every value as it was.
"""

import json

import pytest
from digests import DATA, compute_portable


@pytest.mark.slow
def test_outputs_are_bit_identical_to_the_recorded_digests():
    want = json.loads(DATA.read_text())["digests"]
    got = compute_portable()  # in a fresh process, numpy's AVX-512 kernels off (digests.py)
    assert set(got) == set(want)
    for case, parts in want.items():
        for part, values in parts.items():
            assert got[case][part] == values, (case, part)
