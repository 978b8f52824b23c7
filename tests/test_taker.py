"""star_msgs_py.taker.MessageTaker on real rclpy + Fast DDS: every message of its subscriptions
with its message info, in order; a callback that raises is logged and counted, the loop goes on;
stop() ends it."""
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from star_msgs_py.taker import MessageTaker

COMMAND_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)   # keeps all 50


def test_takes_every_message_with_its_info_and_survives_a_raising_callback(ros):
    got, bad = [], []

    def on_good(data, info):
        got.append((data, info["publication_sequence_number"], info["received_timestamp"]))

    def on_bad(data, info):
        bad.append(data)
        raise RuntimeError("a bug")

    taker = MessageTaker("test_taker", context=ros.context)
    taker.subscribe(String, "/taker/good", COMMAND_QOS, on_good, raw=True)
    taker.subscribe(String, "/taker/bad", COMMAND_QOS, on_bad)
    taker.start()
    try:
        good = ros.publisher("/taker/good", String, COMMAND_QOS)
        raising = ros.publisher("/taker/bad", String, COMMAND_QOS)
        ros.wait_for_subscribers(good)
        ros.wait_for_subscribers(raising)
        for k in range(50):
            good.publish(String(data=str(k)))
            if k % 10 == 0:
                raising.publish(String(data="x"))
        ros.wait_until(lambda: len(got) == 50 and len(bad) == 5, 20.0, "every message")
        assert all(isinstance(d, bytes) for d, _, _ in got)            # raw: serialized
        sequences = [s for _, s, _ in got]
        assert sequences == list(range(sequences[0], sequences[0] + 50))
        assert all(t > 0 for _, _, t in got)
        assert taker.callback_errors == 5 and taker._thread.is_alive()
        assert bad[0].data == "x"                                     # not raw: a message
    finally:
        taker.stop()
    assert not taker._thread.is_alive()
