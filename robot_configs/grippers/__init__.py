"""Shared gripper descriptions."""
