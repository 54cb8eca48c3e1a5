"""Robot programs: commands, the ``*.prvd`` text format, and exporters to robot languages.

The grammar of the text is documented in :mod:`prvd.program.grammar`.
"""

from .bezier import sample_bezier as sample_bezier
from .bezier import segments_for_tolerance as segments_for_tolerance
from .commands import COMMANDS as COMMANDS
from .commands import DEFAULT_SPEED as DEFAULT_SPEED
from .commands import Close as Close
from .commands import Command as Command
from .commands import Curve as Curve
from .commands import Delay as Delay
from .commands import Gripper as Gripper
from .commands import Move as Move
from .commands import MoveS as MoveS
from .commands import Open as Open
from .commands import PoseMotion as PoseMotion
from .commands import Rotate as Rotate
from .commands import Speed as Speed
from .errors import ExportError as ExportError
from .errors import ProgramFileError as ProgramFileError
from .errors import ProgramSyntaxError as ProgramSyntaxError
from .errors import ProgramValueError as ProgramValueError
from .export import EXPORTERS as EXPORTERS
from .export import export_program as export_program
from .export import export_rapid as export_rapid
from .export import export_urscript as export_urscript
from .grammar import load_program as load_program
from .grammar import parse_program as parse_program
from .motion import GripperMotion as GripperMotion
from .motion import JointMotion as JointMotion
from .motion import LinearMotion as LinearMotion
from .motion import Wait as Wait
from .motion import resolve_motions as resolve_motions
from .pose import Pose as Pose
from .program import Program as Program
from .writer import program_to_json as program_to_json
from .writer import save_program as save_program
from .writer import write_program as write_program
