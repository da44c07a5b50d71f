"""3D walking pose from stereo OpenPose keypoints: case study C (chapter 3 of seed 000).

Camera (eqs 1-2), OpenPose BODY_25 I/O, the synthetic walker with ground truth, pre-processing
(eqs 4-7), puppet-I (eqs 22-25), puppet-II (eqs 26-33, Table 1) with multi-frame stabilisation,
metrics, and :func:`reconstruct`, which runs the steps of Sec. 3 of the study. The low-rank filters
LRF-2D/3D and SARF are :func:`jaxctl.filters.hankel_lowrank` and :func:`jaxctl.filters.sarf`.
"""

from ._camera import StereoCamera as StereoCamera
from ._camera import focal_from_fov as focal_from_fov
from ._camera import project as project
from ._camera import triangulate as triangulate
from ._camera import zed2 as zed2
from ._metrics import acceleration_error as acceleration_error
from ._metrics import bone_length_cv as bone_length_cv
from ._metrics import mpjpe as mpjpe
from ._metrics import reprojection_rmse as reprojection_rmse
from ._openpose import Keypoints as Keypoints
from ._openpose import StereoKeypoints as StereoKeypoints
from ._openpose import read_openpose as read_openpose
from ._openpose import read_people as read_people
from ._openpose import read_stereo as read_stereo
from ._openpose import write_openpose as write_openpose
from ._people import CollectReport as CollectReport
from ._people import collect_person as collect_person
from ._preprocess import ARM_PAIR as ARM_PAIR
from ._preprocess import LEG_PAIR as LEG_PAIR
from ._preprocess import SwapReport as SwapReport
from ._preprocess import correct_swaps as correct_swaps
from ._preprocess import detect_swaps as detect_swaps
from ._preprocess import interpolate_missing as interpolate_missing
from ._preprocess import vertical_average as vertical_average
from ._puppet1 import Puppet1Result as Puppet1Result
from ._puppet1 import puppet1 as puppet1
from ._puppet2 import BodyFit as BodyFit
from ._puppet2 import LimbFit as LimbFit
from ._puppet2 import Puppet2Result as Puppet2Result
from ._puppet2 import fit_body as fit_body
from ._puppet2 import fit_limbs as fit_limbs
from ._puppet2 import kabsch as kabsch
from ._puppet2 import puppet2 as puppet2
from ._reconstruct import STAGES as STAGES
from ._reconstruct import Reconstruction as Reconstruction
from ._reconstruct import reconstruct as reconstruct
from ._rotation import euler_rotation as euler_rotation
from ._rotation import rotation_euler as rotation_euler
from ._skeleton import BODY as BODY
from ._skeleton import BONES as BONES
from ._skeleton import JOINT_NAMES as JOINT_NAMES
from ._skeleton import LIMBS as LIMBS
from ._skeleton import Puppet as Puppet
from ._skeleton import body_model as body_model
from ._skeleton import bone_lengths as bone_lengths
from ._skeleton import puppet as puppet
from ._stabilise import moving_average as moving_average
from ._stabilise import stabilised_body_init as stabilised_body_init
from ._walker import Walker as Walker
from ._walker import crowd as crowd
from ._walker import walker as walker
from ._walker import walker_poses as walker_poses

__all__ = [
    "ARM_PAIR",
    "BODY",
    "BONES",
    "BodyFit",
    "CollectReport",
    "JOINT_NAMES",
    "Keypoints",
    "LEG_PAIR",
    "LIMBS",
    "LimbFit",
    "Puppet",
    "Puppet1Result",
    "Puppet2Result",
    "Reconstruction",
    "STAGES",
    "StereoCamera",
    "StereoKeypoints",
    "SwapReport",
    "Walker",
    "acceleration_error",
    "body_model",
    "collect_person",
    "bone_length_cv",
    "bone_lengths",
    "correct_swaps",
    "crowd",
    "detect_swaps",
    "euler_rotation",
    "fit_body",
    "fit_limbs",
    "focal_from_fov",
    "interpolate_missing",
    "kabsch",
    "moving_average",
    "mpjpe",
    "project",
    "puppet",
    "puppet1",
    "puppet2",
    "read_openpose",
    "read_people",
    "reconstruct",
    "read_stereo",
    "reprojection_rmse",
    "rotation_euler",
    "stabilised_body_init",
    "triangulate",
    "vertical_average",
    "walker",
    "walker_poses",
    "write_openpose",
    "zed2",
]
