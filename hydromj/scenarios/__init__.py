"""Layer: scenarios, what the arm is asked to do (reference trajectory, payload, duration).

Holds the scenario type and the paper's two built-in cases (:mod:`.paper`), further references
(:mod:`.references`, :mod:`.recorded` for CSV files), events (:mod:`.events`) and scenario files
(:mod:`.files`), named scenarios beyond the paper's (:mod:`.library`). May import
the foundations (``params``, ``measurements``) only: a scenario knows nothing of the
plant, the controllers or how a run is simulated.
"""

from .paper import DEG, SCENARIOS, SIM_PAYLOAD_SCHEDULE, Scenario, SinusoidReference, parse_payload_schedule
from .events import PayloadPickup, PayloadSetDown, ToolWrench, payload_schedule_for
from .families import RandomPointToPoint
from .files import get_scenario, load_scenario_file, scenario_from_dict
from .library import LIBRARY
from .recorded import RecordedReference, load_csv_reference
from .references import Chirp, MultiSine, PointToPoint, SplineReference, Step, Trajectory

__all__ = ["LIBRARY", "RandomPointToPoint", "Chirp", "MultiSine", "PointToPoint", "SplineReference", "Step", "Trajectory", "RecordedReference",
           "load_csv_reference", "ToolWrench", "PayloadPickup", "PayloadSetDown", "payload_schedule_for",
           "load_scenario_file", "scenario_from_dict", "DEG", "SCENARIOS", "SIM_PAYLOAD_SCHEDULE", "Scenario", "SinusoidReference", "get_scenario",
           "parse_payload_schedule"]
