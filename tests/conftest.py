"""Suite-wide hooks: the CI skip policy (tests/skip_policy.py)."""

from skip_policy import (  # noqa: F401 (pytest finds hooks by name)
    pytest_collectreport,
    pytest_runtest_logreport,
    pytest_sessionfinish,
    pytest_terminal_summary,
)
