"""Recorder and replay of the stack's topics as rosbag2 (MCAP) bags.

The pure modules (`msgdef`, `bagmeta`, `mcap_writer`, `recover`) import no rclpy, so the
bag format is unit-testable without DDS; `record_node` and `replay_node` are the nodes.
"""
