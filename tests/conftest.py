"""Test-wide settings: one BLAS thread (a second thread on a busy 2-core machine
slows sparse work several-fold) and a hypothesis profile that is deterministic in CI."""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile(
    "tissuebench", deadline=None, derandomize=True, max_examples=40,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile("tissuebench")


import pytest  # noqa: E402


@pytest.fixture(scope="session")
def tiny_study(tmp_path_factory):  # type: ignore[no-untyped-def]
    """The tiny real study, run once per session (results and dashboard written)."""
    from tests.support.study_fixture import run_tiny_study

    return run_tiny_study(tmp_path_factory.mktemp("tiny-study"), report=os.environ.get("TB_NO_REPORT") is None)


def pytest_collection_modifyitems(config, items):  # type: ignore[no-untyped-def]
    """``slow`` tests (long studies and solves) run only when asked for by ``-m`` (e.g.
    ``-m slow``); the default suite skips them with the reason.

    Under ``pytest -n`` (``--dist loadgroup``, pyproject) a module's tests stay in one worker,
    so its module-scoped models are built once, and every test of :func:`tiny_study` joins
    one group, so the session's study runs once, not once per worker."""
    for item in items:
        group = "tiny-study" if "tiny_study" in getattr(item, "fixturenames", ()) \
            else item.nodeid.split("::", 1)[0]
        item.add_marker(pytest.mark.xdist_group(group))
    if "slow" in (config.getoption("markexpr") or ""):
        return
    skip = pytest.mark.skip(reason="slow: run with -m slow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)
