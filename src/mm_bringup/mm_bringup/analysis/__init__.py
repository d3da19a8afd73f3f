"""`mm analyze` and `mm compare`: the paper's metrics and figures from a recorded bag (no ROS).

:mod:`.columns` reads a finalized bag's topics as numpy columns (the fast path); :mod:`.decode` turns each
per-tick topic into stamped SI rows; :mod:`.tracking` aligns them on the control ticks and computes the paper's
Tables II-III and the Lyapunov values; :mod:`.figures` draws Figs. 5-12; :mod:`.compare` puts several runs side by
side. Importing the package imports none of them.
"""

__all__ = ["columns", "compare", "decode", "figures", "tracking"]
