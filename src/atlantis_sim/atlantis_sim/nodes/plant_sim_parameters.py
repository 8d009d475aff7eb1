"""plant_sim's parameters: the spec tables, the fault lists, the plant's levels, and the core's settings from them.

Every parameter is read-only (the simulation is set up at start). The values
go to the pure core as :class:`atlantis_sim.core.bus_plant.BusPlantSettings`
(:func:`bus_plant_settings`), the plant's levels as
:class:`atlantis_sim.core.plant.PlantParameters` (:func:`plant_levels`), the
fault lists as :class:`atlantis_sim.core.faults.FaultSchedule`
(:func:`declare_fault_lists`).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from atlantis_ros.params import ParameterSpec, with_read_only_reason
from atlantis_sim.core.bus_plant import BusPlantSettings
from atlantis_sim.core.envelope import PlantPreset, load_plant_variation, preset_path
from atlantis_sim.core.faults import WINDOW_NAMES, FaultSchedule
from atlantis_sim.core.plant import PlantParameters, Propulsion

__all__ = ["PARAMETERS", "FAULT_LISTS", "topic_count", "declare_fault_lists", "plant_parameter_specs", "plant_levels",
           "bus_plant_settings"]

PARAMETERS = with_read_only_reason((
    ParameterSpec("lockstep", True, "advance past a GNC step only once its command has reached the actuator", read_only=True),
    ParameterSpec("speed_factor", 1.0, "free-running only (lockstep false): sim seconds per wall second", 0.1, 100.0, read_only=True),
    ParameterSpec("wall_tick_s", 0.001, "wall-clock period of the integration timer, s", 0.0005, 0.1, read_only=True),
    ParameterSpec("gnc_period_s", 0.2, "GNC period, s: a fix at least this (less pace_tolerance_s) after the last pacing fix paces a step (as line_guidance)", 0.01, 2.0, read_only=True),
    ParameterSpec("pace_tolerance_s", 0.05, "tolerance of the pacing rule, s (as line_guidance)", 0.0, 1.0, read_only=True),
    ParameterSpec("command_latency_s", 0.02, "a command acts this long after the fix it answers (lockstep) or after it reached the actuator, s (sim)", 0.0, 0.2, read_only=True),
    ParameterSpec("plant_variation_file", "", "plant variation (atlantis_sim.core.envelope): a file, or a preset "
                  "name of share/atlantis_sim/params/plants; empty: the nominal plant", read_only=True),
    ParameterSpec("lockstep_timeout_s", 10.0, "wall time to wait for a GNC step's command before going on without it (counted), s", 0.05, 600.0, read_only=True),
    ParameterSpec("lockstep_resend_s", 0.5, "wall time after which a GNC step's frames are sent again while its command has not come, s", 0.001, 60.0, read_only=True),
    ParameterSpec("lockstep_wait_s", 0.002, "longest blocking wait for a frame inside one tick, s (wall); 0 when other nodes share this process", 0.0, 0.1, read_only=True),
    ParameterSpec("tick_budget_s", 0.02, "wall time one tick may integrate before it returns to the executor, s", 0.001, 1.0, read_only=True),
    ParameterSpec("clock_period_s", 0.1, "period of /clock, s (sim); sim-time timers of the other nodes resolve to it", 0.01, 1.0, read_only=True),
    ParameterSpec("diagnostics_period_s", 1.0, "period of the simulator's /diagnostics, s (sim)", 0.1, 60.0, read_only=True),
    ParameterSpec("interface", "virtual", "python-can interface of the simulated bus", read_only=True),
    ParameterSpec("channel", "atlantis", "python-can channel of the simulated bus", read_only=True),
    ParameterSpec("dbc_file", "", "CAN database; empty for the one shipped in atlantis_can_bridge", read_only=True),
    ParameterSpec("origin_latitude_deg", 36.8, "latitude of the sim ENU origin, deg", -89.0, 89.0, read_only=True),
    ParameterSpec("origin_longitude_deg", -121.8, "longitude of the sim ENU origin, deg", -180.0, 180.0, read_only=True),
    ParameterSpec("initial_east_m", 0.0, "start position east of the origin, m", read_only=True),
    ParameterSpec("initial_north_m", 0.0, "start position north of the origin, m", read_only=True),
    ParameterSpec("initial_yaw_deg", 0.0, "start heading, ENU yaw, deg", -360.0, 360.0, read_only=True),
    ParameterSpec("true_state_period_s", 0.1, "true-state period, s (sim time)", 0.01, 1.0, read_only=True),
    ParameterSpec("start_after_clock_subscribers", 0, "wait for this many /clock subscribers before starting", 0, 100, read_only=True),
    ParameterSpec("start_after_truth_subscribers", 0, "and for this many true-state subscribers (a scorer)", 0, 100, read_only=True),
    ParameterSpec("start_after_subscribers", [""], "and for these subscriptions to be in the graph: 'topic=count' "
                  "each (the GNC chain wired before the first fix); [''] for none", read_only=True),
    ParameterSpec("start_after_publishers", [""], "and for these publishers to be in the graph: 'topic=count' each "
                  "(e.g. a recorder's announce_wired topic); [''] for none", read_only=True),
    ParameterSpec("start_timeout_s", 20.0, "start anyway after this long waiting for them, s (wall)", 0.0, 600.0, read_only=True),
    ParameterSpec("command_timeout_s", 0.3, "without a valid rudder command frame for this long the actuator centres "
                  "the rudder on its own, s (sim)", 0.05, 10.0, read_only=True),
    ParameterSpec("actuator_centring_time_constant_s", 0.5, "the actuator's own centring: rate = -angle / this, s",
                  0.05, 10.0, read_only=True),
    ParameterSpec("actuator_centring_rate_max_rad_s", math.radians(10.0), "and at most this rate, rad/s",
                  0.001, 1.0, read_only=True),
    ParameterSpec("module_refusal_window_s", 1.0, "a module's heartbeat status is 2 for this long after it refused a "
                  "command frame, s (sim)", 0.1, 60.0, read_only=True),
    ParameterSpec("wing_command_timeout_s", 3.0, "without a valid WingCommand frame for this long the wing feathers "
                  "(the DBC's contract), s (sim); 0: never", 0.0, 60.0, read_only=True),
    ParameterSpec("wing_first_frame_grace_s", 5.0, "at power-up the wing trims this long before the timeout counts, "
                  "s (sim)", 0.0, 600.0, read_only=True),
    ParameterSpec("faults.gps_jump_at_s", -1.0, "the first GPS epoch at or after this is moved north by "
                  "faults.gps_jump_m, s (sim); negative: none", -1.0, 1e6, read_only=True),
    ParameterSpec("faults.gps_jump_m", 50.0, "the GPS jump, m north (negative: south)", -1e4, 1e4, read_only=True),
    ParameterSpec("faults.gps_silent_lockstep", True, "lockstep: in a GPS-silent window, wait at each epoch that would "
                  "have paced a step for the GNC's deadline step (false: wait for nothing)", read_only=True),
    ParameterSpec("faults.gps_silent_deadline_s", 0.08, "lockstep, GPS silent: the GNC's deadline step comes this "
                  "long after the epoch it missed (line_guidance's fix_timeout_s), s (sim)", 0.0, 1.0, read_only=True),
), "the simulation is set up at start: restart it to change")
FAULT_LISTS = WINDOW_NAMES + ("error_frames_at_s",)
"""`faults.<name>` float lists: windows [start_s, duration_s, ...] and error-frame times, s (sim); none by default."""


def topic_count(item: str) -> tuple[str, int]:
    topic, _, count = item.partition("=")
    if not topic or not count.isdigit():
        raise ValueError(f"parameters start_after_subscribers and start_after_publishers take 'topic=count' items; "
                         f"found {item!r}")
    return topic, int(count)


def declare_fault_lists(node: Node) -> FaultSchedule:
    """Declare the `faults.*` lists and read the schedule; each is then a double array, [] for none.

    Given untyped (a file's ``[]`` reaches rclpy without a type) or as integers, a list is declared loose, read,
    and typed a double array of its values: so ``ros2 param dump`` writes ``[]``, not null, and the node starts
    from its own dump. Raises FaultScheduleError (a ValueError) naming the parameter and what was wrong.
    """
    values: dict[str, object] = {}
    descriptions: dict[str, str] = {}
    for name in FAULT_LISTS:
        what = "error-frame burst times" if name == "error_frames_at_s" else "windows [start_s, duration_s, ...]"
        descriptions[name] = (f"fault injection: {what}, s (sim); [] for none "
                              "(read-only: the fault schedule is read at start)")
        loose = ParameterDescriptor(description=descriptions[name], dynamic_typing=True)  # read-only once typed
        values[name] = node.declare_parameter(f"faults.{name}", [], loose).value
    for name in ("gps_jump_at_s", "gps_jump_m"):
        values[name] = node.get_parameter(f"faults.{name}").value
    schedule = FaultSchedule.from_values(values)
    for name in FAULT_LISTS:
        given = values[name]
        numbers = [float(v) for v in given] if isinstance(given, (list, tuple)) else []  # None: a file's []
        typed = ParameterDescriptor(description=descriptions[name], read_only=True,
                                    type=Parameter.Type.DOUBLE_ARRAY.value)
        node.set_descriptor(f"faults.{name}", typed,
                            Parameter(f"faults.{name}", Parameter.Type.DOUBLE_ARRAY, numbers).get_parameter_value())
    return schedule


def plant_parameter_specs() -> tuple[ParameterSpec, ...]:
    """One read-only parameter `plant.<field>` per level of PlantParameters (SI, radians)."""
    specs = []
    for f in dataclasses.fields(PlantParameters):
        default = getattr(PlantParameters(), f.name)
        if isinstance(default, Propulsion):
            default = default.value
        specs.append(ParameterSpec(f"plant.{f.name}", default, f"plant level {f.name} (SI units, radians)", read_only=True))
    return with_read_only_reason(specs, "the plant is built at start")


def plant_levels(p: dict[str, Any]) -> tuple[PlantParameters, PlantPreset | None]:
    """The plant's levels: the `plant.*` parameters with, when `plant_variation_file` names one, the plant
    variation's `plant` fields applied on top of them; and the variation (None without one).

    Raises ValueError (PlantVariationError for the file: it names the file and the field).
    """
    plant_values = {f.name: p[f"plant.{f.name}"] for f in dataclasses.fields(PlantParameters)}
    try:
        plant_values["propulsion"] = Propulsion(plant_values["propulsion"])
    except ValueError as exc:
        raise ValueError(f"parameter plant.propulsion must be one of {[m.value for m in Propulsion]}; "
                         f"found {plant_values['propulsion']!r}") from exc
    params = PlantParameters(**plant_values)
    name = p["plant_variation_file"]
    if not name:
        return params, None
    from ament_index_python.packages import get_package_share_directory

    presets = Path(get_package_share_directory("atlantis_sim")) / "params" / "plants"
    preset = load_plant_variation(preset_path(name, presets), base=params)
    return preset.plant, preset


def bus_plant_settings(p: dict[str, Any]) -> BusPlantSettings:
    """The core's pace settings from the declared parameters (`command_latency_s` the variation's, when it gives one).

    Raises SimModuleError (a ValueError) when the GPS-silent deadline and the latency do not fit in a GNC period.
    """
    return BusPlantSettings(
        lockstep=bool(p["lockstep"]), speed_factor=p["speed_factor"], wall_tick_s=p["wall_tick_s"],
        gnc_period_s=p["gnc_period_s"], pace_tolerance_s=p["pace_tolerance_s"], command_latency_s=p["command_latency_s"],
        lockstep_timeout_s=p["lockstep_timeout_s"], lockstep_resend_s=p["lockstep_resend_s"],
        lockstep_wait_s=p["lockstep_wait_s"], tick_budget_s=p["tick_budget_s"], clock_period_s=p["clock_period_s"],
        diagnostics_period_s=p["diagnostics_period_s"], true_state_period_s=p["true_state_period_s"],
        start_timeout_s=p["start_timeout_s"], gps_silent_lockstep=bool(p["faults.gps_silent_lockstep"]),
        gps_silent_deadline_s=p["faults.gps_silent_deadline_s"],
    )
