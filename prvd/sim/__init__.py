"""Data acquisition: a marker-gloved hand demonstrating the world's tasks before a virtual
stereo rig."""

from .conditions import Conditions as Conditions
from .conditions import load_conditions as load_conditions
from .dressing import SceneConditions as SceneConditions
from .dressing import dress_scene as dress_scene
from .generate import generate_demo as generate_demo
from .generate import generate_demos as generate_demos
from .hand import GlovedHand as GlovedHand
from .hand import glove_markers as glove_markers
from .scene import compose_demo_scene as compose_demo_scene
from .scripts import PHASES as PHASES
from .scripts import SCRIPTS as SCRIPTS
from .scripts import script_for as script_for
from .stereo import StereoRigSpec as StereoRigSpec
from .stereo import rig_from_model as rig_from_model
