"""The Rerun view: the one place that logs to Rerun (`rerun_view`)."""
