"""Learning from demonstrations: gripper trajectories, alignment, trajectory bundles, the
vector smoothing spline of eq. 1 and velocity-profile segmentation (Section II of the paper)."""

from .align import Alignment as Alignment
from .align import LearnError as LearnError
from .align import align_demonstrations as align_demonstrations
from .align import dtw as dtw
from .bundle import TrajectoryBundle as TrajectoryBundle
from .effector import EffectorTrajectory as EffectorTrajectory
from .effector import chordal_mean as chordal_mean
from .effector import effector_from_tracks as effector_from_tracks
from .effector import effector_from_truth as effector_from_truth
from .pipeline import Learned as Learned
from .pipeline import LearnedPath as LearnedPath
from .pipeline import effector_from_demo as effector_from_demo
from .pipeline import learn as learn
from .pipeline import orientation_error as orientation_error
from .primitives import Primitive as Primitive
from .primitives import approximate as approximate
from .segment import Segmentation as Segmentation
from .segment import segment_path as segment_path
from .spline import SmoothingSpline as SmoothingSpline
from .spline import SplineError as SplineError
from .spline import fit_paper_spline as fit_paper_spline
from .spline import fit_smoothing_spline as fit_smoothing_spline
