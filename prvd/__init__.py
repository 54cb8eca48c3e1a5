"""prvd: programming a robot by visual demonstration, with exact ground truth from MuJoCo."""

import os

# Rendering is headless: EGL unless the user chose another GL backend. MuJoCo reads this
# when it is first imported, so it is set before any prvd module imports mujoco.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"

from .demo import DemoReader as DemoReader
from .errors import CalibrationError as CalibrationError
from .errors import ContractError as ContractError
from .errors import DatasetError as DatasetError
from .errors import GeometryError as GeometryError
from .errors import OutputExistsError as OutputExistsError
from .errors import PrvdError as PrvdError
from .errors import SceneError as SceneError
from .errors import UnknownNameError as UnknownNameError
from .markers import Grip as Grip
from .markers import Marker as Marker
from .markers import MarkerSet as MarkerSet
from .markers import load_markers as load_markers
from .rig import Camera as Camera
from .rig import StereoRig as StereoRig
from .rig import load_rig as load_rig
