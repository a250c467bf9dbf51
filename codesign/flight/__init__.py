"""Flight control of the BAT: lead filters (python-control), the
attitude/altitude controller (eqs 14-19), the square-wave roll set-point
(eq 20), the simulation crosswind controller (Fig 9, eq 91), the flow
perturbation (eqs 25-28) and the performance indices (eqs 21-24)."""
from .lead import LeadFilter
from .controllers import AttitudeAltitudeController, SquareWaveRoll, CrosswindController, FlightController
from .perturbation import FlowPerturbation, strouhal_frequency
from .objectives import QualityOfFlight, PowerFactor

__all__ = ["LeadFilter", "AttitudeAltitudeController", "SquareWaveRoll", "CrosswindController",
           "FlightController", "FlowPerturbation", "strouhal_frequency", "QualityOfFlight", "PowerFactor"]
