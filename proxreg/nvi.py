"""Placeholder replaced by the NVI module."""
