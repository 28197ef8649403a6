"""Plug-in for the vah-plus ablation (README, "vah-plus"): ``vah-plus-hold`` is vah-plus
without the ``real`` event (no re-assignment when a claimed cell proves real; the real
cell is still avoided by every robot, as for every method).

    vah experiment ... -m naive,vah-plus-hold --plugin benchmarks/plus_ablation.py
"""

from vah.api import METHODS
from vah.methods.vah_plus import VAHPlus

METHODS.register(
    "vah-plus-hold",
    "vah-plus without re-assignment on real evidence (ablation)",
    lambda **kw: VAHPlus(reassign=False, **kw),
    verifies=True,
)
