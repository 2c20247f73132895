"""Hypothesis strategies of the fuzz tests and the independent oracles they are judged by.

Values cover NaN, ±Inf, −0.0, 1e308, subnormals and ordinary numbers; names
mix the model's joints (also duplicated), empty strings and arbitrary unicode.
The oracles restate the interfaces (docs/interfaces.md and the wire modules' docstrings)
without calling the code under test.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Duration, Time
from hypothesis import strategies as st
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

SPECIAL = [math.nan, math.inf, -math.inf, -0.0, 0.0, 1e308, -1e308, 5e-324, 1e154, 1e-300]
INT32 = (-2**31, 2**31 - 1)
UINT32 = (0, 2**32 - 1)

#: any float64, weighted towards the special values
floats = st.one_of(st.sampled_from(SPECIAL), st.floats(allow_nan=True, allow_infinity=True),
                   st.floats(-4.0, 4.0))
#: mostly ordinary values, sometimes special ones
mostly_finite = st.one_of(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(-3.0, 3.0),
                          st.sampled_from(SPECIAL))
clean = st.floats(-3.0, 3.0)
#: per message: clean values (usually) or values with specials mixed in
value_kinds = st.sampled_from([clean, clean, mostly_finite])
# unicode text without surrogates (rclpy cannot encode lone surrogates; not the node's concern)
text = st.text(st.characters(exclude_categories=("Cs",)), max_size=12)


def names_for(joints: list[str]):
    """Name lists: the model's joints (shuffled, duplicated, missing), '' and any unicode."""
    pool = st.one_of(st.sampled_from(list(joints) + ["", " ", joints[0] + " ", "Ω√", "a" * 64]),
                     text)
    exact = st.permutations(list(joints))
    superset = st.tuples(st.permutations(list(joints)), st.lists(pool, max_size=3)).map(
        lambda t: list(t[0]) + list(t[1]))
    return st.one_of(exact, exact, exact, superset, st.lists(pool, max_size=len(joints) + 3))


def stamps():
    """Header stamps: zero, going backwards, ordinary, extreme nanosec (> 1e9 too)."""
    return st.one_of(st.just((0, 0)),
                     st.tuples(st.integers(0, 100), st.integers(0, 999_999_999)),
                     st.tuples(st.integers(*INT32), st.integers(*UINT32)))


@st.composite
def joint_states(draw, joints: list[str]):
    """A JointState with drawn names, lengths and values (lengths usually consistent)."""
    names = draw(names_for(joints))
    k = len(names)
    lengths = st.one_of(st.just(k), st.just(k), st.just(k), st.integers(0, k + 2))
    values = draw(value_kinds)
    sized = lambda m: st.lists(values, min_size=m, max_size=m)  # noqa: E731
    position = draw(lengths.flatmap(sized))
    velocity = draw(st.one_of(st.just([]), lengths.flatmap(sized)))
    sec, nanosec = draw(stamps())
    msg = JointState()
    msg.header.stamp = Time(sec=sec, nanosec=nanosec)
    msg.name = names
    msg.position = [float(x) for x in position]
    msg.velocity = [float(x) for x in velocity]
    return msg


def expected_reading(msg: JointState, joints: list[str]):
    """Oracle of JointStateReader (the joint_states topic): (reason, index, q, v).

    A message may name any subset of the model joints (merged per joint by the
    node): ``index`` are the model positions of the joints it names, in model
    order, ``q``, ``v`` their values.  Reasons: 'ok'; 'ignored' when it names no
    model joint (not a rejection); 'missing_joint' for a model joint named twice;
    'length_mismatch'; 'non_finite' (NaN/Inf in a named model joint's value).
    """
    names = list(msg.name)
    if any(names.count(j) > 1 for j in joints):
        return "missing_joint", None, None, None
    index = [i for i, j in enumerate(joints) if j in names]
    if not index:
        return "ignored", None, None, None
    k = len(names)
    if len(msg.position) != k or len(msg.velocity) not in (0, k):
        return "length_mismatch", None, None, None
    q = np.array([msg.position[names.index(joints[i])] for i in index])
    v = (np.array([msg.velocity[names.index(joints[i])] for i in index]) if len(msg.velocity)
         else np.zeros(len(index)))
    if not (np.isfinite(q).all() and np.isfinite(v).all()):
        return "non_finite", None, None, None
    return "ok", np.array(index, dtype=int), q, v


def expected_state(msg: JointState, joints: list[str]):
    """Oracle of a service request's state (every model joint, once): ('ok', q, v) or
    (reason, None, None); a state naming only some joints is refused ('missing_joint')."""
    names = list(msg.name)
    if any(names.count(j) != 1 for j in joints):
        return "missing_joint", None, None
    reason, _, q, v = expected_reading(msg, joints)
    return reason, q, v


def durations():
    return st.one_of(st.builds(Duration, sec=st.integers(0, 3), nanosec=st.integers(0, 999_999_999)),
                     st.builds(Duration, sec=st.integers(*INT32), nanosec=st.integers(*UINT32)))


@st.composite
def trajectories(draw, joints: list[str], max_points: int = 12, field: str = "positions",
                 min_points: int = 0):
    """A JointTrajectory: drawn names, point count, ragged or NaN arrays, any time_from_start."""
    names = draw(names_for(joints))
    k = len(names)
    count = draw(st.integers(min_points, max_points))
    ragged = st.one_of(st.just(k), st.just(k), st.just(k), st.integers(0, k + 2))
    width = draw(st.sampled_from([st.just(k), st.just(k), ragged]))
    values = draw(value_kinds)
    traj = JointTrajectory()
    traj.joint_names = names
    points = []
    opt_v = draw(st.sampled_from(["none", "all", "all", "ragged"]))
    opt_a = draw(st.sampled_from(["none", "none", "all", "ragged"]))
    for _ in range(count):
        p = JointTrajectoryPoint()
        m = draw(width)
        setattr(p, field, [float(x) for x in draw(st.lists(values, min_size=m, max_size=m))])
        if field == "positions":
            for attr, mode in (("velocities", opt_v), ("accelerations", opt_a)):
                if mode == "all":
                    setattr(p, attr, [float(x) for x in draw(st.lists(values, min_size=k,
                                                                      max_size=k))])
                elif mode == "ragged":
                    setattr(p, attr, [float(x) for x in draw(st.lists(values, max_size=k + 1))])
        p.time_from_start = draw(durations())
        points.append(p)
    traj.points = points
    return traj
