"""Plant models and fixed-step simulation for hosm_ros; numpy and scipy only, no ROS."""

from plant_sim.model import Model, ModelError
from plant_sim.motor import DCMotor, MotorParams, PhysicalMotor, PhysicalMotorParams
from plant_sim.simulation import Simulation, SimulationSettings

#: Every model by the name a plant node or scenario uses, with its parameter dataclass.
MODELS: dict[str, tuple[type[Model], type]] = {
    'motor': (DCMotor, MotorParams),
    'motor_physical': (PhysicalMotor, PhysicalMotorParams),
}

__all__ = ['MODELS', 'DCMotor', 'Model', 'ModelError', 'MotorParams', 'PhysicalMotor',
           'PhysicalMotorParams', 'Simulation', 'SimulationSettings']
