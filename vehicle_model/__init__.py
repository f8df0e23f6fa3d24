"""Distance-domain longitudinal model of heavy trucks (conventional, battery-electric, hybrid).

Implements "A Vehicle Longitudinal Dynamical Model for Propulsion System
Tailoring" (docs/model.md has the equations and where each lives). This
package never imports SUMO: give it any :class:`OperatingCycle`.
"""

from vehicle_model.cycle import Node, OperatingCycle
from vehicle_model.errors import InputError
from vehicle_model.params import (
    BatteryElectricTruck,
    BatteryPack,
    Chassis,
    ConventionalTruck,
    ElectricDrive,
    ElectricMachine,
    Engine,
    HybridTruck,
    Vehicle,
)
from vehicle_model.simulate import SimulationResult, simulate, simulate_many
from vehicle_model.vehicle_io import load_preset, load_vehicle, preset_names, save_vehicle

__all__ = [
    "Node", "OperatingCycle", "InputError", "Chassis", "Engine", "ElectricMachine", "BatteryPack",
    "ElectricDrive", "ConventionalTruck", "BatteryElectricTruck", "HybridTruck", "Vehicle",
    "SimulationResult", "simulate", "simulate_many", "load_preset", "load_vehicle",
    "preset_names", "save_vehicle",
]
