"""The message schema: round trips, versioning, and garbage that must be refused (never crash)."""

from __future__ import annotations

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavrelay import keys
from uavrelay.messages import (
    SCHEMA_VERSION,
    DropCounter,
    Event,
    GsAck,
    Message,
    MessageError,
    Tick,
    TopologyMsg,
    UavReport,
    decode,
)

SAMPLES = [
    Tick(
        k=3,
        t_s=3.0,
        live=[1, 2],
        states={"1": {"pos": [1.0, 2.0, 3.0], "vel": [0.0, 0.0, 0.0]}},
        targets_enu_m=[[100.0, 6000.0, 10.0]],
        measured_db={"base|uav1": 96.5},
    ),
    UavReport(
        uav=2,
        k=3,
        t_s=4.0,
        pos_enu_m=[1.0, 2.0, 3.0],
        vel_mps=[0.5, 0.0, 0.0],
        plan_enu_m=[[1.0, 2.0, 3.0]],
        status="solved",
        cost=1.5,
        slacks={"base": 0.0},
        solve_ms=0.4,
        step_ms=3.0,
        topology_version=2,
    ),
    TopologyMsg(
        version=2,
        t_s=60.0,
        k=60,
        reason="periodic",
        base_uavs=[1],
        edges=[[1, 3, 0]],
        target_of={"3": 0},
        paths=[[0, [1, 3], 4.5]],
        objective=4.5,
        unserved=[1],
        uavs=[1, 3],
    ),
    GsAck(k=3, version=2),
    Event(kind="uav_lost", t_s=120.0, uav=4),
]


@pytest.mark.parametrize("msg", SAMPLES, ids=lambda m: m.KIND)
def test_round_trip(msg: object) -> None:
    assert decode(msg.encode()) == msg  # type: ignore[attr-defined]
    assert decode(msg.encode(), type(msg)) == msg  # type: ignore[attr-defined, arg-type]


def test_wrong_type_version_and_fields_are_refused() -> None:
    good = SAMPLES[3].encode()
    with pytest.raises(MessageError, match="unexpected type"):
        decode(good, Tick)
    data = msgpack.unpackb(good)
    for change, match in [
        ({"v": SCHEMA_VERSION + 1}, "schema version"),
        ({"type": "nope"}, "unexpected type"),
        ({"k": "three"}, "field k"),
        ({"k": True}, "field k"),
    ]:
        with pytest.raises(MessageError, match=match):
            decode(msgpack.packb({**data, **change}))
    del data["k"]
    with pytest.raises(MessageError, match="missing field k"):
        decode(msgpack.packb(data))


@settings(max_examples=300, deadline=None)
@given(
    st.one_of(
        st.binary(max_size=200),
        st.builds(
            lambda o: msgpack.packb(o),
            st.recursive(
                st.none()
                | st.booleans()
                | st.integers(-(2**63), 2**63 - 1)
                | st.floats()
                | st.text(max_size=8),
                lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=6), c, max_size=4),
                max_leaves=12,
            ),
        ),
    )
)
def test_garbage_never_raises_anything_but_message_error(payload: bytes) -> None:
    try:
        msg = decode(payload)
    except MessageError:
        return
    assert isinstance(msg, Message)  # anything that decodes is a valid, typed record


def test_drop_counter_and_keys() -> None:
    d = DropCounter()
    d.drop("uavrelay/v1/r/uav/1/state", "not msgpack: ExtraData")
    d.drop("uavrelay/v1/r/uav/1/state", "not msgpack: ValueError")
    assert d.total == 2
    assert keys.state("r", 3) == "uavrelay/v1/r/uav/3/state"
    assert keys.uav_of(keys.state("r", 3)) == 3 and keys.uav_of(keys.alive("r", 12)) == 12
    assert keys.uav_of(keys.tick("r")) is None
    with pytest.raises(ValueError, match="run id"):
        keys.tick("bad/run")
