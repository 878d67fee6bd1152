"""Deprecated: the input checks are the public module :mod:`flowpost.checks`."""

import warnings

from flowpost.checks import *  # noqa: F403
from flowpost.checks import __all__ as __all__

warnings.warn("flowpost._validation is deprecated; import flowpost.checks", DeprecationWarning,
              stacklevel=2)
