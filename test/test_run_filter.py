"""The DDS content filter of a consumer's /tether/joint_states (tether_sim.nodes.run_filter) over real Fast DDS: a run
alone never changes it; a foreign sample in the middle of the run's reliable burst narrows it by a second
subscription, and every sample of the run arrives once, in order, with the flood behind the change dropped by DDS.
"""

from __future__ import annotations

import time

import pytest

from tether_sim.protocol.run import FOREIGN, RunFilter, run_frame_id

RUN = "/simulator#0123abcd"
N = 1500


@pytest.mark.ros
@pytest.mark.parametrize("foreign", [False, True])
def test_a_burst_arrives_whole_and_the_filter_changes_only_after_foreign_traffic(domain_id, foreign):
    from rosutil import PlainNode
    from sensor_msgs.msg import JointState

    from tether_sim.nodes import qos
    from tether_sim.nodes.run_filter import RunSubscription
    from tether_sim.protocol.dds_filter import OPEN

    runs = RunFilter()
    got: list[int] = []
    rejected: list[int] = []

    def take(msg: JointState, publisher: bytes) -> None:
        now = time.monotonic()
        if runs.classify(msg.header.frame_id, now, publisher)[0] == FOREIGN:
            rejected.append(msg.header.stamp.sec)
            return
        runs.follow(msg.header.frame_id, now, publisher)
        got.append(msg.header.stamp.sec)

    def sample(i: int, frame: str) -> JointState:
        m = JointState(name=["theta"], position=[0.1], velocity=[0.0])
        m.header.stamp.sec, m.header.frame_id = i, frame
        return m

    consumer, producer = PlainNode(domain_id, "consumer"), PlainNode(domain_id, "producer")  # two participants
    try:
        sub = RunSubscription(consumer.node, JointState, "/test/joint_states", take, qos.STATE_QOS, runs)
        assert sub.filtered and sub.state == OPEN
        pub = producer.node.create_publisher(JointState, "/test/joint_states", qos.STATE_QOS)
        consumer.wait(lambda: pub.get_subscription_count() > 0, 20, "the consumer")
        flood = 2 * 10**6  # the stamps of the foreign samples published after the change

        def burst(first: int, last: int) -> None:  # at full speed, the run's reliable stream
            for i in range(first, last):
                pub.publish(sample(i, run_frame_id(RUN, 0)))
                if foreign and i % 3 == 0:  # other runs' samples among the run's
                    pub.publish(sample((flood if sub.handover is None and sub.changes else 10**6) + i,
                                       "/simulator#ffffffff:0"))

        burst(0, 10)
        if foreign:  # the change starts with the callback of the first foreign sample; the run goes on meanwhile
            consumer.wait(lambda: sub.handover is not None, 20, "the filter to change")
        burst(10, N // 2)
        consumer.wait(lambda: len(got) >= N // 2 and sub.handover is None, 30, "the change to end")
        burst(N // 2, N)
        consumer.wait(lambda: len(got) >= N, 30, "the whole run")
        assert got == list(range(N))  # every sample once, in order, through the change
        if foreign:
            assert sub.changes == 1 and sub.state == (RUN, False) and sub.old is None
            # DDS dropped every foreign sample after the change (one writer: any that passed came before its last)
            assert rejected and max(rejected) < flood
        else:
            assert sub.changes == 0 and sub.state == OPEN and rejected == []
    finally:
        producer.close()
        consumer.close()
