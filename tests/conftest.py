"""Shared pytest configuration. Keep this file minimal: fixtures live in topic modules."""

pytest_plugins = ["app_fixtures", "fault_fixtures", "fuzz_fixtures", "partial_fixtures", "workbench_fixtures"]
