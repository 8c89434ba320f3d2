"""Layer: scenarios, what the arm is asked to do (reference trajectory, payload, duration).

Holds the scenario type and the paper's two built-in cases (:mod:`.paper`). May import
the foundations (``params``, ``measurements``) only: a scenario knows nothing of the
plant, the controllers or how a run is simulated.
"""

from .paper import (DEG, SCENARIOS, SIM_PAYLOAD_SCHEDULE, Scenario, SinusoidReference, get_scenario,
                    parse_payload_schedule)

__all__ = ["DEG", "SCENARIOS", "SIM_PAYLOAD_SCHEDULE", "Scenario", "SinusoidReference", "get_scenario",
           "parse_payload_schedule"]
