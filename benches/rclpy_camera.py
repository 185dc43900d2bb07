"""A camera publisher on rclpy / Fast DDS for `cargo bench --bench node -- frames`:
publishes one frame (raw rgb8 or JPEG bytes from a file) at a fixed rate,
each stamped with the wall clock at publish, and prints one JSON line with
the stamps it sent.

    . ~/.cache/vat-cmr/ros2-jazzy/env.sh && python3 rclpy_camera.py FILE WIDTH HEIGHT RATE_HZ SECONDS raw|jpeg

Run it inside a private network namespace only (the bench does), with
FASTDDS_BUILTIN_TRANSPORTS=UDPv4.
"""
import array
import json
import sys
import time

import rclpy
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import CompressedImage, Image


def main(argv):
    path, w, h, rate, secs, kind = argv[1], int(argv[2]), int(argv[3]), float(argv[4]), float(argv[5]), argv[6]
    with open(path, "rb") as f:
        data = array.array("B", f.read())  # the fast path of the uint8[] setter
    rclpy.init()
    node = rclpy.create_node("rclpy_camera")
    if kind == "jpeg":
        pub = node.create_publisher(CompressedImage, "camera/image_raw/compressed", qos_profile_sensor_data)
        msg = CompressedImage(format="rgb8; jpeg compressed bgr8")
    else:
        pub = node.create_publisher(Image, "camera/image_raw", qos_profile_sensor_data)
        msg = Image(height=h, width=w, encoding="rgb8", step=w * 3)
    msg.data = data
    msg.header.frame_id = "rclpy_camera"
    # Wait for the node's subscription (discovery), then publish on a fixed schedule.
    t0 = time.monotonic()
    while pub.get_subscription_count() == 0 and time.monotonic() - t0 < 30.0:
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(1.0)
    sent = []
    period = 1.0 / rate
    start = time.monotonic()
    for k in range(int(round(rate * secs))):
        delay = start + k * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        ns = time.time_ns()
        msg.header.stamp.sec, msg.header.stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
        pub.publish(msg)
        sent.append(ns)
    late = time.monotonic() - (start + len(sent) * period)
    time.sleep(1.0)
    print(json.dumps({"event": "sent", "stamps_ns": sent, "behind_schedule_s": late}), flush=True)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main(sys.argv)
