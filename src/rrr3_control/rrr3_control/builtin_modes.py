"""The six built-in modes as registry entries: rrr3_control's setup.py registers each in the
entry-point group ``rrr3_control.controllers``, as any plug-in registers (rrr3_control.registry).

Their factory is ``rrr3_control.controllers:builtin_controller`` (the ``Controller`` class with
the mode's ModeSpec), named by its import path so that asking the registry about a built-in mode
(``is_afc_mode``) imports no compiled kernel. Their parameters are the ControllerConfig
(config/controller.yaml), which every law gets; they have no schema of their own.
"""

from __future__ import annotations

from .registry import ControllerLaw, ModeSpec

__all__ = ["RAC", "FLRAC", "FLRAC_AFC", "RAC_AFC", "FLRAC_AAFC", "RAC_AAFC"]

_FACTORY = "rrr3_control.controllers:builtin_controller"


def _builtin(outer: str, afc: bool, adaptive: bool, description: str) -> ControllerLaw:
    return ControllerLaw(factory=_FACTORY, afc=afc, compiled=ModeSpec(outer, afc, adaptive),
                         description=description)


RAC = _builtin("pd", False, False, "linear PD outer loop (Eq. 17), Eq. 7, computed torque")
FLRAC = _builtin("fuzzy", False, False, "fuzzy PD outer loop (two-level tuning), computed torque")
FLRAC_AFC = _builtin("fuzzy", True, False, "fuzzy PD, AFC in series (Eq. 32, fixed IN)")
RAC_AFC = _builtin("pd", True, False, "linear PD, AFC in series (fixed IN; ablation)")
FLRAC_AAFC = _builtin("fuzzy", True, True, "fuzzy PD, AFC with IN estimated online")
RAC_AAFC = _builtin("pd", True, True, "linear PD, AFC with IN estimated online (ablation)")
