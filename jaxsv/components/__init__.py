"""Physical components, one a module: parameter sections that carry their own physics.

Components never import assemblies (``jaxsv.valves``, ``jaxsv.systems``); they depend only on
:mod:`jaxsv.physics`, :mod:`jaxsv.parameters` and one another's data types.
"""

from .actuator import Actuator as Actuator
from .controllers import PID as PID
from .controllers import Controller as Controller
from .controllers import Proportional as Proportional
from .direct_drive_spool import DirectDriveController as DirectDriveController
from .direct_drive_spool import DirectDriveLoop as DirectDriveLoop
from .direct_drive_spool import DirectDriveSpool as DirectDriveSpool
from .double_spool import DoubleSystemSpool as DoubleSystemSpool
from .elastoplastic import ElastoplasticFriction as ElastoplasticFriction
from .feedback_spring import FeedbackSpring as FeedbackSpring
from .flapper_nozzle import FlapperNozzle as FlapperNozzle
from .flapper_nozzle import PilotFlows as PilotFlows
from .force_motor import DirectDriveCoils as DirectDriveCoils
from .force_motor import ForceMotor as ForceMotor
from .magnetic_motor import Coils as Coils
from .magnetic_motor import MagneticCircuit as MagneticCircuit
from .sensors import LVDT as LVDT
from .sensors import LVDTSensor as LVDTSensor
from .spool import Spool as Spool
from .spool_loop import DrehsvController as DrehsvController
from .spool_loop import DrehsvLVDT as DrehsvLVDT
from .spool_loop import SpoolPositionLoop as SpoolPositionLoop
from .spool_ports import EdgeFlows as EdgeFlows
from .spool_ports import GeometricSpoolPorts as GeometricSpoolPorts
from .spool_ports import SpoolPorts as SpoolPorts
from .spring_tube import SpringTubeArmature as SpringTubeArmature
from .supply import Supply as Supply
from .tandem_cylinder import RodController as RodController
from .tandem_cylinder import RodPosition as RodPosition
from .tandem_cylinder import TandemCylinder as TandemCylinder
from .tandem_cylinder import TandemCylinderLoad as TandemCylinderLoad
from .torque_motor import Armature as Armature
from .torque_motor import TorqueMotor as TorqueMotor
