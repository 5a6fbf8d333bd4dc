"""Shared pytest configuration: the Hypothesis profiles of the property-based tests.

Two profiles are registered (``tests/test_properties.py`` uses them):

- ``vss-default`` (loaded unless another is asked for): few examples, derandomized
  (the same examples on every run, so CI is reproducible), no deadline (a single
  example builds a robot and estimates bounds, which may take a second), no
  example database. The whole property file stays well under a minute.
- ``thorough``: :data:`THOROUGH_FACTOR` times as many examples, random (a new
  search on every run) and with the example database, for a long local search::

      pytest tests/test_properties.py --hypothesis-profile=thorough

Each property scales its own budget with :func:`examples`, so a cheap property
can run more examples than an expensive one under either profile.
"""

from __future__ import annotations

from hypothesis import HealthCheck, settings

#: max_examples of the default profile; the unit of :func:`examples`.
DEFAULT_EXAMPLES = 10
#: How many times more examples the ``thorough`` profile runs.
THOROUGH_FACTOR = 20

_COMMON = {
    "deadline": None,
    "suppress_health_check": (HealthCheck.too_slow, HealthCheck.data_too_large),
}

settings.register_profile(
    "vss-default", max_examples=DEFAULT_EXAMPLES, derandomize=True, database=None, **_COMMON
)
settings.register_profile("thorough", max_examples=DEFAULT_EXAMPLES * THOROUGH_FACTOR, **_COMMON)
# Loaded now; the Hypothesis plugin loads --hypothesis-profile=NAME (if given) after this file.
settings.load_profile("vss-default")


def examples(base: int) -> int:
    """``base`` examples under the default profile, scaled like ``max_examples`` under another one.

    Args:
        base: the number of examples this property runs in the default profile.

    Returns:
        ``base × max_examples / DEFAULT_EXAMPLES`` of the current profile, at least 1.
    """
    return max(1, round(base * settings().max_examples / DEFAULT_EXAMPLES))
