"""ament_python package armdyn_ros (also pip-installable into a venv)."""
from glob import glob
import os
import sys

from setuptools import Extension, find_packages, setup

package_name = 'armdyn_ros'


# The ROS packages whose generated C headers a kernel includes (header-only: the
# generated structs; nothing links against the generated C libraries).
KERNEL_HEADERS = {
    '_native_srv_codec': ('armdyn_interfaces', 'trajectory_msgs', 'geometry_msgs', 'std_msgs',
                          'builtin_interfaces', 'service_msgs', 'rosidl_runtime_c'),
}


def ros_prefixes():
    """Install prefixes searched for ROS headers, in this order.

    AMENT_PREFIX_PATH and CMAKE_PREFIX_PATH (a sourced ROS installation and,
    in a colcon workspace, the install space of armdyn_interfaces), then the
    interpreter's prefix (the venv that scripts/setup.sh builds, whose
    include/ holds the PyPI wheels' headers and the installed armdyn_interfaces).
    """
    prefixes = []
    for var in ('AMENT_PREFIX_PATH', 'CMAKE_PREFIX_PATH'):
        prefixes += [p for p in os.environ.get(var, '').split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    return list(dict.fromkeys(os.path.abspath(p) for p in prefixes))


def include_dir(package, prefixes):
    """The directory to put on the include path for ``#include "<package>/..."``, or None.

    ROS 2 since Humble installs a package's headers to
    ``<prefix>/include/<package>/<package>/``; older ones to ``<prefix>/include/<package>/``.
    """
    for prefix in prefixes:
        nested = os.path.join(prefix, 'include', package)
        if os.path.isdir(os.path.join(nested, package)):
            return nested
    for prefix in prefixes:
        if os.path.isdir(os.path.join(prefix, 'include', package)):
            return os.path.join(prefix, 'include')
    return None


def kernel_include_dirs(source):
    """{package: include directory} of the ROS headers ``source`` needs; exits naming what is missing."""
    packages = KERNEL_HEADERS.get(os.path.splitext(os.path.basename(source))[0], ())
    prefixes = ros_prefixes()
    found = {p: include_dir(p, prefixes) for p in packages}
    missing = [p for p, d in found.items() if d is None]
    if missing:
        sys.exit(
            f"setup.py: {source} includes the generated C headers of {', '.join(missing)}, "
            f"not found as <prefix>/include/<package>/ under any of: {', '.join(prefixes)}. "
            "Build and install armdyn_interfaces first (scripts/setup.sh does this into the "
            "venv; in a colcon workspace source /opt/ros/<distro>/setup.bash and build "
            "armdyn_interfaces before armdyn_ros).")
    return found


def native_extensions():
    """Every ``armdyn_ros/**/_native_*.c`` is one C extension module (same dotted path).

    Small kernels for the per-call hot paths (C99 + the CPython API, and for
    the service codec rosidl's generated struct headers, see KERNEL_HEADERS);
    each has a pure-numpy fallback, so the package works without them, only
    slower (see docs/setup.md, "The C kernels").
    """
    sources = sorted(glob(os.path.join(package_name, '**', '_native_*.c'), recursive=True))
    extensions = []
    for src in sources:
        found = kernel_include_dirs(src)
        # Rebuild when our own interfaces' structs change (the common ones change with ROS).
        depends = sorted(glob(os.path.join(found['armdyn_interfaces'], 'armdyn_interfaces', '**',
                                           '*__struct.h'), recursive=True)
                         if 'armdyn_interfaces' in found else [])
        extensions.append(Extension(os.path.splitext(src)[0].replace(os.sep, '.'), [src],
                                    include_dirs=list(dict.fromkeys(found.values())),
                                    depends=depends,
                                    extra_compile_args=['-O2', '-std=c99']))
    return extensions


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(include=[package_name, package_name + '.*']),
    ext_modules=native_extensions(),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        (os.path.join('share', package_name, 'config'),
         sorted(f for f in glob('config/*') if os.path.isfile(f))),
        (os.path.join('share', package_name, 'launch'), sorted(glob('launch/*.launch.py'))),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='armdyn maintainers',
    maintainer_email='armdyn@example.com',
    description='Rigid-body dynamics for serial arms as a ROS 2 node (Pinocchio).',
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'armdyn_node = armdyn_ros.node:main',
            'armdyn_sim = armdyn_ros.sim:main',
            'armdyn = armdyn_ros.cli:main',
            'armdyn_demo = armdyn_ros.demo:main',
        ],
    },
)
