"""Many closed-loop runs at once: scenario tables, campaigns, the batch simulator (no ROS)."""
