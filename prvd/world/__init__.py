"""The world a task happens in, shared by the demonstrator and the robot: the workcell, the
task's objects and layout, scene composition and the success criterion."""

from .scene import ObjectPlacement as ObjectPlacement
from .scene import add_view_camera as add_view_camera
from .scene import compile_model as compile_model
from .scene import compose_world as compose_world
from .scene import scenes_dir as scenes_dir
from .tasks import TASKS as TASKS
from .tasks import Task as Task
from .tasks import TaskLayout as TaskLayout
from .tasks import TaskMonitor as TaskMonitor
from .tasks import TaskResult as TaskResult
from .tasks import get_task as get_task
from .tasks import recorded_layout as recorded_layout
from .workcell import PLACEMENTS as PLACEMENTS
from .workcell import RobotBase as RobotBase
from .workcell import as_base as as_base
from .workcell import robot_base as robot_base
from .workcell import tabletop as tabletop
from .workcell import workspace_corners as workspace_corners
