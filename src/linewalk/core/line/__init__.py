"""Ground-wire geometry: catenary spans, line sections and the tower ledger reader.

Positions are arc lengths [m] along the wire from the first tower; `chainage` is the horizontal
position [m]; slope angles [rad] are positive where the wire rises in the direction of travel.
"""

from linewalk.core.line import catenary
from linewalk.core.line.ledger import LEDGER_COLUMNS, LedgerError, load_ledger, parse_ledger
from linewalk.core.line.section import LineSection, Profile, Span, TowerRecord

__all__ = [
    "LEDGER_COLUMNS",
    "LedgerError",
    "LineSection",
    "Profile",
    "Span",
    "TowerRecord",
    "catenary",
    "load_ledger",
    "parse_ledger",
]
