"""The robot model modules import no rclpy (checked in a fresh interpreter); the WAM model against its
published figures is in unit/test_robot_model.py."""
import os
import subprocess
import sys
from pathlib import Path



# ----------------------------------------------------------------------------------------------- kinematics


# -------------------------------------------------------------------------------------------------- dynamics


# ----------------------------------------------------------------------------------------- other robots


def test_model_modules_do_not_import_rclpy():
    code = ("import sys, dmp_learning.robot.model, dmp_learning.robot.simulator; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosidl_runtime_py')))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=dict(os.environ),
                            cwd=Path(__file__).resolve().parents[2], check=True)
    assert result.stdout.strip() == "[]"


# ------------------------------------------------------------------------ frame_position without pinocchio
