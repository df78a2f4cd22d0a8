"""CasADi's numpy mode, chosen once and explicitly (imported by every numerical layer).

numpy functions on CasADi values keep CasADi 3.7's behaviour: CasADi >= 3.7.2 warns
(FutureWarning) unless a mode is chosen; a mode the user chose first is kept.
"""

import casadi as _casadi

try:
    if _casadi.GlobalOptions.getNumpyMode() == 0:
        _casadi.GlobalOptions.setNumpyMode(-1)
except AttributeError:  # older CasADi: that behaviour is the only one
    pass
