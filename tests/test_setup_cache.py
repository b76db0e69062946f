"""The set-up values kept between calls: a cache hit gives the same bits as a cold run, and a
changed scenario (or a rewritten air-field file) is never served a stale value."""

import json
import os
from pathlib import Path

import numpy as np
import pytest

import middeck
from middeck import params
from middeck.engine.host import propagate_host
from middeck.params.memo import MEMO, MEMO_MAX_BYTES, Memo, section_key
from middeck.sim import setup_cache as sc
from middeck.sim.batch import clear_caches
from middeck.sim.run import simulate

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
NAMES = ("position", "attitude", "thrust", "force_total", "torque_drag")


@pytest.fixture(scope="module")
def short():
    return middeck.preset("dice-shuttle-1997", {"simulation.duration_s": 20.0})


def _kept(name: str) -> int:
    """How many entries of the program's memo are of this builder (or kind)."""
    return sum(1 for k in MEMO.data if k[0] == name)


def _values(ds):
    return {k: ds[k].values.copy() for k in NAMES}, json.loads(ds.attrs["summary_json"])


def _assert_same(a, b):
    for k in NAMES:
        np.testing.assert_array_equal(a[0][k], b[0][k], err_msg=k)
    assert a[1] == b[1]


def test_a_cache_hit_equals_a_cold_run(short):
    clear_caches()
    cold = _values(simulate(short))
    assert _kept("host_series") == 1 and _kept("middeck.params.control.loop_params") == 1
    hit = simulate(short)
    # the user changes the first result in place: the kept values are not its arrays
    for k in NAMES:
        hit[k].values[...] = 0.0
    _assert_same(cold, _values(simulate(short)))
    # clear_caches leaves nothing warm for a cold timing, the builders' authorities included
    assert _kept("middeck.params.thrusters._axis_authority") == 1
    clear_caches()
    assert not MEMO.data


@pytest.mark.parametrize("example", ["dice-wheels.toml", "dice-air-system.toml"])
def test_a_cache_hit_equals_a_cold_run_with_wheels_and_the_plenum_model(example):
    """The wheels' and the air system's parameters are kept too; a changed wheel or fan value
    is not served the kept ones."""
    s = middeck.load_scenario(EXAMPLES / example).with_overrides({"simulation.duration_s": 10.0})
    clear_caches()
    cold = _values(simulate(s))
    _assert_same(cold, _values(simulate(s)))
    if s.wheels.enabled:
        changed = s.with_overrides({"wheels.management.gain_per_s": 0.5})
    else:
        changed = s.with_overrides({"cabin.pressure_psi": 10.2})
    warm = _values(simulate(changed))
    clear_caches()
    _assert_same(warm, _values(simulate(changed)))
    assert warm[1] != cold[1]


@pytest.mark.parametrize(
    "override",
    [
        {"orbit.altitude_km": 300.0},  # the host
        {"freeflyer.mass_kg": 5.0},  # the free-flyer and the loop
        {"thrusters.lag_time_constant_s": 0.02},  # the loop
        {"disturbances.air_jets.fans_on": ["F5", "A5"]},  # the free-flyer only
        {"simulation.seed": 5},  # the noise: everything else is shared
    ],
)
def test_a_changed_scenario_is_not_served_a_stale_value(short, override):
    simulate(short)  # fills the caches with the base scenario's values
    changed = short.with_overrides(override)
    warm = _values(simulate(changed))
    clear_caches()
    _assert_same(warm, _values(simulate(changed)))
    assert not np.array_equal(warm[0]["position"], _values(simulate(short))[0]["position"])


def test_the_key_is_what_a_builder_reads_and_sees_a_rewritten_air_field(short, tmp_path):
    reads = params.LOOP_READS
    other = short.with_overrides({"name": "another", "simulation.seed": 9})
    assert section_key(other, reads) == section_key(short, reads)
    assert section_key(short.with_overrides({"simulation.dt_s": 0.05}), reads) != section_key(
        short, reads
    )
    # a setting the loop does not read shares its bundles; one it reads does not
    host = short.with_overrides({"orbit.altitude_km": 300.0})
    assert section_key(host, reads) == section_key(short, reads)
    assert section_key(short.with_overrides({"cabin.pressure_psi": 10.2}), ("cabin.density",)) != (
        section_key(short, ("cabin.density",))
    )
    path = tmp_path / "field.nc"
    path.write_bytes(b"x" * 10)
    s = short.with_overrides(
        {"disturbances.air_field.enabled": True, "disturbances.air_field.file": str(path)}
    )
    before = section_key(s, params.FLYER_READS)
    path.write_bytes(b"y" * 20)
    os.utime(path, ns=(1, 1))
    assert section_key(s.model_copy(), params.FLYER_READS) != before


def test_the_memos_are_bounded():
    memo = Memo(3)
    made = []
    for k in range(5):
        assert memo.get(k, lambda k=k: made.append(k) or k * k) == k * k
    assert list(memo.data) == [2, 3, 4] and made == [0, 1, 2, 3, 4]
    assert memo.get(3, lambda: pytest.fail("remade")) == 9  # a hit moves it to the end
    assert list(memo.data) == [2, 4, 3]


def _nbytes(x) -> int:
    if isinstance(x, np.ndarray):
        return x.nbytes
    return sum(_nbytes(y) for y in x) if isinstance(x, tuple) else 0


def test_the_kept_host_series_stay_under_100_mb(short):
    # measured on real propagations: the bytes per step of the host series, differenced
    cfg = params.host_config(short)
    a = _nbytes(propagate_host(cfg, 200, 0.1)[0])
    b = _nbytes(propagate_host(cfg, 400, 0.1)[0])
    per_step = (b - a) / 200
    assert per_step > 0
    assert sc.HOST_MEMO_MAX_STEPS * per_step + a <= MEMO_MAX_BYTES <= 100e6  # bytes
    # and the memo holds to its byte bound: a fourth 18 MB series pushes out the first
    memo = Memo(100, max_bytes=40.0)
    for k in range(4):
        memo.get(k, lambda: np.zeros(2), lambda v: 16)  # 16 bytes each
    assert list(memo.data) == [2, 3] and memo.bytes == 32
