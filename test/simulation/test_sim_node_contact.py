"""armdyn_sim with a table: ~/external_wrench presses the tip down, ~/contacts reports it.

Real nodes over the real RMW, in-process (the ``rig`` fixture of
test_sim_node).  The UR5e (frictionless URDF, gravity off) starts with tool0
on a table; a wrench pushing tool0 down is carried by the table alone
(equilibrium of the free arm: f_c = −push), so ~/contacts must say STICKING
with the normal force equal to the push, stamped like joint_states, which
keep flowing.
"""

from __future__ import annotations

import os

import numpy as np
from armdyn_interfaces.msg import Contact, ContactArray
from geometry_msgs.msg import WrenchStamped
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from sim_helpers import CONFIG
from test_sim_node import rig  # noqa: F401  (the fixture)
from armdyn_ros.core import Dynamics, RobotModel

UR5E_URDF = os.path.join(CONFIG, "ur5e.urdf")
PRESS = [0.0, -1.9, 1.9, -1.57, -1.57, 0.0]
PUSH = 20.0


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def test_table_carries_the_pushed_tip_and_contacts_follow_joint_states(rig):  # noqa: F811
    dyn = Dynamics(RobotModel(open(UR5E_URDF).read(), tip_frame="tool0"), gravity=(0, 0, 0))
    tip, rotation = dyn.frame_pose(np.array(PRESS))
    r = rig(urdf_path=UR5E_URDF, tip_frame="tool0", gravity=[0.0, 0.0, 0.0],
            initial_positions=PRESS, publish_rate=200.0,
            contact__surfaces=["table"], contact__table__point=[float(x) for x in tip],
            contact__table__normal=[0.0, 0.0, 1.0], contact__table__friction=0.5)
    contacts: list[ContactArray] = []
    ns = r.sim.get_fully_qualified_name()
    r.probe.create_subscription(ContactArray, f"{ns}/contacts", contacts.append,
                                QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    wrench_pub = r.probe.create_publisher(WrenchStamped, f"{ns}/external_wrench", 10)
    assert r.spin_until(lambda: wrench_pub.get_subscription_count() >= 1 and len(contacts) > 2)
    assert contacts[-1].header.frame_id == "base_link"
    assert [(c.frame, c.surface) for c in contacts[-1].contacts] == [("tool0", "table")]

    push = WrenchStamped()
    push.header.frame_id = "tool0"
    force_tool = rotation.T @ np.array([0.0, 0.0, -PUSH])
    push.wrench.force.x, push.wrench.force.y, push.wrench.force.z = force_tool.tolist()
    wrench_pub.publish(push)
    assert r.spin_until(lambda: contacts[-1].contacts[0].state == Contact.STICKING
                        and abs(contacts[-1].contacts[0].force.z - PUSH) < 1e-3)
    start = len(contacts)
    states = r.wait_states(20)
    assert r.spin_until(lambda: len(contacts) >= start + 20)
    pressed = contacts[start:]
    for msg in pressed:
        c = msg.contacts[0]
        assert c.state == Contact.STICKING
        assert abs(c.force.z - PUSH) <= 1e-6 * PUSH
        assert np.hypot(c.force.x, c.force.y) <= 1e-6 * PUSH
        assert abs(c.gap) < 1e-6
    # the same stamps as joint_states (one ContactArray per JointState)
    by_stamp = {stamp_ns(m) for m in r.states}
    assert all(stamp_ns(m) in by_stamp for m in pressed[:-1])
    # the arm stays put while pressed
    q = np.array([m.position for m in states])
    assert np.abs(q - q[0]).max() < 1e-9

    # a bad wrench is counted; the outputs keep flowing, the push stays in force
    bad = WrenchStamped()
    bad.header.frame_id = "no_such_frame"
    before = r.sim.rejected
    wrench_pub.publish(bad)
    assert r.spin_until(lambda: r.sim.rejected == before + 1)
    start = len(contacts)
    assert r.spin_until(lambda: len(contacts) >= start + 5)
    assert abs(contacts[-1].contacts[0].force.z - PUSH) <= 1e-6 * PUSH

    # zeros clear it: the force goes to zero
    wrench_pub.publish(WrenchStamped(header=push.header))
    assert r.spin_until(lambda: np.hypot(contacts[-1].contacts[0].force.z,
                                         contacts[-1].contacts[0].force.x) < 1e-9)

    # surfaces change at runtime; a bad one is refused and the contacts keep flowing
    result = r.sim.set_parameters([Parameter("contact.table.normal", value=[0.0, 0.0, 0.0])])[0]
    assert not result.successful and "contact.table.normal" in result.reason
    result = r.sim.set_parameters([Parameter("contact.table.point",
                                             value=[0.0, 0.0, float(tip[2]) + 0.1])])[0]
    assert not result.successful and "below" in result.reason  # the tip would start inside
    result = r.sim.set_parameters([Parameter("contact.surfaces", Parameter.Type.STRING_ARRAY,
                                             [])])[0]
    assert result.successful, result.reason
    start = len(contacts)
    assert r.spin_until(lambda: len(contacts) >= start + 3 and not contacts[-1].contacts)
    r.wait_states(3)
