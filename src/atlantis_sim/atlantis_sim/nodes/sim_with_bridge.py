"""sim_with_bridge: plant_sim and can_bridge in one process on python-can's virtual bus.

For machines where the CAN traffic cannot cross processes safely: no vcan
and no private network namespace for udp_multicast. The two nodes share a
virtual channel (`channel`) and one executor; everything else about them is
as when they run apart. Give both parameter files:
`--params-file params/plant_sim.yaml --params-file params/can_bridge.yaml
-p interface:=virtual -p channel:=atlantis` (a name both nodes declare takes
its value from the later file).
"""

from __future__ import annotations

from rclpy.parameter import Parameter

from atlantis_can_bridge.nodes.can_bridge import CanBridgeNode
from atlantis_gnc.ros import run_nodes
from atlantis_sim.nodes.plant_sim import PlantSimNode

__all__ = ["main"]


def main(args: list[str] | None = None) -> int:
    # The bridge runs on sim time; the plant is the clock source and keeps its own steady timer.
    return run_nodes([PlantSimNode, lambda: CanBridgeNode(parameter_overrides=[Parameter("use_sim_time", value=True)])], args)


if __name__ == "__main__":
    raise SystemExit(main())
