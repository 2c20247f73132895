"""Start armdyn_node for a robot, and optionally armdyn_sim beside it.

    ros2 launch armdyn_ros armdyn.launch.py robot:=ur5e with_sim:=true
    ros2 launch armdyn_ros armdyn.launch.py params_file:=/path/my_arm.yaml namespace:=left
    ros2 launch armdyn_ros armdyn.launch.py urdf_path:=/path/arm.urdf with_sim:=false

Arguments (``ros2 launch armdyn_ros armdyn.launch.py --show-args`` lists them):

* ``robot`` (default ``ur5e``): a bundled robot, the YAML ``config/<robot>.yaml`` of the
  package (``ur5e``, ``panda``, ``panda_table``, ``two_link_planar``);
* ``params_file`` (default ""): a parameter YAML used instead of the bundled one;
* ``urdf_path`` (default ""): a URDF file given as the parameter ``urdf_path``, over the
  YAML's (a relative path: the working directory, the YAML's folder, then config/);
* ``namespace`` (default ""): the namespace of both nodes (topics, services, action);
* ``with_sim`` (default ``false``): also start ``armdyn_sim`` with the same parameters, its
  ``joint_states`` feeding the node (``false``: the node beside a real driver that
  publishes ``joint_states`` in the same namespace);
* ``node_name`` / ``sim_name`` (defaults ``armdyn`` / ``armdyn_sim``).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = "armdyn_ros"


def _nodes(context):
    """The two Node actions, with the parameters chosen by the arguments."""
    def arg(name):
        return LaunchConfiguration(name).perform(context)

    params_file = arg("params_file")
    if not params_file:
        robot = arg("robot")
        params_file = os.path.join(get_package_share_directory(PACKAGE), "config", f"{robot}.yaml")
        if not os.path.isfile(params_file):
            names = sorted(f[:-5] for f in os.listdir(os.path.dirname(params_file))
                           if f.endswith(".yaml"))
            raise RuntimeError(f"robot:={robot}: no bundled {robot}.yaml "
                               f"(bundled: {', '.join(names)}); or give params_file:=")
    elif not os.path.isfile(params_file):
        raise RuntimeError(f"params_file:={params_file}: no such file")
    params_file = os.path.abspath(params_file)
    parameters = [params_file]
    if arg("urdf_path"):
        parameters.append({"urdf_path": arg("urdf_path")})
    # --params-file on the command line as well: armdyn looks up a relative urdf_path
    # in the folders of the --params-file arguments (launch_ros copies dicts to temp files)
    ros_args = ["--params-file", params_file]
    namespace = arg("namespace")
    return [
        Node(package=PACKAGE, executable="armdyn_node", name=arg("node_name"),
             namespace=namespace, parameters=parameters[1:], ros_arguments=ros_args,
             output="screen", emulate_tty=False),
        Node(package=PACKAGE, executable="armdyn_sim", name=arg("sim_name"),
             namespace=namespace, parameters=parameters[1:], ros_arguments=ros_args,
             output="screen", emulate_tty=False,
             condition=IfCondition(arg("with_sim"))),
    ]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("robot", default_value="ur5e",
                              description="bundled robot: config/<robot>.yaml of armdyn_ros"),
        DeclareLaunchArgument("params_file", default_value="",
                              description="parameter YAML instead of the bundled one"),
        DeclareLaunchArgument("urdf_path", default_value="",
                              description="URDF file (parameter urdf_path, over the YAML's)"),
        DeclareLaunchArgument("namespace", default_value="",
                              description="namespace of the node and the sim"),
        DeclareLaunchArgument("with_sim", default_value="false",
                              description="also start armdyn_sim with the same parameters"),
        DeclareLaunchArgument("node_name", default_value="armdyn",
                              description="name of armdyn_node"),
        DeclareLaunchArgument("sim_name", default_value="armdyn_sim",
                              description="name of armdyn_sim"),
        OpaqueFunction(function=_nodes),
    ])
