"""Offline analysis of recorded runs (`ac_analyze`): bag reading, metrics, plots, regression.

No ROS import: it runs on a laptop with numpy, matplotlib, mcap and mcap-ros2-support.
"""
