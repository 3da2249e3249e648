"""Replay and analysis of recorded runs (MCAP); imports no rclpy at module level."""
