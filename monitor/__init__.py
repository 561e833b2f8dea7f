"""Metric aggregation (pure) and the monitor process."""
