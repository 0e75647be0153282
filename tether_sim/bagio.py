"""Former name of :mod:`tether_sim.bag` (split by concern in issue 12); import from there.

Kept only so that code written against the old module keeps importing while it is updated;
the libration series moved to :mod:`tether_sim.bag_analysis`.
"""

from .bag import *  # noqa: F401,F403
from .bag import __all__  # noqa: F401
